"""Objects that Drake's contact solver makes contacts with: free-floating targets and fixtures.

``add_objects`` puts the scenario's ``objects`` in the plant (before ``Finalize``): each a
rigid body of its own model instance with one collision and visual shape (box, sphere,
cylinder, capsule), free-floating, or welded to the world with ``fixed``. The robot's
collision geometry gets the robot's contact material (``set_robot_contact_material``);
robot-robot pairs stay filtered (``diagrams.systems.robot.add_orbital_plant``), so the
solver's contacts are object-robot and object-object ones only.

``SolverContactTruth`` turns the plant's ``ContactResults`` into what the metrics compare
the observers with: the total force the solver applies on the robot, its moment about the
world origin, and the force-weighted contact point, all in the world frame.

Contact: point contact (Hunt-Crossley penalty with the materials' stiffness and
dissipation) on the continuous plant, or hydroelastic with point-contact fallback
(``contact_solver.model``).
"""

import dataclasses
import math
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    Box,
    CalcVolume,
    Capsule,
    Cylinder,
    ProximityProperties,
    Role,
    RoleAssign,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import ContactModel, ContactResults, CoulombFriction
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import CalcSpatialInertia, RotationalInertia, SpatialInertia
from pydrake.systems.framework import ValueProducer

from diagrams.systems.checks import ScenarioError, non_negative, one_of, positive, vector3
from observers.leaf_system import WitnessFreeLeafSystem

OBJECT_SHAPES = ("box", "sphere", "cylinder", "capsule")
SHAPE_SIZES = {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2}  # box edges; radius; radius and length
CONTACT_MODELS = {"point": ContactModel.kPoint, "hydroelastic_with_fallback": ContactModel.kHydroelasticWithFallback}


@dataclasses.dataclass
class ContactMaterialConfig:
    """How a body's surface takes contact from Drake's solver (``contact_properties``)."""

    stiffness: float = 1.0e5  # N/m, point contact (penalty)
    dissipation: float = 2.0  # s/m, Hunt-Crossley
    friction: float = 0.3  # Coulomb, static = dynamic
    hydroelastic_modulus: float = 1.0e7  # Pa (contact_solver.model: hydroelastic_with_fallback)
    resolution_hint: float = 0.05  # m, the hydroelastic mesh's edge length

    def check(self, path: str) -> None:
        positive(self.stiffness, f"{path}.stiffness", "N/m")
        non_negative(self.dissipation, f"{path}.dissipation")
        non_negative(self.friction, f"{path}.friction")
        positive(self.hydroelastic_modulus, f"{path}.hydroelastic_modulus", "Pa")
        positive(self.resolution_hint, f"{path}.resolution_hint", "m")


@dataclasses.dataclass
class ContactSolverConfig:
    """Contacts that Drake's solver makes between ``objects`` and the robot (and between
    objects); robot-robot pairs are filtered. ``model``: point | hydroelastic_with_fallback."""

    model: str = "point"
    robot: ContactMaterialConfig = dataclasses.field(default_factory=ContactMaterialConfig)
    objects: ContactMaterialConfig = dataclasses.field(default_factory=ContactMaterialConfig)  # unless an object has its own

    def check(self, path: str) -> None:
        one_of(self.model, tuple(CONTACT_MODELS), f"{path}.model")
        self.robot.check(f"{path}.robot")
        self.objects.check(f"{path}.objects")


