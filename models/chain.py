"""Generator of URDF files for free-floating serial arms.

The paper's robot (Table 1) and our test robots are serial chains of
revolute joints on a free base. This module writes them as plain URDF that
both Drake and Pinocchio parse, so the test oracle reads the same file as
the simulator. Every link frame sits at its joint; the link extends along
its own +z axis to the next joint; its centre of mass is at mid-length.

Collision and visual geometry: the base is a box, each link a cylinder of
the link's length and radius (a sphere of that radius when the length is
zero). URDF cylinders are centred on their frame, hence the mid-length
origin below.

Regenerate the shipped files with ``python -m models.chain``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Sequence

_AXES = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}


@dataclasses.dataclass(frozen=True)
class BaseSpec:
    """Base body: a box with its frame and centre of mass at the box centre."""

    mass: float  # kg
    inertia: tuple[float, float, float]  # kg m^2, principal, about the CM
    size: tuple[float, float, float]  # m, box edges along x, y, z


@dataclasses.dataclass(frozen=True)
class LinkSpec:
    """One revolute joint and the link it moves."""

    length: float  # m, joint to next joint along the link's +z
    mass: float  # kg
    inertia: tuple[float, float, float]  # kg m^2, Ix Iy Iz about the CM
    axis: str  # joint axis in the parent frame at q = 0: "x", "y" or "z"
    radius: float  # m, collision/visual cylinder radius


def _base_link_xml(base: BaseSpec) -> list[str]:
    """The base link: a box with its frame and CM at the box centre."""
    ix, iy, iz = base.inertia
    sx, sy, sz = base.size
    return [
        '  <link name="base">',
        "    <inertial>",
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <mass value="{base.mass}"/>',
        f'      <inertia ixx="{ix}" ixy="0" ixz="0" iyy="{iy}" iyz="0" izz="{iz}"/>',
        "    </inertial>",
        f'    <visual><geometry><box size="{sx} {sy} {sz}"/></geometry></visual>',
        f'    <collision><geometry><box size="{sx} {sy} {sz}"/></geometry></collision>',
        "  </link>",
    ]


def _joint_xml(i: int, parent: str, origin, rpy: str, axis: str) -> list[str]:
    """Revolute joint ``joint<i>`` from ``parent`` to ``link<i>``, and its transmission."""
    return [
        f'  <joint name="joint{i}" type="revolute">',
        f'    <parent link="{parent}"/>',
        f'    <child link="link{i}"/>',
        f'    <origin xyz="{origin[0]!r} {origin[1]!r} {origin[2]!r}" rpy="{rpy}"/>',
        f'    <axis xyz="{axis}"/>',
        # Wide limits: the plant is continuous, where Drake does not
        # enforce them; URDF requires them for revolute joints.
        '    <limit lower="-12.56" upper="12.56" effort="1e6" velocity="1e3"/>',
        "  </joint>",
        f'  <transmission name="transmission{i}">',
        "    <type>transmission_interface/SimpleTransmission</type>",
        f'    <joint name="joint{i}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>',
        f'    <actuator name="motor{i}"><mechanicalReduction>1</mechanicalReduction></actuator>',
        "  </transmission>",
    ]


def chain_urdf(
    name: str,
    base: BaseSpec,
    links: Sequence[LinkSpec],
    mount_xyz: tuple[float, float, float],
    joint_offsets: Sequence[tuple[float, float, float]] | None = None,
) -> str:
    """Return the URDF text of a free-floating serial arm.

    ``mount_xyz`` places joint 1 in the base frame. ``joint_offsets``
    (optional, one per link after the first) adds a lateral offset to each
    joint origin in the parent link frame, on top of the link length, so a
    test robot can have non-collinear joints.
    """
    if joint_offsets is not None and len(joint_offsets) != len(links) - 1:
        raise ValueError("joint_offsets needs one entry per link after the first")
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">'] + _base_link_xml(base)
    parent = "base"
    origin = mount_xyz
    for i, link in enumerate(links, start=1):
        child = f"link{i}"
        ix, iy, iz = link.inertia
        half = 0.5 * link.length
        if link.length > 0:
            shape = f'<cylinder radius="{link.radius}" length="{link.length}"/>'
        else:
            shape = f'<sphere radius="{link.radius}"/>'
        out += [
            f'  <link name="{child}">',
            "    <inertial>",
            f'      <origin xyz="0 0 {half}" rpy="0 0 0"/>',
            f'      <mass value="{link.mass}"/>',
            f'      <inertia ixx="{ix}" ixy="0" ixz="0" iyy="{iy}" iyz="0" izz="{iz}"/>',
            "    </inertial>",
            f'    <visual><origin xyz="0 0 {half}"/><geometry>{shape}</geometry></visual>',
            f'    <collision><origin xyz="0 0 {half}"/><geometry>{shape}</geometry></collision>',
            "  </link>",
        ] + _joint_xml(i, parent, origin, "0 0 0", _AXES[link.axis])
        offset = (0.0, 0.0, 0.0) if joint_offsets is None or i == len(links) else joint_offsets[i - 1]
        origin = (offset[0], offset[1], offset[2] + link.length)
        parent = child
    # The end-effector frame: tip of the last link, as a massless fixed link.
    out += [
        '  <link name="ee"/>',
        '  <joint name="ee_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="ee"/>',
        f'    <origin xyz="0 0 {links[-1].length}" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(out) + "\n"



# -- Denavit-Hartenberg chains (the Sect. 7 satellite arm) -----------------------

@dataclasses.dataclass(frozen=True)
class DhLinkSpec:
    """One revolute joint and its link, standard Denavit-Hartenberg.

    Frame i of the link sits on the axis of joint i+1; from frame i-1 it is
    ``Rz(q_i) Tz(d) Tx(a) Rx(alpha)``. ``com`` (m) and ``inertia`` (kg m^2,
    about the CM, axes of frame i) are in frame i, as identified parameter
    sets give them. ``shape`` is the collision/visual geometry in the URDF
    link frame (frame i-1 rotated by ``q_i``): ``("cylinder", radius,
    z_from, z_to)`` along that frame's z axis, or ``("sphere", radius)``.
    """

    d: float  # m
    a: float  # m
    alpha: float  # rad
    mass: float  # kg
    com: tuple[float, float, float]  # m, in DH frame i
    inertia: tuple[float, float, float]  # kg m^2, principal about the CM, DH frame i axes
    shape: tuple


@dataclasses.dataclass(frozen=True)
class TipSpec:
    """A rigid payload (gripper, container) lumped into the last link, and the ee frame.

    Given in the last DH frame: its mass (kg), CM (m), principal inertia
    about its CM (kg m^2), a box of collision geometry ``size`` centred at
    ``box_center``, and the end-effector frame origin ``ee``.
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    size: tuple[float, float, float]
    box_center: tuple[float, float, float]
    ee: tuple[float, float, float]


