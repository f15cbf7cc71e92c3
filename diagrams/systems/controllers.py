"""Controllers and actuators of the simulated robot (paper Sect. 6.1).

- ``BaseAttitudeController``: PD on the base attitude error, zero base
  force (the base is free to translate, ``f_b = 0``).
- ``SystemCmController``: PD on the system CM position with the base
  force (the CM control of the paper's ref. 27, Sect. 7).
- ``BaseActuator``: applies the commanded base force and moment, given in
  B, to the base body (Drake C++ systems: body-fixed thrusters);
  ``connect_spatial_forces`` feeds its forces and the contacts' to the plant.
- ``JointPdController``: stateless joint PD on measured angles and rates.
- ``CartesianImpedanceController``: end-effector position impedance with
  the fixed-base Jacobian in the base frame, plus a joint PD (Sect. 7).
- ``joint_pd_gains``: inertia-shaped PD gain matrices ``w^2 M*(q0)`` and
  ``2 zeta w M*(q0)``, with ``M*`` the reduced inertia of eq. 16 (what the
  joints see on a free-floating base): every mode of the arm near ``q0``
  gets the natural frequency ``w``. Diagonal gains sized per joint would
  not do: ``M*`` couples a heavy shoulder with a light wrist, and the
  sampled loop goes unstable.

The controllers have no state: fed by sampled measurements, their commands
are piecewise constant, and the observers that read the commands keep
their cached dynamics for a whole sample. (Drake's ``PidController``
carries an integral state that would change at every integrator stage.)
"""

from __future__ import annotations

import math
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    ExternallyAppliedSpatialForceMultiplexer,
    MultibodyPlant,
    Propeller,
    PropellerInfo,
)
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Multiplexer

from models import RobotHandles
from observers.kernels import compiled, jit
from observers.dynamics import FreeFloatingDynamics, centroidal_terms, cross
from observers.health import LastGoodValue, finite
from observers.leaf_system import WitnessFreeLeafSystem
from observers.quaternions import attitude_error_components, rotation_matrix


def joint_pd_gains(dynamics: FreeFloatingDynamics, q0: np.ndarray, frequency_hz: float,
                   damping_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Kp, Kd) = (w^2 M*(q0), 2 zeta w M*(q0))``, n x n matrices."""
    inertia = centroidal_terms(dynamics.mass_matrix(q0)).M_star
    w = 2 * np.pi * frequency_hz
    return inertia * w**2, 2 * damping_ratio * w * inertia


def base_attitude_gains(dynamics: FreeFloatingDynamics, q0: np.ndarray, frequency_hz: float,
                        damping_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis ``(kp, kd)`` from the system inertia about its CM, ``diag(I_c(q0))``."""
    inertia = np.diag(centroidal_terms(dynamics.mass_matrix(q0)).I_c)
    w = 2 * np.pi * frequency_hz
    return inertia * w**2, 2 * damping_ratio * w * inertia


def _declare_command_outputs(system: LeafSystem, n: int, period: float) -> None:
    """``joint_torques`` (n, N m) from ``system._command`` (None while a measurement is
    not finite: the last good command is held) and ``valid`` (1)."""
    system._held = LastGoodValue(system, n, period)
    system.joint_torques_port = system._held.declare_output("joint_torques", n, system._command)
    _declare_valid_output(system, system._command)


def _declare_valid_output(system: LeafSystem, compute) -> None:
    """``valid`` (1): 1 while ``compute`` has a fresh value (it computes it again: read it rarely)."""
    system.DeclareVectorOutputPort("valid", 1, lambda c, o: o.SetAtIndex(0, float(compute(c) is not None)),
                                   prerequisites_of_calc={system.all_input_ports_ticket()})