@dataclasses.dataclass
class ObjectConfig:
    """A rigid object in the scene (``add_objects``): a free-floating target, or
    ``fixed`` in the inertial frame (a fixture). ``size``: box edges (3); sphere radius (1);
    cylinder or capsule radius and length along the object's z (2), m. Mass (kg) or
    ``density`` (kg/m^3, then the mass is the solid shape's); inertia about the CM (kg m^2,
    empty: the solid shape's). Pose and ``velocity`` (``[w; v]``, rad/s and m/s) in W."""

    name: str = ""
    shape: str = "box"
    size: typing.List[float] = dataclasses.field(default_factory=lambda: [0.2, 0.2, 0.2])
    mass: float = 10.0
    density: typing.Optional[float] = None
    inertia_diagonal: typing.List[float] = dataclasses.field(default_factory=list)
    xyz: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    velocity: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0] * 6)
    fixed: bool = False
    contact: typing.Optional[ContactMaterialConfig] = None  # default: contact_solver.objects

    def check(self, path: str) -> None:
        """The object's own fields (its name against the others': ``check_objects``)."""
        if not self.name.isidentifier():
            raise ScenarioError(f"{path}.name: must be a name (letters, digits, _), got {self.name!r}")
        one_of(self.shape, OBJECT_SHAPES, f"{path}.shape")
        if len(self.size) != SHAPE_SIZES[self.shape] or not all(v > 0 and math.isfinite(v) for v in self.size):
            raise ScenarioError(f"{path}.size: a {self.shape} takes {SHAPE_SIZES[self.shape]} positive numbers "
                                f"(m), got {self.size!r}")
        if self.density is not None:
            positive(self.density, f"{path}.density", "kg/m^3")
        else:
            positive(self.mass, f"{path}.mass", "kg")
        if self.inertia_diagonal:
            vector3(self.inertia_diagonal, f"{path}.inertia_diagonal")
            a, b, d = self.inertia_diagonal
            if not (min(a, b, d) > 0 and a + b >= d and b + d >= a and d + a >= b):
                raise ScenarioError(f"{path}.inertia_diagonal: must be positive and satisfy the triangle "
                                    f"inequality, got {self.inertia_diagonal!r}")
        vector3(self.xyz, f"{path}.xyz")
        vector3(self.rpy_deg, f"{path}.rpy_deg")
        if len(self.velocity) != 6:
            raise ScenarioError(f"{path}.velocity: expected 6 numbers [w (rad/s); v (m/s)] in W, "
                                f"got {len(self.velocity)}")
        if self.fixed and any(self.velocity):
            raise ScenarioError(f"{path}.velocity: a fixed object does not move; remove the velocity or fixed")
        if self.contact is not None:
            self.contact.check(f"{path}.contact")


def check_objects(objects, contact_solver: ContactSolverConfig, robot_bodies) -> None:
    """The scenario's ``contact_solver`` and ``objects``: each node's own check, and names
    unique among the objects and the robot's bodies."""
    contact_solver.check("contact_solver")
    names = set()
    for i, o in enumerate(objects):
        path = f"objects[{i}]"
        if o.name.isidentifier() and (o.name in names or o.name in robot_bodies):
            raise ScenarioError(f"{path}.name: {o.name!r} is already the name of "
                                + ("another object" if o.name in names else "a robot body"))
        o.check(path)
        names.add(o.name)


def shape_of(config):
    """The Drake shape of an ``ObjectConfig`` (``size``: box edges; radius; radius, length)."""
    size = config.size
    return {"box": lambda: Box(*size), "sphere": lambda: Sphere(size[0]),
            "cylinder": lambda: Cylinder(size[0], size[1]), "capsule": lambda: Capsule(size[0], size[1])}[
        config.shape]()


def object_mass(config) -> float:
    """``mass``, or ``density`` times the shape's volume (Drake's ``CalcVolume``)."""
    return config.density * CalcVolume(shape_of(config)) if config.density is not None else config.mass


def contact_properties(material, model: str) -> ProximityProperties:
    """Proximity properties of a ``ContactMaterialConfig``: point stiffness (N/m), Hunt-Crossley
    dissipation (s/m), Coulomb friction; for hydroelastic, a compliant hydroelastic modulus (Pa)."""
    props = ProximityProperties()
    AddContactMaterial(dissipation=material.dissipation, point_stiffness=material.stiffness,
                       friction=CoulombFriction(material.friction, material.friction), properties=props)
    if model == "hydroelastic_with_fallback":
        AddCompliantHydroelasticProperties(resolution_hint=material.resolution_hint,
                                           hydroelastic_modulus=material.hydroelastic_modulus, properties=props)
    return props


