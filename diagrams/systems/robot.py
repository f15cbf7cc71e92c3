"""The orbital plant: a continuous ``MultibodyPlant`` of one robot, gravity off."""

import dataclasses
import threading
import typing

from pydrake.geometry import CollisionFilterDeclaration
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

import numpy as np

from diagrams.systems.checks import ScenarioError, non_negative, vector3
from models import RobotHandles, add_robot
from models.description import ModelError, as_description



@dataclasses.dataclass
class MountConfig:
    """An arm alone on a box-shaped bus (``models.description.Mount``): the bus is the free
    base, ``arm_root`` is welded to it at ``xyz`` (m) and ``rpy_deg`` in the bus frame."""

    arm_root: str = ""
    mass: float = 200.0  # kg
    inertia_diagonal: typing.List[float] = dataclasses.field(default_factory=lambda: [30.0, 30.0, 30.0])  # kg m^2
    size: typing.List[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0, 1.0])  # m
    xyz: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.5])  # m
    rpy_deg: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclasses.dataclass
class RobotConfig:
    """How a model file becomes the free-floating robot (``models.description``); only with
    ``model:`` a URDF/SDF file. Paths are relative to the scenario file."""

    package_paths: typing.Dict[str, str] = dataclasses.field(default_factory=dict)  # package name -> folder
    mount: typing.Optional[MountConfig] = None  # an arm alone goes on a bus
    base_body: str = ""  # or: the model's own free-floating base
    end_effector_frame: str = ""  # what body: ee and the Sect. 7 controllers use (empty: ee, else the last link)
    weld_joints: typing.List[str] = dataclasses.field(default_factory=list)  # locked at their default position


def robot_description(model: str, config: typing.Optional[RobotConfig] = None):
    """The robot of a scenario's ``model`` and ``robot`` as a ``models.description.RobotDescription``
    (hashable: it keys the per-process plants; a file path relative to the working directory is
    made absolute)."""
    from pathlib import Path

    from models.description import MODEL_FILE_SUFFIXES, Mount, RobotDescription

    is_file = model.lower().endswith(MODEL_FILE_SUFFIXES)
    name = str(Path(model).resolve()) if is_file and not model.startswith("package://") else model
    r = config
    if r is None:
        return RobotDescription(model=name)
    if not is_file:
        raise ScenarioError(f"robot: applies only to a model file (.urdf or .sdf); {model!r} is a shipped model")
    mount = None
    if r.mount is not None:
        m = r.mount
        mount = Mount(arm_root=m.arm_root, mass=m.mass, inertia_diagonal=tuple(m.inertia_diagonal),
                      size=tuple(m.size), xyz=tuple(m.xyz), rpy_deg=tuple(m.rpy_deg))
    return RobotDescription(
        model=name,
        package_paths=tuple((key, str(Path(folder).resolve())) for key, folder in r.package_paths.items()),
        mount=mount, base_body=r.base_body, end_effector_frame=r.end_effector_frame,
        weld_joints=tuple(r.weld_joints))


@dataclasses.dataclass
class JointTorqueErrorConfig:
    """Unmodelled joint torques ``tau_err(q) = gravity_fraction * tau_g(q)``.

    ``tau_g(q)`` is the arm's joint gravity torque in a uniform field
    ``gravity`` (m/s^2, fixed in the base frame B): the residual of an
    imperfect gravity compensation (the OOS-Sim facility's, paper Sect. 7.1).
    It acts on the plant (``diagrams.systems.control.apply_base_actuation``); neither the
    torque sensors nor the observers know it.
    """

    gravity_fraction: float = 0.0
    gravity: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, -9.81])

    def check(self, path: str) -> None:
        non_negative(self.gravity_fraction, f"{path}.gravity_fraction")
        vector3(self.gravity, f"{path}.gravity")


@dataclasses.dataclass
class BodyModelErrorConfig:
    """One body's inertial error in the observers' model (``ModelErrorConfig.bodies``)."""

    mass_scale: float = 1.0
    inertia_scale: float = 1.0  # rotational inertia about the CM
    com_offset: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, body frame

    def check(self, path: str) -> None:
        for key in ("mass_scale", "inertia_scale"):
            if not getattr(self, key) > 0:
                raise ScenarioError(f"{path}.{key}: must be a positive factor, got {getattr(self, key)!r}")
        vector3(self.com_offset, f"{path}.com_offset")