# -- compiled kernels ---------------------------------------------------------------
# The PD laws of the controllers: one call per sample (``observers.kernels.jit``; ``compiled()``
# picks them or the numpy twins named in each docstring). Inside a whole diagram each numpy call
# costs 2-4 us, several times its cost alone (the diagram's code and data do not stay in the caches
# between two calls). Same operations in the same order as the twins, except the matrix-vector
# products, which BLAS sums in an order of its own.


@jit
def joint_pd_torques(reference, q, qdot, kp, kd, out):
    """``out = Kp (q_ref - q) + Kd (qdot_ref - qdot)`` with ``reference = [q_ref; qdot_ref]``;
    False, with ``out`` untouched, if an error is not finite. Twin of
    ``JointPdController._command_numpy``."""
    n = q.shape[0]
    for i in range(n):
        if not (math.isfinite(reference[i] - q[i]) and math.isfinite(reference[n + i] - qdot[i])):
            return False
    for i in range(n):
        position, rate = 0.0, 0.0
        for j in range(n):
            position += kp[i, j] * (reference[j] - q[j])
            rate += kd[i, j] * (reference[n + j] - qdot[j])
        out[i] = position + rate
    return True


@jit
def attitude_pd_moment(target, quat, w, minus_kp, kd, out):
    """``out = -kp theta - kd w`` per axis, ``theta`` the rotation vector of ``R_target^T R_WB``
    (``quaternions.attitude_error_components``); False, with ``out`` untouched, if ``quat`` or ``w``
    is not finite or ``quat`` is zero. Twin of ``BaseAttitudeController._moment_numpy``, on the
    same floats in the same order."""
    for i in range(4):
        if not math.isfinite(quat[i]):
            return False
    for i in range(3):
        if not math.isfinite(w[i]):
            return False
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    if qw * qw + qx * qx + qy * qy + qz * qz == 0.0:
        return False
    w1, x1, y1, z1 = target[0], -target[1], -target[2], -target[3]
    ew = w1 * qw - (x1 * qx + y1 * qy + z1 * qz)
    ex = w1 * qx + qw * x1 + (y1 * qz - z1 * qy)
    ey = w1 * qy + qw * y1 + (z1 * qx - x1 * qz)
    ez = w1 * qz + qw * z1 + (x1 * qy - y1 * qx)
    if ew < 0:
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    s = math.sqrt(ex * ex + ey * ey + ez * ez)
    if s < 1e-15:
        t0, t1, t2 = 0.0, 0.0, 0.0
    else:
        k = 2 * math.atan2(s, ew)
        t0, t1, t2 = k * ex / s, k * ey / s, k * ez / s
    out[0] = minus_kp[0] * t0 - kd[0] * w[0]
    out[1] = minus_kp[1] * t1 - kd[1] * w[1]
    out[2] = minus_kp[2] * t2 - kd[2] * w[2]
    return True


class JointPdController(WitnessFreeLeafSystem):
    """``tau = Kp (q_ref - q) + Kd (qdot_ref - qdot)``.

    ``kp``, ``kd``: n x n gain matrices (or length-n diagonals). With
    ``period > 0``, while a measurement is not finite the last good command is
    held (output ``valid`` is then 0).
    Input ports: ``joint_positions`` (n, rad), ``joint_velocities`` (n,
    rad/s) and, unless a fixed ``reference`` ``[q_ref; qdot_ref]`` is
    given, ``joint_reference`` (2n). Output port: ``joint_torques`` (n, N m).
    (A fixed reference is a parameter rather than a ``ConstantVectorSource``,
    whose output Drake ties to the time and would recompute the torques at
    every integrator stage.)
    """

    def __init__(self, kp, kd, reference=None, period: float = 0.0):
        super().__init__()
        self.set_name("joint_pd")
        self._kp, self._kd = (np.ascontiguousarray(np.diag(g) if np.ndim(g) == 1 else np.asarray(g, float))
                              for g in (kp, kd))
        n = self._n = len(self._kp)
        self.joint_positions_port = self.DeclareVectorInputPort("joint_positions", n)
        self.joint_velocities_port = self.DeclareVectorInputPort("joint_velocities", n)
        if reference is None:
            self._reference = None
            self.joint_reference_port = self.DeclareVectorInputPort("joint_reference", 2 * n)
        else:
            self._reference = np.asarray(reference, float).reshape(2 * n)
        _declare_command_outputs(self, n, period)

    def _command(self, context):
        reference = self._reference if self._reference is not None else self.joint_reference_port.Eval(context)
        q, qdot = self.joint_positions_port.Eval(context), self.joint_velocities_port.Eval(context)
        if not compiled():
            return self._command_numpy(reference, q, qdot)
        torques = np.empty(self._n)
        return torques if joint_pd_torques(reference, q, qdot, self._kp, self._kd, torques) else None

    def _command_numpy(self, reference, q, qdot):
        """The reference of ``joint_pd_torques``: the torques, or None if an error is not finite."""
        n = self._n
        # The stacked error is finite exactly when the measurements and the reference are.
        error = reference - np.concatenate((q, qdot))
        if not finite(error):
            return None
        return self._kp @ error[:n] + self._kd @ error[n:]

    def latch(self, context) -> None:
        self._held.latch(context)