def add_objects(plant, objects, contact_solver) -> None:
    """Add ``objects`` (``ObjectConfig`` list) to ``plant`` (registered with a SceneGraph, not
    finalized), with the scenario's contact model and materials."""
    plant.set_contact_model(CONTACT_MODELS[contact_solver.model])
    for config in objects:
        instance = plant.AddModelInstance(config.name)
        mass = object_mass(config)
        shape = shape_of(config)
        if config.inertia_diagonal:
            M = SpatialInertia.MakeFromCentralInertia(mass, np.zeros(3), RotationalInertia(*config.inertia_diagonal))
        else:  # the solid shape's, about its centre (Drake's CalcSpatialInertia at the mass's density)
            M = CalcSpatialInertia(shape, mass / CalcVolume(shape))
        body = plant.AddRigidBody(config.name, instance, M)
        material = config.contact if config.contact is not None else contact_solver.objects
        plant.RegisterCollisionGeometry(body, RigidTransform(), shape, f"{config.name}_collision",
                                        contact_properties(material, contact_solver.model))
        plant.RegisterVisualGeometry(body, RigidTransform(), shape, f"{config.name}_visual",
                                     [0.85, 0.55, 0.2, 1.0])
        X_WO = object_pose(config)
        if config.fixed:
            plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WO)
        else:
            plant.SetDefaultFloatingBaseBodyPose(body, X_WO)


def object_pose(config) -> RigidTransform:
    return RigidTransform(RollPitchYaw(np.radians(config.rpy_deg)), np.asarray(config.xyz, float))


# Objects that touch the robot or each other within this depth at t = 0 are accepted (rounding of
# a pose given to touch exactly); a deeper overlap is refused. At the default 1e5 N/m it is 0.1 N.
TOUCHING_TOLERANCE = 1e-6  # m


def thickness(shape) -> float:
    """The shape's smallest extent (m): twice the smallest half width of its oriented bounding
    box (Drake's ``CalcObb``): a box's shortest edge, a sphere's or capsule's diameter, a
    cylinder's diameter or length; for a mesh, its box's thinnest side. An object moving
    further than about half of it in one integrator step can pass through unseen."""
    from pydrake.geometry import CalcObb

    obb = CalcObb(shape)
    return 2.0 * float(min(obb.half_width())) if obb is not None else float("inf")


def surface_speed(config) -> float:
    """The fastest speed of a point of the object at t = 0 (m/s): ``|v|`` of its centre plus
    ``|w|`` times its bounding box's half diagonal."""
    from pydrake.geometry import CalcObb

    w, v = np.asarray(config.velocity[:3], float), np.asarray(config.velocity[3:], float)
    return float(np.linalg.norm(v) + np.linalg.norm(w) * np.linalg.norm(CalcObb(shape_of(config)).half_width()))


def robot_thinnest_geometry(plant, scene_graph, robot) -> tuple[float, str]:
    """``(thickness, body name)`` of the robot's thinnest collision geometry (``thickness``)."""
    inspector = scene_graph.model_inspector()
    best = (float("inf"), "")
    for index in plant.GetBodyIndices(robot.instance):
        body = plant.get_body(index)
        for geometry in plant.GetCollisionGeometriesForBody(body):
            best = min(best, (thickness(inspector.GetShape(geometry)), body.name()))
    return best