@dataclasses.dataclass
class ModelErrorConfig:
    """The observers' model differs from the plant (the plant stays exact; ``model_error_inertias``).

    ``mass_scale`` and ``inertia_scale``: one factor per arm link, in the
    observers' joint order (the child body of each joint; empty: 1);
    ``com_offset`` (m): added to every arm link's CM, in the link frame;
    ``bodies``: errors of bodies by name (any body of the robot, the base and
    welded bodies included), on top of the per-link ones;
    ``joint_torque_error``: unmodelled configuration-dependent joint torques.
    """

    mass_scale: typing.List[float] = dataclasses.field(default_factory=list)
    inertia_scale: typing.List[float] = dataclasses.field(default_factory=list)
    com_offset: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    bodies: typing.Dict[str, BodyModelErrorConfig] = dataclasses.field(default_factory=dict)
    joint_torque_error: JointTorqueErrorConfig = dataclasses.field(default_factory=JointTorqueErrorConfig)

    def changes_inertia(self) -> bool:
        return bool(self.mass_scale or self.inertia_scale or any(self.com_offset) or self.bodies)

    def check(self, path: str, num_joints: int, bodies, label: str) -> None:
        n = num_joints
        for name in ("mass_scale", "inertia_scale"):
            values = getattr(self, name)
            if values and len(values) != n:
                raise ScenarioError(f"{path}.{name}: model {label!r} has {n} links, got {len(values)} "
                                    "values (or leave it empty)")
            for i, v in enumerate(values):
                if not v > 0:
                    raise ScenarioError(f"{path}.{name}[{i}]: must be a positive factor, got {v!r}")
        vector3(self.com_offset, f"{path}.com_offset")
        for name, b in self.bodies.items():
            where = f"{path}.bodies.{name}"
            if name not in bodies:
                raise ScenarioError(f"{where}: unknown body {name!r}; bodies of {label}: {', '.join(bodies)}")
            b.check(where)
        self.joint_torque_error.check(f"{path}.joint_torque_error")

def add_orbital_plant(builder: DiagramBuilder, model="paper_robot", objects=(), contact_solver=None,
                      collision_geometry: bool = True):
    """Add a continuous plant (``time_step=0``) with the robot and zero gravity.

    ``model``: a shipped model's name or a ``models.description.RobotDescription``.
    The robot's collision geometry is for contact isolation and for Drake's
    contact solver; collisions among its own bodies are filtered out, so the
    only external forces are the ones fed to the applied spatial force port (a
    self-collision would otherwise be a real, unscripted contact that the
    observers duly report).

    ``objects`` (``ObjectConfig``s, with the scenario's ``contact_solver``): rigid bodies that
    Drake's contact solver makes contacts with (``diagrams.systems.objects``); none by default.

    ``collision_geometry=False`` (no ``objects`` allowed): the robot without its collision
    geometry, drawn by its visual geometry as before. With no collision geometry at all the
    continuous plant makes no contact query at its integrator stages, where SceneGraph
    would otherwise update every geometry's pose for nothing to touch. For a simulated
    diagram without objects; isolation reads the shapes from a plant that has them
    (``shared_orbital_plant``).

    Returns ``(plant, scene_graph, robot)``; the plant is finalized.
    """
    if objects and not collision_geometry:
        raise ValueError("add_orbital_plant: objects need the robot's collision geometry (collision_geometry=True)")
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    robot = add_robot(plant, model, collision_geometry=collision_geometry)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    if objects:
        from diagrams.systems.objects import add_objects, set_robot_contact_material

        add_objects(plant, objects, contact_solver)
        set_robot_contact_material(plant, scene_graph, robot, contact_solver)
    try:
        plant.Finalize()
    except RuntimeError as e:  # a model file Drake cannot make a plant of: say which key brought it
        if not robot.description.is_file:
            raise
        raise ModelError(f"model: Drake cannot build a plant of {robot.description.label}: {e}") from None
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(robot.instance)]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(bodies)))
    return plant, scene_graph, robot


def make_orbital_plant(model="paper_robot", gravity=None) -> tuple[MultibodyPlant, RobotHandles]:
    """A standalone finalized plant of the robot (no diagram, no geometry), gravity off.

    ``gravity`` (m/s^2, in W) turns it on, for computing gravity torques only.
    """
    plant = MultibodyPlant(time_step=0.0)
    robot = add_robot(plant, model)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0] if gravity is None else gravity)
    plant.Finalize()
    return plant, robot


def orbital_plant_from_urdf(text: str, model: str = "") -> tuple[MultibodyPlant, RobotHandles]:
    """A standalone finalized plant (no diagram), gravity off, of a robot given as URDF text
    (generated test and benchmark robots)."""
    from pydrake.multibody.parsing import Parser

    from models import robot_handles

    plant = MultibodyPlant(time_step=0.0)
    (instance,) = Parser(plant).AddModelsFromString(text, "urdf")
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return plant, robot_handles(plant, instance, model)


