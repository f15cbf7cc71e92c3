"""Contact force sources and the ground truth they imply."""

import dataclasses
import math
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import Body, MultibodyForces


from diagrams.systems.checks import ScenarioError, known_body, one_of, vector3
from models import RobotHandles
from observers.dynamics import FreeFloatingDynamics
from observers.leaf_system import WitnessFreeLeafSystem
from observers.scratch import PlantScratch, declare_scratch

CONTACT_FRAMES = ("world", "end_effector")
CONTACT_PROFILES = ("constant", "half_sine")


@dataclasses.dataclass
class ContactConfig:
    """A prescribed contact (``contacts[i]``), applied by ``apply_contacts_config``. ``point`` is
    in the body frame; ``force`` (N) and ``torque`` (N m) in the world frame, or in the model's
    end-effector frame with ``frame: end_effector``."""

    body: str = "link7"
    point: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    force: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    torque: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    start: float = 0.0  # s
    end: float = 0.0  # s
    # world: force/torque fixed in W; end_effector: fixed in the model's ee frame (turning with it)
    frame: str = "world"
    # constant: a step on [start, end); half_sine: sin(pi (t - start) / (end - start)) times the
    # force, a short impact's shape
    profile: str = "constant"

    def check(self, path: str, bodies, label: str, duration: float) -> None:
        known_body(self.body, bodies, label, f"{path}.body")
        one_of(self.frame, CONTACT_FRAMES, f"{path}.frame")
        one_of(self.profile, CONTACT_PROFILES, f"{path}.profile")
        for field in ("point", "force", "torque"):
            vector3(getattr(self, field), f"{path}.{field}")
        if self.start < 0:
            raise ScenarioError(f"{path}.start: {self.start} s is before the start of the run (0 s)")
        if self.end <= self.start:
            raise ScenarioError(f"{path}.end: {self.end} s must be after start ({self.start} s)")
        if self.end > duration:
            raise ScenarioError(f"{path}.end: {self.end} s is after the end of the run (duration {duration} s)")


def apply_contacts_config(contacts, builder, plant, robot) -> "ContactForceSource":
    """The prescribed contact forces (``ContactConfig``s); the caller connects its
    ``spatial_forces`` to the plant (``diagrams.systems.controllers.connect_spatial_forces``)."""
    source = builder.AddSystem(ContactForceSource([
        Contact(body=plant.GetBodyByName(c.body, robot.instance), point=np.array(c.point, float),
                force=np.array(c.force, float), torque=np.array(c.torque, float), start=c.start, end=c.end,
                profile=c.profile, expressed_in=robot.ee_frame if c.frame == "end_effector" else None)
        for c in contacts]))
    if source.body_poses_port is not None:
        builder.Connect(plant.get_body_poses_output_port(), source.body_poses_port)
    return source


@dataclasses.dataclass(frozen=True)
class Contact:
    """A wrench applied at a point of a body during ``[start, end)``.

    ``point`` in the body frame (m); ``force`` (N) and ``torque`` (N m)
    fixed in the world frame, or, with ``expressed_in`` a frame of the
    plant (the end-effector frame E), fixed in that frame and turning with
    it. ``profile``: ``constant`` (a step on ``[start, end)``) or
    ``half_sine`` (scaled by ``sin(pi (t - start) / (end - start))``, the
    shape of a short impact).
    """

    body: Body
    point: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    start: float
    end: float
    expressed_in: object = None  # a Frame, or None for the world frame
    profile: str = "constant"

    def active(self, t: float) -> bool:
        return self.start <= t < self.end

    def profile_factor(self, t: float) -> float:
        """The profile's factor at ``t`` while the contact acts (``ContactForceSource`` keeps
        which contacts act: at a stage that ends a window's last step, ``t`` is its end)."""
        if self.profile == "half_sine":
            return float(np.sin(np.pi * (t - self.start) / (self.end - self.start)))
        return 1.0


# The period of an edge's event: longer than any run, so it fires once (at its offset, the edge);
# were a run ever longer, a second firing would set the same windows again.
_EDGE_EVENT_PERIOD = 1e9  # s


