"""The robot's control subsystem, wired from its own config (paper Sects. 6.1 and 7).

- ``apply_joint_control_config``: a joint PD tracking the (sampled) joint
  reference, trapezoidal moves about the set-point; or, with ``impedance``,
  the end-effector Cartesian impedance of Sect. 7.
- ``apply_base_control_config``: the base attitude PD with zero base force,
  or (``cm_frequency_hz`` > 0) a base force holding the system CM; a free
  base (``mode: none``) gets zero gains and zero commands.
- ``apply_base_actuation``: the commanded base wrench on the base body
  (its spatial forces, for the plant with the contact forces), plus the
  unmodelled joint torques of a model error.

The blocks are in ``diagrams.systems.controllers``. The config dataclasses of the scenario's
``joint_control``, ``joint_motions``, ``cartesian_impedance`` and ``base_control`` are here,
each with its ``check(path)``; what the controllers need from elsewhere (the initial angles,
the sample period) are arguments of the ``apply_*`` functions.
"""


import dataclasses
import math
import typing

import numpy as np
from pydrake.systems.framework import DiagramBuilder, OutputPort
from diagrams.systems.checks import ScenarioError, non_negative, one_of, positive
from diagrams.systems.contact_forces import JointTorqueError
from diagrams.systems.controllers import (
    BaseActuator,
    BaseAttitudeController,
    CartesianImpedanceController,
    JointPdController,
    SystemCmController,
    base_attitude_gains,
    cartesian_impedance_gains,
    joint_pd_gains,
    system_cm_gains,
)
from diagrams.systems.trajectories import SampledJointReference, TrapezoidalMove
from observers.dynamics import FreeFloatingDynamics


@dataclasses.dataclass
class JointControlConfig:
    """Joint PD (``joint_control``): every joint at ``frequency_hz`` with ``damping_ratio``, the
    gains shaped by ``M*(q0)`` (``joint_pd_gains``)."""

    frequency_hz: float = 1.5
    damping_ratio: float = 1.0

    def check(self, path: str) -> None:
        positive(self.frequency_hz, f"{path}.frequency_hz", "Hz")
        positive(self.damping_ratio, f"{path}.damping_ratio", "-")


@dataclasses.dataclass
class JointMotionConfig:
    """A trapezoidal-velocity move of one joint about its initial angle (``joint_motions[i]``)."""

    joint: int = 1  # 1-based joint number
    start: float = 0.0  # s
    displacement_deg: float = 0.0
    max_velocity_deg: float = 10.0  # deg/s
    acceleration_deg: float = 20.0  # deg/s^2
    repeat_every: float = 0.0  # s; > 0: the move goes back and forth, one every repeat_every seconds

    def check(self, path: str, num_joints: int) -> None:
        n = num_joints
        if not 1 <= self.joint <= n:
            raise ScenarioError(f"{path}.joint: must be a joint number from 1 to {n}, got {self.joint}")
        if self.start < 0:
            raise ScenarioError(f"{path}.start: must be >= 0 s, got {self.start}")
        positive(self.max_velocity_deg, f"{path}.max_velocity_deg", "deg/s")
        positive(self.acceleration_deg, f"{path}.acceleration_deg", "deg/s^2")
        non_negative(self.repeat_every, f"{path}.repeat_every")
        try:
            once = TrapezoidalMove(0, 0.0, math.radians(self.displacement_deg), math.radians(self.max_velocity_deg),
                                   math.radians(self.acceleration_deg))
        except (ValueError, OverflowError) as e:  # a profile too extreme to time (e.g. 1e-195 deg/s^2)
            raise ScenarioError(f"{path}.acceleration_deg: no trapezoidal profile with "
                                f"{self.max_velocity_deg} deg/s and {self.acceleration_deg} deg/s^2: {e}") from None
        if self.repeat_every > 0:
            if self.repeat_every < once.end:
                raise ScenarioError(f"{path}.repeat_every: {self.repeat_every} s is shorter than one move "
                                    f"({once.end:.3f} s)")

    def trapezoidal_move(self) -> TrapezoidalMove:
        """This move in radians about the initial angle, its joint 0-based."""
        return TrapezoidalMove(joint=self.joint - 1, start=self.start, displacement=np.radians(self.displacement_deg),
                               max_velocity=np.radians(self.max_velocity_deg),
                               acceleration=np.radians(self.acceleration_deg), repeat_every=self.repeat_every)


