"""Contact force sources and the ground truth they imply."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import Body, MultibodyForces
from pydrake.systems.framework import LeafSystem

from models import RobotHandles
from observers.dynamics import FreeFloatingDynamics


@dataclasses.dataclass(frozen=True)
class Contact:
    """A wrench applied at a point of a body during ``[start, end)``.

    ``point`` in the body frame (m); ``force`` (N) and ``torque`` (N m)
    fixed in the world frame.
    """

    body: Body
    point: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    start: float
    end: float

    def active(self, t: float) -> bool:
        return self.start <= t < self.end


class ContactForceSource(LeafSystem):
    """Switched contact wrenches, fed to the plant's applied spatial force port.

    Output ports:

    - ``spatial_forces``: list of ``ExternallyAppliedSpatialForce`` (active
      contacts only)
    - ``true_wrench`` (6): ``[f; m]`` in W, the sum over active contacts of
      each contact's force and torque (the wrench at the contact point when
      one contact is active)
    """

    def __init__(self, contacts: list[Contact]):
        super().__init__()
        self.set_name("contact_forces")
        self.contacts = list(contacts)
        self.spatial_forces_port = self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_forces, prerequisites_of_calc={self.time_ticket()})
        self.true_wrench_port = self.DeclareVectorOutputPort(
            "true_wrench", 6, self._calc_true_wrench, prerequisites_of_calc={self.time_ticket()})

    def _calc_forces(self, context, value) -> None:
        t = context.get_time()
        forces = []
        for contact in self.contacts:
            if contact.active(t):
                force = ExternallyAppliedSpatialForce()
                force.body_index = contact.body.index()
                force.p_BoBq_B = contact.point
                force.F_Bq_W = SpatialForce(tau=contact.torque, f=contact.force)
                forces.append(force)
        value.set_value(forces)

    def _calc_true_wrench(self, context, output) -> None:
        t = context.get_time()
        wrench = np.zeros(6)
        for contact in self.contacts:
            if contact.active(t):
                wrench += np.concatenate([contact.force, contact.torque])
        output.SetFromVector(wrench)


def true_point_in_world(model: str, robot_state: np.ndarray, body: str, point) -> np.ndarray:
    """World position of ``point`` (body frame) of ``body`` at a logged robot state."""
    plant, robot = _analysis_plant(model)
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, robot.instance, robot_state)
    frame = plant.GetBodyByName(body, robot.instance).body_frame()
    return plant.CalcPointsPositions(context, frame, np.asarray(point, float).reshape(3, 1),
                                     plant.world_frame()).ravel()


_ANALYSIS_PLANTS = {}


def _analysis_plant(model: str):
    from diagrams.robot import make_orbital_plant

    if model not in _ANALYSIS_PLANTS:
        _ANALYSIS_PLANTS[model] = make_orbital_plant(model)
    return _ANALYSIS_PLANTS[model]


class ExternalGeneralizedForce(LeafSystem):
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
        self._context = plant.CreateDefaultContext()
        self._dynamics = FreeFloatingDynamics(plant, robot)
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
        plant, ctx = self._plant, self._context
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
            Q_paper = self._dynamics.centroidal(q).force_map() @ Q_paper
        output.SetFromVector(Q_paper)