class ContactForceSource(WitnessFreeLeafSystem):
    """Switched contact wrenches, fed to the plant's applied spatial force port.

    A contact acts on ``[start, end)``. The forces applied to the plant
    switch by events, one at each window edge: the simulator ends a step
    there, so no integrator step straddles a switch (a stage at an edge
    would otherwise see the next window, and error control would shrink the
    steps around it until that error is below its tolerance). Which
    contacts the plant feels is state, set by those events and at
    initialization from the time.

    Input port ``body_poses`` (the plant's ``get_body_poses_output_port()``),
    declared only when a contact is expressed in a body-fixed frame: it
    rotates that contact's force and torque to the world frame.

    Output ports:

    - ``spatial_forces``: list of ``ExternallyAppliedSpatialForce`` (the
      contacts that act, as the plant sees them). For world-fixed steps
      (the usual case) a state output port, read by Drake without calling
      Python: no Python runs at the integrator's stages. A ``half_sine``
      profile or a body-fixed contact is computed when read, from the
      windows that act, the time and the body poses.
    - ``true_wrench`` (6): ``[f; m]`` in W, the sum over active contacts of
      each contact's force and torque (the wrench at the contact point when
      one contact is active), with ``active`` as ``Contact.active`` at the
      time of the read (at an edge: the window that starts there)
    - ``contact_wrenches`` (6 per contact): each contact's ``[f; m]`` in W,
      ``m`` about its own point, zero while it is not active (for the true
      wrench about any other point: ``diagrams.views.analysis.true_wrench_about``)
    """

    def __init__(self, contacts: list[Contact]):
        super().__init__()
        self.set_name("contact_forces")
        self.contacts = list(contacts)
        self._row = {id(c): i for i, c in enumerate(self.contacts)}  # by identity: two contacts may be equal
        self._fixed = all(c.expressed_in is None and c.profile == "constant" for c in self.contacts)
        self._fixed_values = {}  # active contacts -> (spatial forces list, true wrench, contact wrenches)
        self.body_poses_port = None
        truth_tickets = {self.time_ticket()} if self.contacts else {self.nothing_ticket()}
        if any(c.expressed_in is not None for c in self.contacts):
            self.body_poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
            truth_tickets.add(self.input_port_ticket(self.body_poses_port.get_index()))
        if self._fixed:
            model = AbstractValue.Make([ExternallyAppliedSpatialForce()])  # the list's type, for no contact too
            model.set_value(self._fixed_outputs(self._active(0.0))[0])
            self._applied = self.DeclareAbstractState(model)
            self.spatial_forces_port = self.DeclareStateOutputPort("spatial_forces", self._applied)
        else:
            self._applied = self.DeclareDiscreteState([float(a) for a in self._active(0.0)])  # 1 per contact acting
            self.spatial_forces_port = self.DeclareAbstractOutputPort(
                "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                lambda c, v: v.set_value(_applied_forces(self._world_wrenches(c, self._applied_mask(c)))),
                prerequisites_of_calc=truth_tickets | {self.discrete_state_ticket(self._applied)})
        self.true_wrench_port = self.DeclareVectorOutputPort(
            "true_wrench", 6, self._calc_true_wrench, prerequisites_of_calc=truth_tickets)
        self.contact_wrenches_port = self.DeclareVectorOutputPort(
            "contact_wrenches", 6 * len(self.contacts), self._calc_contact_wrenches, prerequisites_of_calc=truth_tickets)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._switch)
        for edge in sorted({t for c in self.contacts for t in (c.start, c.end) if 0.0 < t < math.inf}):
            self.DeclarePeriodicUnrestrictedUpdateEvent(_EDGE_EVENT_PERIOD, edge, self._switch)

    def _active(self, t: float) -> tuple:
        """Which contacts act at ``t`` (``Contact.active``), one bool each."""
        return tuple(c.active(t) for c in self.contacts)

    def _switch(self, context, state) -> None:
        """At an edge (and at initialization): the windows that act from now on."""
        active = self._active(context.get_time())
        if self._fixed:
            state.get_mutable_abstract_state(self._applied).set_value(self._fixed_outputs(active)[0])
        else:
            state.get_mutable_discrete_state(self._applied).SetFromVector([float(a) for a in active])

    def _applied_mask(self, context) -> tuple:
        return tuple(context.get_discrete_state(self._applied).get_value() != 0.0)

    def _fixed_outputs(self, active: tuple):
        """World-fixed steps: ``(spatial forces list, true wrench, contact wrenches)`` of the
        contacts ``active``, made once per combination (read-only arrays, shared)."""
        outputs = self._fixed_values.get(active)
        if outputs is None:
            wrenches = [(c, c.force, c.torque) for c, a in zip(self.contacts, active) if a]
            outputs = self._fixed_values[active] = (_applied_forces(wrenches), _true_wrench(wrenches),
                                                    self._contact_wrenches(wrenches))
            for array in outputs[1:]:
                array.setflags(write=False)
        return outputs

    def _world_wrenches(self, context, active: tuple):
        """``(contact, force_W, torque_W)`` of the contacts ``active``, at this time and pose."""
        t = context.get_time()
        out = []
        for contact, acting in zip(self.contacts, active):
            if not acting:
                continue
            k = contact.profile_factor(t)
            f, m = k * contact.force, k * contact.torque
            if contact.expressed_in is not None:
                frame = contact.expressed_in
                X_WF = self.body_poses_port.Eval(context)[int(frame.body().index())] @ frame.GetFixedPoseInBodyFrame()
                R = X_WF.rotation().matrix()
                f, m = R @ f, R @ m
            out.append((contact, f, m))
        return out

    def _contact_wrenches(self, wrenches) -> np.ndarray:
        out = np.zeros((len(self.contacts), 6))
        for contact, f, m in wrenches:
            out[self._row[id(contact)]] = np.concatenate([f, m])
        return out.ravel()

    def _calc_contact_wrenches(self, context, output) -> None:
        active = self._active(context.get_time())
        output.SetFromVector(self._fixed_outputs(active)[2] if self._fixed
                             else self._contact_wrenches(self._world_wrenches(context, active)))

    def _calc_true_wrench(self, context, output) -> None:
        active = self._active(context.get_time())
        output.SetFromVector(self._fixed_outputs(active)[1] if self._fixed
                             else _true_wrench(self._world_wrenches(context, active)))