@dataclasses.dataclass
class CartesianImpedanceConfig:
    """End-effector position impedance (``diagrams.systems.controllers.CartesianImpedanceController``).

    Stiffness and damping shaped by the end-effector's apparent mass at the
    initial configuration: ``K = w^2 Lambda``, ``D = 2 zeta w Lambda``. The
    joint PD of ``joint_control`` about the initial angles is added to it, so
    the arm's four redundant directions keep their posture.
    """

    frequency_hz: float = 2.0
    damping_ratio: float = 1.0
    # m, in B: the set-point is the initial end-effector position plus this (a push into an
    # object in front of the end effector); zero holds the initial position
    target_offset: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    def check(self, path: str, joint_motions) -> None:
        positive(self.frequency_hz, f"{path}.frequency_hz", "Hz")
        positive(self.damping_ratio, f"{path}.damping_ratio", "-")
        if joint_motions:
            raise ScenarioError(f"{path}: holds the initial end-effector position; "
                                "it cannot follow joint_motions (remove one of them)")


BASE_CONTROL_MODES = ("attitude_pd", "none")


@dataclasses.dataclass
class BaseControlConfig:
    """``mode: attitude_pd`` holds the initial attitude; ``none`` leaves the base free.

    ``cm_frequency_hz > 0`` also holds the system CM at its initial position with the
    base force (``diagrams.systems.controllers.SystemCmController``, the paper's ref. 27); 0
    leaves it free (``f_b = 0``).
    """

    mode: str = "attitude_pd"
    frequency_hz: float = 0.5
    damping_ratio: float = 1.0
    cm_frequency_hz: float = 0.0

    def check(self, path: str) -> None:
        one_of(self.mode, BASE_CONTROL_MODES, f"{path}.mode")
        positive(self.frequency_hz, f"{path}.frequency_hz", "Hz")
        positive(self.damping_ratio, f"{path}.damping_ratio", "-")
        non_negative(self.cm_frequency_hz, f"{path}.cm_frequency_hz")


def apply_joint_control_config(config: JointControlConfig, builder: DiagramBuilder, plant, robot,
                               dynamics: FreeFloatingDynamics, measurements, *, initial_positions: np.ndarray,
                               sample_period: float, targets: np.ndarray | None = None, motions=(),
                               impedance: CartesianImpedanceConfig | None = None) -> OutputPort:
    """Add the joint controller on ``measurements``' joint signals; return its torque command (N m),
    which is connected to the plant's actuation.

    A joint PD with ``config``'s gains shaped by ``M*`` at ``initial_positions`` (rad), tracking
    ``targets`` (rad; ``None`` holds the initial angles) and the trapezoidal ``motions``
    (``JointMotionConfig``s) about them; or, with ``impedance``, the end-effector impedance of
    Sect. 7 plus that PD. ``sample_period`` (s) 0: continuous."""
    q0, n, h = initial_positions, len(robot.joints), sample_period
    targets = q0 if targets is None else targets
    kp, kd = joint_pd_gains(dynamics, q0, config.frequency_hz, config.damping_ratio)
    if impedance is not None:
        ee_body = robot.ee_frame.body()
        p_ee = robot.ee_frame.GetFixedPoseInBodyFrame().translation()
        K, D = cartesian_impedance_gains(dynamics, q0, ee_body, p_ee, impedance.frequency_hz,
                                         impedance.damping_ratio)
        controller = builder.AddSystem(CartesianImpedanceController(
            dynamics, ee_body, p_ee, targets, K, D, kp, kd, period=h,
            target_offset=np.asarray(impedance.target_offset, float)))
    elif h > 0:
        controller = builder.AddSystem(JointPdController(kp, kd, period=h))
        reference = builder.AddSystem(SampledJointReference(targets, [m.trapezoidal_move() for m in motions], h))
        builder.Connect(reference.joint_reference_port, controller.joint_reference_port)
    else:
        controller = builder.AddSystem(JointPdController(kp, kd, np.concatenate([targets, np.zeros(n)])))
    builder.Connect(measurements.joint_positions, controller.joint_positions_port)
    builder.Connect(measurements.joint_velocities, controller.joint_velocities_port)
    builder.Connect(controller.joint_torques_port, plant.get_actuation_input_port(robot.instance))
    return controller.joint_torques_port


