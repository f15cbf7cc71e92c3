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
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">']
    ix, iy, iz = base.inertia
    sx, sy, sz = base.size
    out += [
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
            f'  <joint name="joint{i}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            f'    <origin xyz="{origin[0]} {origin[1]} {origin[2]}" rpy="0 0 0"/>',
            f'    <axis xyz="{_AXES[link.axis]}"/>',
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


def write_shipped_models(directory: Path = Path(__file__).parent) -> None:
    (directory / "paper_robot.urdf").write_text(
        chain_urdf("paper_robot", PAPER_BASE, PAPER_LINKS, PAPER_MOUNT))
    (directory / "three_link_robot.urdf").write_text(
        chain_urdf("three_link_robot", THREE_LINK_BASE, THREE_LINK_LINKS,
                   THREE_LINK_MOUNT, THREE_LINK_OFFSETS))


if __name__ == "__main__":
    write_shipped_models()
