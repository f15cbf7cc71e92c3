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

The blocks are in ``diagrams.systems.controllers``; the configs come from
``diagrams.config.resolve``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import DiagramBuilder, OutputPort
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
from diagrams.systems.trajectories import SampledJointReference
from observers.dynamics import FreeFloatingDynamics


@dataclasses.dataclass
class JointControlConfig:
    """The joint controller: PD gains shaped by ``M*(q0)`` at ``frequency_hz`` and
    ``damping_ratio``, the set-point ``targets`` (rad) and its ``moves`` (``TrapezoidalMove``);
    ``impedance`` = ``(frequency_hz, damping_ratio)`` of the end-effector impedance instead of
    the moves (Sect. 7). ``sample_period`` 0: continuous."""

    initial_positions: np.ndarray  # rad
    targets: np.ndarray  # rad
    moves: list
    frequency_hz: float
    damping_ratio: float
    sample_period: float  # s
    impedance: tuple | None = None
    impedance_offset: np.ndarray | None = None  # m, in B: added to the initial end-effector position


@dataclasses.dataclass
class BaseControlConfig:
    """The base controller: ``mode`` attitude_pd | none, attitude gains from ``diag(I_c(q0))``
    at ``frequency_hz``/``damping_ratio``, and a CM hold at ``cm_frequency_hz`` (0: none)."""

    mode: str
    frequency_hz: float
    damping_ratio: float
    cm_frequency_hz: float
    initial_positions: np.ndarray  # rad
    sample_period: float  # s


def apply_joint_control_config(config: JointControlConfig, builder: DiagramBuilder, plant, robot,
                               dynamics: FreeFloatingDynamics, measurements) -> OutputPort:
    """Add the joint controller on ``measurements``' joint signals; return its torque command (N m),
    which is connected to the plant's actuation."""
    c, n = config, len(robot.joints)
    kp, kd = joint_pd_gains(dynamics, c.initial_positions, c.frequency_hz, c.damping_ratio)
    if c.impedance is not None:
        ee_body = robot.ee_frame.body()
        p_ee = robot.ee_frame.GetFixedPoseInBodyFrame().translation()
        K, D = cartesian_impedance_gains(dynamics, c.initial_positions, ee_body, p_ee, *c.impedance)
        controller = builder.AddSystem(CartesianImpedanceController(
            dynamics, ee_body, p_ee, c.targets, K, D, kp, kd, period=c.sample_period,
            target_offset=c.impedance_offset))
    elif c.sample_period > 0:
        controller = builder.AddSystem(JointPdController(kp, kd, period=c.sample_period))
        reference = builder.AddSystem(SampledJointReference(c.targets, c.moves, c.sample_period))
        builder.Connect(reference.joint_reference_port, controller.joint_reference_port)
    else:
        controller = builder.AddSystem(JointPdController(kp, kd, np.concatenate([c.targets, np.zeros(n)])))
    builder.Connect(measurements.joint_positions, controller.joint_positions_port)
    builder.Connect(measurements.joint_velocities, controller.joint_velocities_port)
    builder.Connect(controller.joint_torques_port, plant.get_actuation_input_port(robot.instance))
    return controller.joint_torques_port


def apply_base_control_config(config: BaseControlConfig, builder: DiagramBuilder,
                              dynamics: FreeFloatingDynamics, measurements) -> tuple[OutputPort, OutputPort]:
    """Add the base controller on ``measurements``; return its ``(base_force, base_moment)``
    command ports (N, N m, in B)."""
    c, q0 = config, config.initial_positions
    if c.mode == "attitude_pd":
        kp, kd = base_attitude_gains(dynamics, q0, c.frequency_hz, c.damping_ratio)
    else:  # a free base: zero gains, zero commands
        kp, kd = np.zeros(3), np.zeros(3)
    attitude = builder.AddSystem(BaseAttitudeController([1.0, 0.0, 0.0, 0.0], kp, kd, period=c.sample_period))
    builder.Connect(measurements.base_attitude, attitude.GetInputPort("base_attitude"))
    builder.Connect(measurements.base_angular_velocity, attitude.GetInputPort("base_angular_velocity"))
    force = attitude.GetOutputPort("base_force")
    if c.cm_frequency_hz > 0:
        ckp, ckd = system_cm_gains(dynamics, q0, c.cm_frequency_hz, c.damping_ratio)
        # The base starts at the world origin with identity attitude: the CM starts at p_bc(q0).
        cm = builder.AddSystem(SystemCmController(dynamics, dynamics.centroidal(q0).p_bc, ckp, ckd,
                                                  period=c.sample_period))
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