def _rot_x(alpha: float):
    import math

    c, s = math.cos(alpha), math.sin(alpha)
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def _apply(R, v):
    return tuple(sum(R[i][k] * v[k] for k in range(3)) for i in range(3))


def lumped_inertia(parts):
    """Mass, CM and inertia (3x3 about the CM) of rigid parts in one frame.

    ``parts``: ``(mass, com, I_cm)`` with ``I_cm`` a 3x3 nested sequence;
    parallel-axis theorem.
    """
    mass = sum(m for m, _, _ in parts)
    com = tuple(sum(m * c[i] for m, c, _ in parts) / mass for i in range(3))
    inertia = [[0.0] * 3 for _ in range(3)]
    for m, c, I in parts:
        r = [c[i] - com[i] for i in range(3)]
        r2 = sum(x * x for x in r)
        for i in range(3):
            for j in range(3):
                inertia[i][j] += I[i][j] + m * ((r2 if i == j else 0.0) - r[i] * r[j])
    return mass, com, inertia


def _shape_xml(shape) -> tuple[str, float]:
    if shape[0] == "cylinder":
        _, radius, z0, z1 = shape
        return f'<cylinder radius="{radius}" length="{abs(z1 - z0)}"/>', 0.5 * (z0 + z1)
    if shape[0] == "sphere":
        return f'<sphere radius="{shape[1]}"/>', 0.0
    raise ValueError(f"shape must be a cylinder or a sphere, got {shape!r}")