def _true_wrench(wrenches) -> np.ndarray:
    """The sum of the ``[f; m]`` of ``(contact, force_W, torque_W)`` triples (6)."""
    wrench = np.zeros(6)
    for _, f, m in wrenches:
        wrench += np.concatenate([f, m])
    return wrench


def _applied_forces(wrenches) -> list:
    """``ExternallyAppliedSpatialForce``s of ``(contact, force_W, torque_W)`` triples."""
    forces = []
    for contact, f, m in wrenches:
        force = ExternallyAppliedSpatialForce()
        force.body_index = contact.body.index()
        force.p_BoBq_B = contact.point
        force.F_Bq_W = SpatialForce(tau=m, f=f)
        forces.append(force)
    return forces


class ExternalGeneralizedForce(WitnessFreeLeafSystem):
    """Ground truth: the external generalized force in an observer's coordinates.

    Computed with Drake's ``CalcGeneralizedForces`` from the applied spatial
    forces (independent of the contact maps the estimators use), mapped to
    paper coordinates by ``Q_paper = T^T Q_drake`` at the true attitude,
    then by ``W`` (``CentroidalTerms.force_map``) for the centroid-joints
    observer. Feed it to a ``FirstOrderLowPassFilter`` with time constants
    ``1/K`` to get what an ideal observer's residuals must equal.

    Input ports: ``plant_state`` (full plant state), ``spatial_forces``.
    Output port: ``generalized_force`` (6+n).
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles, coordinates: str):
        super().__init__()
        self.set_name(f"external_generalized_force_{coordinates}")
        self._plant = plant
        self._dynamics = FreeFloatingDynamics(plant, robot)
        # Scratch plant contexts in the Context (observers.scratch): one for the true state, one
        # (the dynamics workspace, base at the identity pose) for the force map.
        self._scratch = declare_scratch(self, "plant_scratch", lambda: PlantScratch(plant))
        self._workspace = self._dynamics.declare_workspace(self)
        self._coordinates = coordinates
        self._robot = robot
        vs = robot.base.floating_velocities_start_in_v()
        self._ang, self._lin = np.arange(vs, vs + 3), np.arange(vs + 3, vs + 6)
        self._joints = np.array([j.velocity_start() for j in robot.joints])
        q_start = np.array([j.position_start() for j in robot.joints])
        self._q_index = q_start
        n = len(robot.joints)
        self.plant_state_port = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self.spatial_forces_port = self.DeclareAbstractInputPort(
            "spatial_forces", AbstractValue.Make([ExternallyAppliedSpatialForce()]))
        self.DeclareVectorOutputPort("generalized_force", 6 + n, self._calc)

    def _calc(self, context, output) -> None:
        x = self.plant_state_port.Eval(context)
        plant, ctx = self._plant, self._scratch.Eval(context).context
        plant.SetPositionsAndVelocities(ctx, x)
        forces = MultibodyForces(plant)
        for f in self.spatial_forces_port.Eval(context):
            body = plant.get_body(f.body_index)
            R_WB = plant.EvalBodyPoseInWorld(ctx, body).rotation()
            body.AddInForce(ctx, R_WB.multiply(f.p_BoBq_B), f.F_Bq_W, plant.world_frame(), forces)
        Q = plant.CalcGeneralizedForces(ctx, forces)
        R = plant.EvalBodyPoseInWorld(ctx, self._robot.base).rotation().matrix()
        Q_paper = np.concatenate([R.T @ Q[self._lin], R.T @ Q[self._ang], Q[self._joints]])
        if self._coordinates == "centroid_joints":
            q = x[self._q_index]
            Q_paper = self._dynamics.centroidal(q, workspace=self._workspace.Eval(context)).force_map() @ Q_paper
        output.SetFromVector(Q_paper)


class JointTorqueError(WitnessFreeLeafSystem):
    """Unmodelled joint torques ``tau_err(q) = fraction * tau_g(q)`` (Sect. 7.1's facility).

    ``tau_g(q)`` is the joint part of the generalized gravity force of the
    robot in a uniform field ``gravity`` (m/s^2) fixed in the base frame B,
    computed by Drake (``CalcGravityGeneralizedForces``) on a copy of the
    model with the base at the identity pose, where it equals the
    fixed-base arm's gravity torques. The OOS-Sim compensates the test arm's
    gravity with an identified model; ``fraction`` is the relative error of
    that compensation, so ``tau_err`` is what is left acting on the joints.
    The torque sensors measure the commanded torques only, so the observers
    see ``tau_err`` as an external joint torque that no contact wrench
    explains.

    Input port ``robot_state`` (the plant's state of the robot).
    Output port ``generalized_force`` (plant nv, N m on the joints, zero on
    the base), for the plant's applied generalized force port.
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles, fraction: float, gravity):
        super().__init__()
        self.set_name("joint_torque_error")
        from diagrams.systems.robot import make_orbital_plant

        self._plant_g, self._robot_g = make_orbital_plant(robot.description, gravity=np.asarray(gravity, float))
        self._scratch = declare_scratch(self, "gravity_plant_scratch", lambda: PlantScratch(self._plant_g))
        self._fraction = float(fraction)
        self._nv = plant.num_velocities()
        q_local = plant.GetPositionsFromArray(robot.instance, np.arange(plant.num_positions()))
        self._q = np.array([int(np.flatnonzero(q_local == j.position_start())[0]) for j in robot.joints])
        self._v_out = np.array([j.velocity_start() for j in robot.joints])
        self._v_g = np.array([j.velocity_start() for j in self._robot_g.joints])
        self.robot_state_port = self.DeclareVectorInputPort(
            "robot_state", plant.num_multibody_states(robot.instance))
        self.DeclareVectorOutputPort("generalized_force", self._nv, self._calc,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})

    def joint_torques(self, q: np.ndarray, scratch_context=None) -> np.ndarray:
        """``tau_err(q)`` (n, N m); ``scratch_context``: a context of the gravity plant (default: a new one)."""
        if scratch_context is None:
            scratch_context = self._plant_g.CreateDefaultContext()
        for joint, angle in zip(self._robot_g.joints, q):
            joint.set_angle(scratch_context, angle)
        return self._fraction * self._plant_g.CalcGravityGeneralizedForces(scratch_context)[self._v_g]

    def _calc(self, context, output) -> None:
        tau = np.zeros(self._nv)
        tau[self._v_out] = self.joint_torques(self.robot_state_port.Eval(context)[self._q],
                                              self._scratch.Eval(context).context)
        output.SetFromVector(tau)