def model_error_inertias(plant, robot: RobotHandles, error) -> dict:
    """The inertias the observers believe under ``error`` (a ``ModelErrorConfig``), where they
    differ from the plant's: ``{body index: SpatialInertia}`` (about the body origin, body frame).

    Per arm link ``i`` (``robot.links``, the observers' joint order): mass times
    ``mass_scale[i]``, rotational inertia about the CM times ``inertia_scale[i]`` (empty
    lists: 1), CM moved by ``com_offset`` (m, link frame); then per body named in
    ``bodies`` its own factors and offset, on top. The base changes only through ``bodies``.
    """
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    factors = {}  # body index -> [mass factor, inertia factor, CM offset]
    for i, link in enumerate(robot.links):
        factors[link.index()] = [error.mass_scale[i] if error.mass_scale else 1.0,
                                 error.inertia_scale[i] if error.inertia_scale else 1.0,
                                 np.asarray(error.com_offset, float)]
    for name, e in error.bodies.items():
        f = factors.setdefault(plant.GetBodyByName(name, robot.instance).index(), [1.0, 1.0, np.zeros(3)])
        f[0] *= e.mass_scale
        f[1] *= e.inertia_scale
        f[2] = f[2] + np.asarray(e.com_offset, float)
    out = {}
    for index, (ms, js, offset) in factors.items():
        if ms == 1.0 and js == 1.0 and not offset.any():
            continue
        M = plant.get_body(index).default_spatial_inertia()
        mass, p_com = M.get_mass(), M.get_com()
        I = M.CalcRotationalInertia().ShiftToCenterOfMass(mass, p_com).CopyToFullMatrix3() * js
        out[index] = SpatialInertia.MakeFromCentralInertia(
            mass * ms, p_com + offset, RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))
    return out


def check_joints_can_move(plant, robot: RobotHandles, joint_angles) -> None:
    """Raise ``ModelError`` naming the joint if the mass matrix at ``joint_angles`` (rad, the
    observers' order; the base at the identity) is singular.

    Drake's forward dynamics fails on it while simulating ("an internal mass matrix ... is
    not positive-definite"): a joint whose outboard bodies (its child and all that is welded
    or jointed beyond it) have no mass or inertia about its axis. A massless link welded to a
    massive one is fine, and so is a massless link between two joints while the bodies beyond
    give the inner joint inertia; a massless terminal link on a revolute joint is not. The
    test is the mass matrix scaled to unit diagonal: a zero diagonal entry names its joint, and
    an eigenvalue below 1e-10 (a rank lost to coupled joints, e.g. two coaxial joints with only
    a massless link between them) names the joints of its eigenvector."""
    context = plant.CreateDefaultContext()
    for joint, angle in zip(robot.joints, joint_angles):
        joint.set_angle(context, angle)
    M = plant.CalcMassMatrix(context)
    by_velocity = {j.velocity_start(): j for j in robot.joints}
    d = np.diag(M).copy()
    scale = max(float(d.max()), 1e-300)

    def refuse(joints):
        names = ", ".join(f"{j.name()!r} (moving {j.child_body().name()!r})" for j in joints)
        raise ModelError(f"model: joint {names} has no mass or inertia to move about its axis at the initial "
                         f"angles (the bodies outboard of it are massless), and Drake's forward dynamics fails "
                         f"on it; give the outboard link an <inertial> with mass and inertia, or list the joint "
                         f"under robot.weld_joints")

    flat = [by_velocity[k] for k in range(len(d)) if k in by_velocity and d[k] <= 1e-14 * scale]
    if flat:
        refuse(flat)
    if np.any(d <= 0):  # a base block without mass: nothing below can scale it
        raise ModelError(f"model: {robot.description.label} has no mass or inertia in some base direction")
    scaled = M / np.sqrt(np.outer(d, d))
    values, vectors = np.linalg.eigh(scaled)
    if values[0] < 1e-10:
        v = np.abs(vectors[:, 0])
        refuse([by_velocity[k] for k in np.argsort(-v) if k in by_velocity and v[k] > 0.1])


@dataclasses.dataclass(frozen=True)
class RobotSummary:
    num_joints: int
    body_names: tuple[str, ...]
    label: str  # how messages name the model


_PER_PROCESS: dict = {}
_PER_PROCESS_LOCK = threading.RLock()  # re-entrant: a build may use another entry


def per_process(key, build):
    """``build()``, made once per process for ``key`` (thread-safe: one build, every thread gets it).

    The one cache of offline helpers: the shared plant (``shared_orbital_plant``) and
    what is built on it once (``robot_summary``, ``diagrams.views.analysis.analysis_plant``,
    ``diagrams.campaigns.surface_contacts.study_locator``). What it holds is shared by every
    caller and thread, so it must be used as immutable: callers make their own plant
    contexts (``plant.CreateDefaultContext()``) or dynamics workspaces, never keep scratch in
    it. Never part of a simulated diagram.
    """
    with _PER_PROCESS_LOCK:
        if key not in _PER_PROCESS:
            _PER_PROCESS[key] = build()
        return _PER_PROCESS[key]


def shared_orbital_plant(model):
    """``(plant, scene_graph, robot)`` of ``model`` (a shipped name or a ``RobotDescription``;
    ``add_orbital_plant``, with its collision geometry, outside any built diagram), one per
    process (``per_process``)."""
    description = as_description(model)
    return per_process(("orbital_plant", description), lambda: add_orbital_plant(DiagramBuilder(), description))


def robot_summary(model) -> RobotSummary:
    description = as_description(model)
    return per_process(("robot_summary", description), lambda: _summary(*shared_orbital_plant(description)))


def _summary(plant, _scene_graph, robot) -> RobotSummary:
    names = tuple(plant.get_body(b).name() for b in plant.GetBodyIndices(robot.instance))
    return RobotSummary(num_joints=len(robot.joints), body_names=names, label=robot.description.label)