class BaseAttitudeController(WitnessFreeLeafSystem):
    """PD on the base attitude: ``m_b = -kp * theta - kd * w_b``, ``f_b = 0``.

    ``theta`` is the rotation vector of ``R_target^T R_WB`` (expressed in B).
    Zero gains leave the base free (``m_b = 0``).

    Input ports: ``base_attitude`` (4, quaternion ``[w, x, y, z]`` of
    ``R_WB``), ``base_angular_velocity`` (3, rad/s, in B).
    Output ports: ``base_force`` (3, N, in B, always zero),
    ``base_moment`` (3, N m, about B, in B).
    """

    def __init__(self, target_attitude, kp, kd, period: float = 0.0):
        super().__init__()
        self.set_name("base_attitude_controller")
        quat = np.asarray(target_attitude, dtype=float)
        self._q_target = quat / np.linalg.norm(quat)
        self._kp = np.broadcast_to(np.asarray(kp, float), (3,)).copy()
        self._kd = np.broadcast_to(np.asarray(kd, float), (3,)).copy()
        self._minus_kp = -self._kp  # the law's gains per axis: (-kp, kd)
        self.base_attitude_port = self.DeclareVectorInputPort("base_attitude", 4)
        self.base_angular_velocity_port = self.DeclareVectorInputPort("base_angular_velocity", 3)
        self.DeclareVectorOutputPort("base_force", 3, lambda c, o: o.SetFromVector(np.zeros(3)),
                                     prerequisites_of_calc={self.nothing_ticket()})
        self._held = LastGoodValue(self, 3, period)
        self._held.declare_output("base_moment", 3, self._moment)

    def _moment(self, context):
        quat = self.base_attitude_port.Eval(context)
        w = self.base_angular_velocity_port.Eval(context)
        if not compiled():
            return self._moment_numpy(quat, w)
        moment = np.empty(3)
        return moment if attitude_pd_moment(self._q_target, quat, w, self._minus_kp, self._kd,
                                                    moment) else None

    def _moment_numpy(self, quat, w):
        """The reference of ``attitude_pd_moment``: the moment, or None if an input is bad."""
        if not finite(quat, w):
            return None
        qw, qx, qy, qz = quat.tolist()
        if qw * qw + qx * qx + qy * qy + qz * qz == 0.0:  # a zero quaternion: no attitude
            return None
        # Rotation vector of R_target^T R_WB, in B, and the law per axis.
        theta = attitude_error_components(self._q_target.tolist(), (qw, qx, qy, qz))
        return np.array([mkp * t - kd * r for mkp, kd, t, r in
                         zip(self._minus_kp.tolist(), self._kd.tolist(), theta, w.tolist())])

    def latch(self, context) -> None:
        self._held.latch(context)