def dh_chain_urdf(name: str, base: BaseSpec, links: Sequence[DhLinkSpec], mount_xyz,
                  tip: TipSpec, comment: str = "") -> str:
    """URDF of a free-floating arm given by standard DH parameters.

    URDF link i is the DH frame i-1 rotated by ``q_i`` about its z axis (the
    joint axis); DH frame i is then fixed in it at ``Tz(d) Tx(a) Rx(alpha)``,
    which is where the CM and inertia of the parameter set are given and
    where joint i+1 sits. ``mount_xyz`` places DH frame 0 (joint 1) in the
    base frame, axes parallel to the base's. The tip payload is lumped into
    the last link; the ``ee`` frame is a massless fixed link.
    """
    out = ['<?xml version="1.0"?>']
    if comment:
        out.append("<!--\n" + comment.strip("\n") + "\n-->")
    out.append(f'<robot name="{name}">')
    out += _base_link_xml(base)
    parent, origin, rpy = "base", tuple(mount_xyz), (0.0, 0.0, 0.0)
    for i, link in enumerate(links, start=1):
        R = _rot_x(link.alpha)
        offset = (link.a, 0.0, link.d)
        # CM and inertia from DH frame i to the URDF link frame.
        com = tuple(o + c for o, c in zip(offset, _apply(R, link.com)))
        I = [[(R[r][0] * R[c][0] * link.inertia[0] + R[r][1] * R[c][1] * link.inertia[1]
               + R[r][2] * R[c][2] * link.inertia[2]) for c in range(3)] for r in range(3)]
        mass = link.mass
        shapes = [link.shape]
        if i == len(links):
            tip_com = tuple(o + c for o, c in zip(offset, _apply(R, tip.com)))
            tip_I = [[(R[r][0] * R[c][0] * tip.inertia[0] + R[r][1] * R[c][1] * tip.inertia[1]
                       + R[r][2] * R[c][2] * tip.inertia[2]) for c in range(3)] for r in range(3)]
            mass, com, I = lumped_inertia([(mass, com, I), (tip.mass, tip_com, tip_I)])
        out += [
            f'  <link name="link{i}">',
            "    <inertial>",
            f'      <origin xyz="{com[0]!r} {com[1]!r} {com[2]!r}" rpy="0 0 0"/>',
            f'      <mass value="{mass!r}"/>',
            f'      <inertia ixx="{I[0][0]!r}" ixy="{I[0][1]!r}" ixz="{I[0][2]!r}" '
            f'iyy="{I[1][1]!r}" iyz="{I[1][2]!r}" izz="{I[2][2]!r}"/>',
            "    </inertial>",
        ]
        for shape in shapes:
            xml, z = _shape_xml(shape)
            out += [f'    <visual><origin xyz="0 0 {z}"/><geometry>{xml}</geometry></visual>',
                    f'    <collision><origin xyz="0 0 {z}"/><geometry>{xml}</geometry></collision>']
        if i == len(links):
            c = tuple(o + v for o, v in zip(offset, _apply(R, tip.box_center)))
            out += [
                f'    <visual><origin xyz="{c[0]!r} {c[1]!r} {c[2]!r}" rpy="{link.alpha!r} 0 0"/>'
                f'<geometry><box size="{tip.size[0]} {tip.size[1]} {tip.size[2]}"/></geometry></visual>',
                f'    <collision><origin xyz="{c[0]!r} {c[1]!r} {c[2]!r}" rpy="{link.alpha!r} 0 0"/>'
                f'<geometry><box size="{tip.size[0]} {tip.size[1]} {tip.size[2]}"/></geometry></collision>']
        out += ["  </link>"] + _joint_xml(i, parent, origin, f"{rpy[0]!r} {rpy[1]!r} {rpy[2]!r}", "0 0 1")
        parent, origin, rpy = f"link{i}", offset, (link.alpha, 0.0, 0.0)
    ee = tuple(o + v for o, v in zip(origin, _apply(_rot_x(rpy[0]), tip.ee)))
    out += [
        '  <link name="ee"/>',
        '  <joint name="ee_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="ee"/>',
        f'    <origin xyz="{ee[0]!r} {ee[1]!r} {ee[2]!r}" rpy="{rpy[0]!r} 0 0"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(out) + "\n"

# Paper Table 1. Axes and radii are ours (the paper gives neither): an
# anthropomorphic z-y-z-y-z-y-z layout, and radii that make slender links.
PAPER_BASE = BaseSpec(mass=375.0, inertia=(280.0, 165.0, 250.0), size=(1.2, 1.2, 1.2))
PAPER_LINKS = (
    LinkSpec(0.17, 5.1, (0.03, 0.03, 0.03), "z", 0.10),
    LinkSpec(1.30, 18.8, (1.65, 1.65, 0.64), "y", 0.08),
    LinkSpec(0.17, 8.9, (0.15, 0.15, 0.03), "z", 0.08),
    LinkSpec(1.30, 12.0, (0.25, 0.25, 0.03), "y", 0.06),
    LinkSpec(0.17, 11.7, (0.26, 0.26, 0.03), "z", 0.06),
    LinkSpec(0.10, 5.5, (0.02, 0.02, 0.03), "y", 0.05),
    LinkSpec(0.00, 4.7, (0.01, 0.01, 0.02), "z", 0.05),
)
PAPER_MOUNT = (0.0, 0.0, 0.6)  # centre of the base's +z face

# A small robot with other axes and lateral joint offsets, so tests do not
# pass by a property of the paper's layout alone.
THREE_LINK_BASE = BaseSpec(mass=40.0, inertia=(3.0, 2.2, 2.6), size=(0.5, 0.4, 0.4))
THREE_LINK_LINKS = (
    LinkSpec(0.30, 2.0, (0.020, 0.018, 0.004), "x", 0.04),
    LinkSpec(0.45, 1.5, (0.030, 0.028, 0.002), "y", 0.035),
    LinkSpec(0.25, 0.8, (0.006, 0.005, 0.001), "z", 0.03),
)
THREE_LINK_MOUNT = (0.1, -0.05, 0.2)
THREE_LINK_OFFSETS = ((0.05, 0.0, 0.0), (0.0, -0.04, 0.0))


# The Sect. 7 robot: the OOS-Sim satellite (paper Sect. 7: 150 kg,
# diag(21.8, 15.0, 18.88) kg m^2) carrying a KUKA LWR 4+ class arm.
#
# Arm parameters: C. Gaz, F. Flacco, A. De Luca, "Identifying the dynamic
# model used by the KUKA LWR: a reverse engineering approach", IEEE ICRA
# 2014, pp. 1386-1392: standard DH table (a = 0; alpha = pi/2, -pi/2,
# -pi/2, pi/2, pi/2, -pi/2, 0; d3 = 0.4 m, d5 = 0.39 m, other d = 0, frame
# 0 at the shoulder) and, per link, mass, CM in the DH frame and principal
# inertia about the CM. Transcribed from the RobCoGen model generated from
# that set in github.com/lasithagt/admm,
# plant-models/RobCodGen/generated/inertia_properties.impl.h; Peter Corke's
# Robotics Toolbox for MATLAB (models/mdl_LWR.m, dynamic version citing the
# same paper) agrees on every value but link 1's inertia and link 4's CM y,
# which it lists as (0.0038, 0.0038, 0.0036) kg m^2 and 0.007 m (we keep
# the RobCoGen values, 0.1/0.09/0.02 and 0.067). Combined with the usual
# LWR 4+ link lengths (0.31 / 0.4 / 0.39 / 0.078 m): base flange to
# shoulder 0.31 m, wrist to flange 0.078 m.
# Ours (no published source): the satellite as a uniform box whose edges
# give exactly the paper's inertias at 150 kg, the arm mounted at the centre
# of its +z face, the collision radii, and the gripper-with-container
# payload (1.2 kg, a uniform 0.08 x 0.08 x 0.12 m box on the flange) with
# the ee frame at its far face, axes of DH frame 7.
def _box_edges(mass: float, inertia: tuple[float, float, float]) -> tuple[float, float, float]:
    """Edges of the uniform box of ``mass`` with principal ``inertia`` (Ix = m (b^2 + c^2) / 12...)."""
    ix, iy, iz = (12.0 * i / mass for i in inertia)
    half = 0.5 * (ix + iy + iz)
    return tuple(round((half - i) ** 0.5, 6) for i in (ix, iy, iz))


_HALF_PI = 1.5707963267948966
LWR_SATELLITE_BASE = BaseSpec(mass=150.0, inertia=(21.8, 15.0, 18.88),
                              size=_box_edges(150.0, (21.8, 15.0, 18.88)))
LWR_LINKS = (
    DhLinkSpec(0.0, 0.0, _HALF_PI, 4.0, (0.0, -0.03, 0.12), (0.1, 0.09, 0.02), ("cylinder", 0.07, -0.31, 0.0)),
    DhLinkSpec(0.0, 0.0, -_HALF_PI, 4.0, (0.0003, 0.059, 0.042), (0.05, 0.018, 0.044), ("sphere", 0.07)),
    DhLinkSpec(0.4, 0.0, -_HALF_PI, 3.0, (0.0, 0.03, 0.13), (0.08, 0.075, 0.01), ("cylinder", 0.06, 0.0, 0.4)),
    DhLinkSpec(0.0, 0.0, _HALF_PI, 2.7, (0.0, 0.067, 0.034), (0.03, 0.01, 0.029), ("sphere", 0.06)),
    DhLinkSpec(0.39, 0.0, _HALF_PI, 1.7, (0.0001, 0.021, 0.076), (0.02, 0.018, 0.005), ("cylinder", 0.055, 0.0, 0.39)),
    DhLinkSpec(0.0, 0.0, -_HALF_PI, 1.8, (0.0, 0.0006, 0.0004), (0.005, 0.0036, 0.0047), ("sphere", 0.05)),
    DhLinkSpec(0.0, 0.0, 0.0, 0.3, (0.0, 0.0, 0.02), (0.001, 0.001, 0.001), ("cylinder", 0.04, 0.0, 0.078)),
)
_GRIPPER_MASS, _GRIPPER_BOX = 1.2, (0.08, 0.08, 0.12)
LWR_TIP = TipSpec(
    mass=_GRIPPER_MASS, com=(0.0, 0.0, 0.078 + 0.06),
    inertia=tuple(_GRIPPER_MASS * (_GRIPPER_BOX[j] ** 2 + _GRIPPER_BOX[k] ** 2) / 12.0
                  for j, k in ((1, 2), (0, 2), (0, 1))),
    size=_GRIPPER_BOX, box_center=(0.0, 0.0, 0.078 + 0.06), ee=(0.0, 0.0, 0.078 + 0.12))
LWR_MOUNT = (0.0, 0.0, 0.5 * LWR_SATELLITE_BASE.size[2] + 0.31)  # shoulder above the +z face centre
LWR_COMMENT = """
lwr_satellite: the paper's Sect. 7 set-up (OOS-Sim): a 150 kg satellite,
inertia diag(21.8, 15.0, 18.88) kg m^2, carrying a 7-DoF KUKA LWR 4+ class
arm and a gripper with a container. Generated by models/chain.py (see the
comment above LWR_LINKS there for every number's source): arm DH table,
masses, CMs and inertias from Gaz, Flacco, De Luca, ICRA 2014 (the
dynamic model used by the KUKA LWR). Do not edit by hand.
"""


def write_shipped_models(directory: Path = Path(__file__).parent) -> None:
    (directory / "paper_robot.urdf").write_text(
        chain_urdf("paper_robot", PAPER_BASE, PAPER_LINKS, PAPER_MOUNT))
    (directory / "three_link_robot.urdf").write_text(
        chain_urdf("three_link_robot", THREE_LINK_BASE, THREE_LINK_LINKS,
                   THREE_LINK_MOUNT, THREE_LINK_OFFSETS))
    (directory / "lwr_satellite.urdf").write_text(
        dh_chain_urdf("lwr_satellite", LWR_SATELLITE_BASE, LWR_LINKS, LWR_MOUNT, LWR_TIP, LWR_COMMENT))


if __name__ == "__main__":
    write_shipped_models()


def mesh_arm_sdf(mesh_uri: str, links, damping: float = 0.0) -> str:
    """An SDF arm of the user's own kind: a 150 kg box bus (its base, link ``bus``) and revolute
    links ``l1``, ``l2``, ... whose collision geometry is one mesh file each (``mesh_uri``,
    relative to the SDF). ``links``: ``(mass kg, parent link, "x y z" of the joint in the parent,
    "x y z" axis)`` per link; each link's frame is 0.2 m along +z from its joint; effort limit
    80 N m, viscous ``damping`` (N m s/rad)."""
    body = "".join(f"""
    <link name="l{i}">
      <pose relative_to="j{i}">0 0 0.2 0 0 0</pose>
      <inertial><mass>{mass}</mass><inertia><ixx>0.05</ixx><iyy>0.05</iyy><izz>0.01</izz></inertia></inertial>
      <collision name="c"><pose>0 0 0 0 0 0</pose><geometry><mesh><uri>{mesh_uri}</uri></mesh></geometry></collision>
    </link>
    <joint name="j{i}" type="revolute">
      <pose relative_to="{parent}">{xyz} 0 0 0</pose>
      <parent>{parent}</parent><child>l{i}</child>
      <axis><xyz>{axis}</xyz><limit><effort>80</effort></limit><dynamics><damping>{damping:g}</damping></dynamics></axis>
    </joint>""" for i, (mass, parent, xyz, axis) in enumerate(links, start=1))
    return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="sdf_arm">
    <link name="bus">
      <inertial><mass>150.0</mass><inertia><ixx>20</ixx><iyy>25</iyy><izz>22</izz></inertia></inertial>
      <collision name="c"><geometry><box><size>0.8 0.8 0.8</size></box></geometry></collision>
    </link>{body}
  </model>
</sdf>
"""