def apply_base_control_config(config: BaseControlConfig, builder: DiagramBuilder,
                              dynamics: FreeFloatingDynamics, measurements, *, initial_positions: np.ndarray,
                              sample_period: float) -> tuple[OutputPort, OutputPort]:
    """Add the base controller on ``measurements``; return its ``(base_force, base_moment)``
    command ports (N, N m, in B). Gains from the inertia at ``initial_positions`` (rad);
    ``sample_period`` (s) 0: continuous."""
    c, q0 = config, initial_positions
    if c.mode == "attitude_pd":
        kp, kd = base_attitude_gains(dynamics, q0, c.frequency_hz, c.damping_ratio)
    else:  # a free base: zero gains, zero commands
        kp, kd = np.zeros(3), np.zeros(3)
    attitude = builder.AddSystem(BaseAttitudeController([1.0, 0.0, 0.0, 0.0], kp, kd, period=sample_period))
    builder.Connect(measurements.base_attitude, attitude.GetInputPort("base_attitude"))
    builder.Connect(measurements.base_angular_velocity, attitude.GetInputPort("base_angular_velocity"))
    force = attitude.GetOutputPort("base_force")
    if c.cm_frequency_hz > 0:
        ckp, ckd = system_cm_gains(dynamics, q0, c.cm_frequency_hz, c.damping_ratio)
        # The base starts at the world origin with identity attitude: the CM starts at p_bc(q0).
        cm = builder.AddSystem(SystemCmController(dynamics, dynamics.centroidal(q0).p_bc, ckp, ckd,
                                                  period=sample_period))
        for name in ("joint_positions", "joint_velocities", "base_position", "base_attitude",
                     "base_linear_velocity", "base_angular_velocity"):
            builder.Connect(getattr(measurements, name), cm.GetInputPort(name))
        force = cm.base_force_port
    return force, attitude.GetOutputPort("base_moment")


def apply_base_actuation(builder: DiagramBuilder, plant, robot, base_force: OutputPort, base_moment: OutputPort,
                         joint_torque_error=None) -> OutputPort:
    """The base wrench command on the base body (``BaseActuator``), plus ``joint_torque_error``
    (a ``JointTorqueErrorConfig``: unmodelled joint torques, into the plant's applied
    generalized force) if it has any. Returns the actuator's spatial forces, for the plant's
    applied spatial force input (``connect_spatial_forces``, with the contact forces)."""
    actuator = builder.AddSystem(BaseActuator(plant, robot))
    builder.Connect(base_force, actuator.base_force_port)
    builder.Connect(base_moment, actuator.base_moment_port)
    builder.Connect(plant.get_body_poses_output_port(), actuator.body_poses_port)
    if joint_torque_error is not None and joint_torque_error.gravity_fraction > 0:
        error = builder.AddSystem(JointTorqueError(plant, robot, joint_torque_error.gravity_fraction,
                                                   joint_torque_error.gravity))
        builder.Connect(plant.get_state_output_port(robot.instance), error.robot_state_port)
        builder.Connect(error.get_output_port(), plant.get_applied_generalized_force_input_port())
    return actuator.spatial_forces_port