class SystemCmController(WitnessFreeLeafSystem):
    """Holds the system CM with the base force: ``f_b = R_WB^T (kp (r_c0 - r_c) - kd rdot_c)``.

    ``r_c = r_B + R_WB p_bc(q)`` is the system CM in W and
    ``rdot_c = R_WB v_c``, ``v_c = v_b + w_b x p_bc + J_v qdot`` (eqs. 9-10,
    ``p_bc`` and ``J_v`` from the mass matrix, ``CentroidalTerms``), so the
    whole robot's translation is a mass ``m`` on a spring: ``kp = m w^2``,
    ``kd = 2 zeta w m`` (``system_cm_gains``). The paper's controller (its
    ref. 27) controls the CM this way with the base actuators; the base
    moment stays with ``BaseAttitudeController``. The force acts at the base
    CM, so it has a moment ``-p_bc x f_b`` about the system CM that the
    attitude PD takes.

    Input ports: ``joint_positions`` (n, rad), ``joint_velocities`` (n,
    rad/s), ``base_position`` (3, m, B origin in W), ``base_attitude`` (4,
    quaternion of ``R_WB``), ``base_linear_velocity`` (3, m/s, in B),
    ``base_angular_velocity`` (3, rad/s, in B). Output ports: ``base_force``
    (3, N, in B; the last good value while an input is not finite),
    ``valid`` (1).
    """

    def __init__(self, dynamics: FreeFloatingDynamics, target, kp: float, kd: float, period: float = 0.0):
        super().__init__()
        self.set_name("system_cm_controller")
        n = dynamics.n
        self._dynamics = dynamics
        self._target = np.asarray(target, float).reshape(3)
        self._kp, self._kd = float(kp), float(kd)
        self._ports = [self.DeclareVectorInputPort(name, size) for name, size in (
            ("joint_positions", n), ("joint_velocities", n), ("base_position", 3), ("base_attitude", 4),
            ("base_linear_velocity", 3), ("base_angular_velocity", 3))]
        self._workspace = dynamics.declare_workspace(self)  # scratch in the Context (observers.scratch)
        self._held = LastGoodValue(self, 3, period)
        self.base_force_port = self._held.declare_output("base_force", 3, self._force)
        _declare_valid_output(self, self._force)

    def _force(self, context):
        q, qd, r_b, quat, v_b, w_b = (port.Eval(context) for port in self._ports)
        if not finite(q, qd, r_b, quat, v_b, w_b) or np.linalg.norm(quat) == 0:
            return None
        terms = self._dynamics.centroidal(q, workspace=self._workspace.Eval(context))
        R = rotation_matrix(quat)
        r_c = r_b + R @ terms.p_bc
        rdot_c = R @ (v_b + cross(w_b, terms.p_bc) + terms.J_v @ qd)
        return R.T @ (self._kp * (self._target - r_c) - self._kd * rdot_c)

    def latch(self, context) -> None:
        self._held.latch(context)


def system_cm_gains(dynamics: FreeFloatingDynamics, q0: np.ndarray, frequency_hz: float,
                    damping_ratio: float) -> tuple[float, float]:
    """``(kp, kd) = (m w^2, 2 zeta w m)`` with ``m`` the robot's total mass."""
    m = centroidal_terms(dynamics.mass_matrix(q0)).m
    w = 2 * np.pi * frequency_hz
    return m * w**2, 2 * damping_ratio * w * m


def _base_thrusters(robot: RobotHandles) -> list[PropellerInfo]:
    """Six ``PropellerInfo``s at the base origin: force along B's x, y, z, then moment about them.

    A ``Propeller`` pushes along (and twists about) the z axis of its frame P.
    ``R_BP`` are the cyclic permutations of B's axes that put P's z on B's x,
    y and z (entries exactly 0 or 1, so the force and moment keep every bit
    of the command on their way to B).
    """
    body = robot.base.index()
    x, y, z = np.eye(3)
    # Columns [x_P, y_P, z_P] in B: (y, z, x), (z, x, y), (x, y, z) are right-handed.
    axes = [RotationMatrix(np.column_stack(c)) for c in ((y, z, x), (z, x, y), (x, y, z))]
    return ([PropellerInfo(body, RigidTransform(R), thrust_ratio=1.0, moment_ratio=0.0) for R in axes]
            + [PropellerInfo(body, RigidTransform(R), thrust_ratio=0.0, moment_ratio=1.0) for R in axes])