def initial_overlaps(plant, scene_graph, robot, joint_angles, objects, tolerance: float = TOUCHING_TOLERANCE):
    """The overlaps at t = 0 that Drake's contact solver would meet first: ``[(object index,
    what it overlaps, depth in m)]``, deepest first per object, for the pairs the simulated
    plant keeps (object-robot and object-object; robot-robot pairs and two fixed objects,
    both welded to the world, are filtered there).

    ``plant``, ``scene_graph``: the robot's finalized plant with its collision geometry
    (``shared_orbital_plant``, no objects in it); ``joint_angles`` (rad) as the run starts,
    the base at the identity (``OrbitalRobotDiagram.set_initial_state``). The shapes are
    copied into a SceneGraph of their own with one frame per body at its initial pose, so
    the check costs milliseconds and builds no second plant.
    """
    from pydrake.common.value import AbstractValue
    from pydrake.geometry import (CollisionFilterDeclaration, FramePoseVector, GeometryFrame, GeometryInstance,
                                  GeometrySet, SceneGraph)

    context = plant.CreateDefaultContext()
    for joint, angle in zip(robot.joints, joint_angles):
        joint.set_angle(context, angle)
    inspector = scene_graph.model_inspector()
    check = SceneGraph()
    source = check.RegisterSource("initial_scene")
    poses = FramePoseVector()
    owner, robot_ids, fixed_ids = {}, [], []  # geometry -> (object index or None, name)

    def add(name, X_WF, shapes, who):
        frame = check.RegisterFrame(source, GeometryFrame(name))
        poses.set_value(frame, X_WF)
        ids = []
        for X_FG, shape in shapes:
            geometry = check.RegisterGeometry(source, frame, GeometryInstance(X_FG, shape.Clone(), name))
            check.AssignRole(source, geometry, ProximityProperties())
            owner[geometry] = who
            ids.append(geometry)
        return ids

    for index in plant.GetBodyIndices(robot.instance):
        body = plant.get_body(index)
        shapes = [(inspector.GetPoseInFrame(g), inspector.GetShape(g))
                  for g in plant.GetCollisionGeometriesForBody(body)]
        if shapes:
            robot_ids += add(body.name(), plant.EvalBodyPoseInWorld(context, body), shapes,
                             (None, f"robot body {body.name()!r}"))
    for i, config in enumerate(objects):
        ids = add(config.name, object_pose(config), [(RigidTransform(), shape_of(config))],
                  (i, f"object {config.name!r} (objects[{i}])"))
        if config.fixed:
            fixed_ids += ids
    filters = CollisionFilterDeclaration().ExcludeWithin(GeometrySet(robot_ids))
    if fixed_ids:
        filters.ExcludeWithin(GeometrySet(fixed_ids))
    check.collision_filter_manager().Apply(filters)
    check_context = check.CreateDefaultContext()
    check.get_source_pose_port(source).FixValue(check_context, AbstractValue.Make(poses))
    query = check.get_query_output_port().Eval(check_context)
    found = {}
    for pair in query.ComputePointPairPenetration():
        if pair.depth <= tolerance:
            continue
        a, b = owner[pair.id_A], owner[pair.id_B]
        for (i, _), (_, other) in ((a, b), (b, a)):
            if i is not None and pair.depth > found.get(i, (0.0, ""))[0]:
                found[i] = (pair.depth, other)
    return [(i, other, depth) for i, (depth, other) in sorted(found.items())]


def set_robot_contact_material(plant, scene_graph, robot, contact_solver) -> None:
    """Give the robot's collision geometry the scenario's robot contact material."""
    props = contact_properties(contact_solver.robot, contact_solver.model)
    for index in plant.GetBodyIndices(robot.instance):
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(index)):
            # the scenario's material replaces the model file's
            scene_graph.AssignRole(plant.get_source_id(), geometry, ProximityProperties(props), RoleAssign.kReplace)


def set_object_states(plant, plant_context, objects) -> None:
    """Initial pose and spatial velocity (``[w; v]`` in W) of every free object (``ObjectConfig``s)."""
    for config in objects:
        if config.fixed:
            continue
        body = plant.GetBodyByName(config.name)
        plant.SetFloatingBaseBodyPoseInWorldFrame(plant_context, body, object_pose(config))
        w, v = np.asarray(config.velocity[:3], float), np.asarray(config.velocity[3:], float)
        plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity(w, v))


class SolverContactTruth(WitnessFreeLeafSystem):
    """The contact solver's forces on the robot, from the plant's ``ContactResults``.

    Input port ``contact_results`` (abstract ``ContactResults``).
    Output ports, in W, over the point pairs (and hydroelastic patches, at their centroids)
    between a robot body and an object, of the force the solver applies on the robot:

    - ``wrench_on_robot`` (6): ``[f (N); m (N m, about the world origin)]``, their sum;
    - ``contact_point`` (4): ``[p (m, the force-weighted contact point); robot body (index
      into the plant's bodies, of the largest force)]``, ``[NaN x 3; -1]`` without contact;
    - ``body_wrenches`` (9 per robot body, in ``body_indices`` order): each body's ``[f (N);
      m (N m, about its point); its force-weighted contact point (m)]``, zeros without contact.
    """

    def __init__(self, plant, scene_graph, robot):
        super().__init__()
        self.set_name("solver_contact_truth")
        self.body_indices = [int(b) for b in plant.GetBodyIndices(robot.instance)]
        self._robot_bodies = set(self.body_indices)
        self._row = {b: k for k, b in enumerate(self.body_indices)}
        inspector = scene_graph.model_inspector()
        # geometry -> body, for hydroelastic patches (point pairs name their bodies)
        self._geometry_body = {g: int(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index())
                               for g in inspector.GetAllGeometryIds(Role.kProximity)}
        self.contact_results_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        # The robot's contacts, found once per change of the contact results for all outputs
        self._contacts = self.DeclareCacheEntry(
            "contacts_on_robot", ValueProducer(
                allocate=lambda: AbstractValue.Make([]),
                calc=lambda context, value: value.set_value(
                    self.forces_on_robot(self.contact_results_port.Eval(context)))),
            prerequisites_of_calc={self.input_port_ticket(self.contact_results_port.get_index())})
        self.wrench_on_robot_port = self.DeclareVectorOutputPort(
            "wrench_on_robot", 6, lambda c, o: o.SetFromVector(self._contact(c)[:6]))
        self.contact_point_port = self.DeclareVectorOutputPort(
            "contact_point", 4, lambda c, o: o.SetFromVector(self._contact(c)[6:]))
        self.body_wrenches_port = self.DeclareVectorOutputPort(
            "body_wrenches", 9 * len(self.body_indices), self._calc_body_wrenches)

    def forces_on_robot(self, results) -> list:
        """``(robot body index, force on it in W, application point in W)`` of every contact."""
        out = []
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            f_B = np.asarray(info.contact_force())  # on body B, in W
            if b in self._robot_bodies and a not in self._robot_bodies:
                out.append((b, f_B, np.asarray(info.contact_point())))
            elif a in self._robot_bodies and b not in self._robot_bodies:
                out.append((a, -f_B, np.asarray(info.contact_point())))
        for k in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(k)
            surface = info.contact_surface()
            a, b = self._geometry_body[surface.id_M()], self._geometry_body[surface.id_N()]
            F_Ac_W = info.F_Ac_W()  # on the body of geometry M, at the centroid
            f_A = np.asarray(F_Ac_W.translational())
            point = np.asarray(surface.centroid())
            if a in self._robot_bodies and b not in self._robot_bodies:
                out.append((a, f_A, point))
            elif b in self._robot_bodies and a not in self._robot_bodies:
                out.append((b, -f_A, point))
        return out

    def _calc_body_wrenches(self, context, output) -> None:
        out = np.zeros((len(self.body_indices), 9))
        weight = np.zeros(len(self.body_indices))
        contacts = self._contacts.Eval(context)
        for body, force, point in contacts:
            k = self._row[body]
            out[k, 0:3] += force
            out[k, 6:9] += np.linalg.norm(force) * point
            weight[k] += np.linalg.norm(force)
        for k in np.flatnonzero(weight > 0):
            out[k, 6:9] /= weight[k]
        for body, force, point in contacts:  # moments about each body's own point
            k = self._row[body]
            out[k, 3:6] += np.cross(point - out[k, 6:9], force)
        output.SetFromVector(out.ravel())

    def _contact(self, context) -> np.ndarray:
        contacts = self._contacts.Eval(context)
        out = np.zeros(10)
        out[6:9], out[9] = np.nan, -1.0
        if contacts:
            forces = np.array([f for _, f, _ in contacts])
            points = np.array([p for _, _, p in contacts])
            out[0:3] = forces.sum(axis=0)
            out[3:6] = np.cross(points, forces).sum(axis=0)
            weights = np.linalg.norm(forces, axis=1)
            if weights.sum() > 0:
                out[6:9] = weights @ points / weights.sum()
            out[9] = contacts[int(np.argmax(weights))][0]
        return out