class BaseActuator(Diagram):
    """Applies the base force and moment commanded in B to the base body, at the B origin.

    The base's thrusters are body-fixed: the commanded wrench turns with the
    base, ``F_W = R_WB [m_b; f_b]`` at the B origin. It is computed by
    Drake's C++ systems (a ``Multiplexer`` of the two commands into a
    ``Propeller`` with six unit "propellers" on the base: three forces, three
    moments, ``_base_thrusters``), so the plant, which reads it at every
    integrator stage, never calls Python for it.

    Input ports: ``base_force`` (3, N, in B), ``base_moment`` (3, N m, about
    the B origin, in B), ``body_poses`` (the plant's
    ``get_body_poses_output_port()``, for ``R_WB``).
    Output port: ``spatial_forces`` (list of ``ExternallyAppliedSpatialForce``,
    one per thruster: the spatial force on the base at its origin, in W), for
    ``plant.get_applied_spatial_force_input_port()`` (with other spatial forces
    through an ``ExternallyAppliedSpatialForceMultiplexer``; ``connect_spatial_forces``).
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles):
        super().__init__()
        builder = DiagramBuilder()
        wrench = builder.AddNamedSystem("base_wrench", Multiplexer([3, 3]))
        thrusters = builder.AddNamedSystem("base_thrusters", Propeller(_base_thrusters(robot)))
        builder.Connect(wrench.get_output_port(), thrusters.get_command_input_port())
        builder.ExportInput(wrench.get_input_port(0), "base_force")
        builder.ExportInput(wrench.get_input_port(1), "base_moment")
        builder.ExportInput(thrusters.get_body_poses_input_port(), "body_poses")
        builder.ExportOutput(thrusters.get_spatial_forces_output_port(), "spatial_forces")
        builder.BuildInto(self)
        self.set_name("base_actuator")
        self.base_force_port = self.GetInputPort("base_force")
        self.base_moment_port = self.GetInputPort("base_moment")
        self.body_poses_port = self.GetInputPort("body_poses")
        self.spatial_forces_port = self.GetOutputPort("spatial_forces")


def connect_spatial_forces(builder: DiagramBuilder, plant: MultibodyPlant, ports) -> None:
    """Connect every ``ExternallyAppliedSpatialForce`` list of ``ports`` to the plant's applied
    spatial force input: the one port directly, several through Drake's
    ``ExternallyAppliedSpatialForceMultiplexer`` (which concatenates the lists)."""
    ports = list(ports)
    if len(ports) == 1:
        builder.Connect(ports[0], plant.get_applied_spatial_force_input_port())
        return
    combined = builder.AddNamedSystem("applied_spatial_forces", ExternallyAppliedSpatialForceMultiplexer(len(ports)))
    for i, port in enumerate(ports):
        builder.Connect(port, combined.get_input_port(i))
    builder.Connect(combined.get_output_port(), plant.get_applied_spatial_force_input_port())


def cartesian_impedance_gains(dynamics: FreeFloatingDynamics, q0: np.ndarray, ee_body, p_ee,
                              frequency_hz: float, damping_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """``(K, D) = (w^2 Lambda, 2 zeta w Lambda)`` with ``Lambda = (J M*^-1 J^T)^-1`` at ``q0``.

    ``Lambda`` is the end-effector's apparent translational mass on the
    free-floating robot (``M*`` the reduced inertia of eq. 16, ``J`` the
    fixed-base linear Jacobian of the end-effector point in B), so the
    end-effector, pushed at ``q0``, rings at ``frequency_hz`` with
    ``damping_ratio`` in every direction. 3 x 3 matrices, N/m and N s/m.
    """
    J = dynamics.point_jacobian(q0, ee_body, p_ee)[0:3, 6:]
    M_star = centroidal_terms(dynamics.mass_matrix(q0)).M_star
    Lambda = np.linalg.inv(J @ np.linalg.solve(M_star, J.T))
    w = 2 * np.pi * frequency_hz
    return w**2 * Lambda, 2 * damping_ratio * w * Lambda


class CartesianImpedanceController(WitnessFreeLeafSystem):
    """End-effector position impedance plus a joint PD (the arm of paper Sect. 7).

    ``tau = J^T (K (x_d - x) - D J qdot) + Kp (q_0 - q) - Kd qdot``

    with ``x`` the end-effector point's position from the base origin in
    the base frame B (forward kinematics of the measured joint angles),
    ``J`` its fixed-base linear Jacobian (3 x n: ``d x / d q`` in B, the
    joint block of ``FreeFloatingDynamics.point_jacobian``), ``x_d`` the
    position at ``q_0`` (plus ``target_offset``, m in B, for a push), ``K``, ``D`` (3 x 3, N/m, N s/m) from
    ``cartesian_impedance_gains`` and ``Kp``, ``Kd`` (n x n) the joint PD
    of ``joint_pd_gains``, which holds the posture in the directions the
    end-effector position leaves free. Relative to the base, the law is
    the fixed-base impedance law; the base attitude has its own PD
    (``BaseAttitudeController``) and the system CM is left free (no base
    force: the CM control of the paper's ref. 27 is not modelled).

    Runs at ``period`` (s; the sample period of its measurements, 1 kHz in
    the Sect. 7 scenarios). Input ports: ``joint_positions`` (n, rad),
    ``joint_velocities`` (n, rad/s). Output ports: ``joint_torques`` (n,
    N m), holding the last good command while a measurement is not finite,
    and ``valid`` (1).
    """

    def __init__(self, dynamics: FreeFloatingDynamics, ee_body, p_ee, q0, K, D, kp, kd, period: float,
                 target_offset=None):
        super().__init__()
        self.set_name("cartesian_impedance")
        n = self._n = dynamics.n
        self._dynamics, self._body = dynamics, ee_body
        self._p_ee = np.asarray(p_ee, float).reshape(3)
        self._q0 = np.asarray(q0, float).reshape(n)
        self._x_d = dynamics.point_position(self._q0, ee_body, self._p_ee)
        if target_offset is not None:  # a set-point beyond the initial position: a push
            self._x_d = self._x_d + np.asarray(target_offset, float)
        self._K, self._D = np.asarray(K, float), np.asarray(D, float)
        self._kp, self._kd = (np.ascontiguousarray(np.diag(g) if np.ndim(g) == 1 else np.asarray(g, float))
                              for g in (kp, kd))
        self.joint_positions_port = self.DeclareVectorInputPort("joint_positions", n)
        self.joint_velocities_port = self.DeclareVectorInputPort("joint_velocities", n)
        self._workspace = dynamics.declare_workspace(self)  # scratch in the Context (observers.scratch)
        _declare_command_outputs(self, n, period)

    def _command(self, context):
        q, qd = self.joint_positions_port.Eval(context), self.joint_velocities_port.Eval(context)
        if not finite(q, qd):
            return None
        workspace = self._workspace.Eval(context)
        x = self._dynamics.point_position(q, self._body, self._p_ee, workspace)
        J = self._dynamics.point_jacobian(q, self._body, self._p_ee, workspace)[0:3, 6:]
        force = self._K @ (self._x_d - x) - self._D @ (J @ qd)
        return J.T @ force + self._kp @ (self._q0 - q) - self._kd @ qd

    def latch(self, context) -> None:
        self._held.latch(context)
