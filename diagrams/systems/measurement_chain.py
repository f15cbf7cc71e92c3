"""What the observers and controllers read: sensors, filters, and the chosen sources.

``apply_measurement_chain_config(config, builder, plant, robot, truth)``
wires, for a sampled scenario (``sample_rate > 0``), from its
``MeasurementChainConfig`` alone (``diagrams.config.resolve`` makes it):

- the ideal signals: Drake ``Gyroscope`` and ``Accelerometer`` on the base
  (sensor frame = base frame), the plant's true state, and a 200 Hz
  ``ZeroOrderHold`` of it for the ``truth`` sources;
- the noisy sensors of ``diagrams.systems.sensors`` with their ``RandomSource``s:
  gyro, accelerometer, joint encoders and rates at the sample rate, camera
  and star tracker at their own rate;
- the ``AttitudeMEKF`` (``attitude: mekf``) and the
  ``BaseVelocityKalmanFilter`` (``base_velocity: kalman``), at the sample
  rate;
- the sources the observers use: base attitude and angular velocity
  (truth: held truth attitude and the gyro; mekf: the filter's attitude
  and bias-corrected gyro), base linear velocity (truth, kalman, or truth
  plus white noise).

``apply_torque_sensor_config`` then measures the controller's command.

Timing: every sensor samples its ideal signal at ``t_k`` and holds it; the
filters update at ``t_k`` from the samples of ``t_{k-1}`` (Drake evaluates
simultaneous updates on the state before them), i.e. they predict over
``[t_{k-1}, t_k]`` with the samples taken at its start, and their outputs
in ``[t_k, t_{k+1})`` are estimates for ``t_k``: every observer input in
one sample interval refers to the same instant.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.systems.sensors import Accelerometer, Gyroscope

from diagrams.systems.measurements import FreeFloatingStateSensor
from diagrams.systems.sensors import (
    FrozenSensorMonitor,
    SensorParameters,
    ImuNoise,
    StarTracker,
    TargetCamera,
    UniformNoiseAdder,
    WhiteNoiseSampler,
    add_random_source,
)
from observers.filters.attitude_mekf import AttitudeFilterParameters, AttitudeMEKF
from observers.filters.base_velocity_kalman import BaseVelocityKalmanFilter, KalmanFilterParameters

OBSERVER_INPUTS = ("joint_positions", "joint_velocities", "base_angular_velocity", "base_linear_velocity",
                   "joint_torques", "base_force", "base_moment")


@dataclasses.dataclass
class Measurements:
    """Output ports of the signals observers, estimators and controllers read."""

    joint_positions: OutputPort
    joint_velocities: OutputPort
    base_angular_velocity: OutputPort  # rad/s, B
    base_linear_velocity: OutputPort  # m/s, B
    base_attitude: OutputPort  # quaternion of R_WB
    base_position: OutputPort  # m, in W: the truth (held), for reporting points in the world
    joint_torques: OutputPort | None = None  # measured
    base_force: OutputPort | None = None  # commanded, B
    base_moment: OutputPort | None = None  # commanded, B
    extra: dict = dataclasses.field(default_factory=dict)  # more signals worth logging

    @classmethod
    def from_state_sensor(cls, sensor: FreeFloatingStateSensor, **actuation) -> "Measurements":
        """Ideal measurements straight from a ``FreeFloatingStateSensor``."""
        return cls(**{name: sensor.GetOutputPort(name) for name in (
            "joint_positions", "joint_velocities", "base_angular_velocity", "base_linear_velocity",
            "base_attitude", "base_position")}, **actuation)

    def connect_observer(self, builder: DiagramBuilder, observer) -> None:
        for name in OBSERVER_INPUTS:
            builder.Connect(getattr(self, name), observer.GetInputPort(name))

    def connect_estimator(self, builder: DiagramBuilder, estimator, observer) -> None:
        builder.Connect(observer.GetOutputPort("residuals"), estimator.GetInputPort("residuals"))
        builder.Connect(self.joint_positions, estimator.GetInputPort("joint_positions"))
        builder.Connect(self.base_attitude, estimator.GetInputPort("base_attitude"))


@dataclasses.dataclass
class KalmanFilterStart:
    """How the ``BaseVelocityKalmanFilter`` starts: ``initialization`` (converged | cold), the
    initial velocity estimate (m/s, B) and the true initial state its converged start is drawn
    about (``[p_bt; v_b]``, and the accelerometer bias for the bias-estimating model)."""

    initialization: str
    initial_velocity: np.ndarray
    true_initial_state: np.ndarray


@dataclasses.dataclass
class MeasurementChainConfig:
    """What ``apply_measurement_chain_config`` needs, resolved from a scenario.

    ``faults`` maps a sensor name (``gyro``, ``accelerometer``,
    ``joint_encoders``, ``joint_rates``, ``camera``, ``star_tracker``) to its
    ``Fault``s. ``attitude``: truth | mekf; ``base_velocity``: truth | kalman |
    white_noise (with ``base_velocity_white_noise``, m/s). The filters'
    parameters are ``None`` when their source is not chosen.
    """

    sample_period: float  # s
    sensors: SensorParameters
    faults: dict
    attitude: str
    base_velocity: str
    base_velocity_white_noise: float
    attitude_filter: AttitudeFilterParameters | None = None
    attitude_filter_initialization: str = "converged"
    kalman_filter: KalmanFilterParameters | None = None
    kalman_filter_start: KalmanFilterStart | None = None

    def faults_of(self, sensor: str) -> list:
        return list(self.faults.get(sensor, ()))


@dataclasses.dataclass
class TorqueSensorConfig:
    """The joint torque sensors: uniform noise of ``sigma`` (N m) on the command, sampled every
    ``period`` (s), with their ``Fault``s."""

    sigma: float
    period: float
    faults: list = dataclasses.field(default_factory=list)


def _add_filter(builder, system, random_start=None):
    """Add a filter; a converged one draws its start from a ``RandomSource`` (the diagram's
    random context) that never draws again."""
    system = builder.AddSystem(system)
    if system.initialization == "converged":
        size = system.random_start_port.size()
        if random_start is None:
            random_start = add_random_source(builder, size, NEVER).get_output_port()
        builder.Connect(random_start, system.random_start_port)
    return system


NEVER = 1e12  # s: the period of a random source read once


def _noisy(builder, system, ideal_port, size, period, distribution=RandomDistribution.kGaussian):
    system = builder.AddSystem(system)
    builder.Connect(ideal_port, system.GetInputPort("ideal"))
    builder.Connect(add_random_source(builder, size, period, distribution).get_output_port(),
                    system.GetInputPort("random"))
    return system


def apply_measurement_chain_config(config: MeasurementChainConfig, builder: DiagramBuilder, plant, robot,
                                   truth: FreeFloatingStateSensor) -> Measurements:
    """Sensors, filters and source selection of a sampled scenario (see module doc)."""
    c = config
    h = c.sample_period
    sp = c.sensors
    n = len(robot.joints)

    held_state = builder.AddNamedSystem("truth_hold", ZeroOrderHold(h, truth.robot_state_port.size()))
    builder.Connect(plant.get_state_output_port(robot.instance), held_state.get_input_port())
    held = builder.AddSystem(FreeFloatingStateSensor(plant, robot))
    held.set_name("held_truth")
    builder.Connect(held_state.get_output_port(), held.robot_state_port)

    gyro_ideal = builder.AddSystem(Gyroscope(robot.base, RigidTransform()))
    accel_ideal = builder.AddSystem(Accelerometer(robot.base, RigidTransform(), np.zeros(3)))
    for sensor in (gyro_ideal, accel_ideal):
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(plant.get_body_spatial_velocities_output_port(), sensor.get_body_velocities_input_port())
    builder.Connect(plant.get_body_spatial_accelerations_output_port(), accel_ideal.get_body_accelerations_input_port())
    gyro = _noisy(builder, ImuNoise(h, sp.gyro, "gyro", c.faults_of("gyro")),
                  gyro_ideal.get_measurement_output_port(), 6, h)
    accel = _noisy(builder, ImuNoise(h, sp.accelerometer, "accelerometer", c.faults_of("accelerometer"),
                                  acceleration=True),
                   accel_ideal.get_measurement_output_port(), 6, h)
    # The encoders and rate sensors sample their rows of the robot's state themselves.
    state, size = plant.get_state_output_port(robot.instance), truth.robot_state_port.size()
    encoders = _noisy(builder, WhiteNoiseSampler(n, h, sp.joint_encoders.sigma, "joint_encoders",
                                                 c.faults_of("joint_encoders"), truth.joint_position_rows, size),
                      state, n, h)
    rates = _noisy(builder, WhiteNoiseSampler(n, h, sp.joint_rates.sigma, "joint_rate_sensors",
                                              c.faults_of("joint_rates"), truth.joint_velocity_rows, size),
                   state, n, h)

    monitored = {"gyro": (gyro.measurement_port, sp.gyro.white_noise), "accelerometer":
                 (accel.measurement_port, sp.accelerometer.white_noise),
                 "joint_encoders": (encoders.measurement_port, sp.joint_encoders.sigma),
                 "joint_rates": (rates.measurement_port, sp.joint_rates.sigma)}
    extra = {}
    noisy = {name: port for name, (port, sigma) in monitored.items() if sigma > 0}  # only a noisy sensor
    if noisy:  # is expected never to repeat a sample; one block watches them all
        monitor = builder.AddSystem(FrozenSensorMonitor({name: port.size() for name, port in noisy.items()}, h))
        for name, port in noisy.items():
            builder.Connect(port, monitor.GetInputPort(name))
            extra[f"{name}_frozen"] = monitor.GetOutputPort(f"{name}_frozen_channels")
    extra |= {"gyro": gyro.measurement_port, "gyro_bias": gyro.bias_port,
             "accelerometer": accel.measurement_port, "true_base_linear_velocity": held.GetOutputPort("base_linear_velocity"),
             "true_base_attitude": held.GetOutputPort("base_attitude")}

    # Attitude and angular velocity.
    if c.attitude == "mekf":
        tracker = builder.AddSystem(StarTracker(sp.star_tracker, c.faults_of("star_tracker")))
        builder.Connect(truth.GetOutputPort("base_attitude"), tracker.GetInputPort("base_attitude"))
        builder.Connect(add_random_source(builder, 3, tracker.period).get_output_port(), tracker.random_port)
        mekf = apply_attitude_filter(c, builder, gyro.measurement_port, tracker.attitude_port,
                                     tracker.sample_time_port, tracker.period)
        attitude, angular_velocity = mekf.attitude_port, mekf.angular_velocity_port
        extra.update(star_tracker=tracker.attitude_port, **attitude_filter_logs(mekf))
    else:
        attitude, angular_velocity = held.GetOutputPort("base_attitude"), gyro.measurement_port

    # Base linear velocity.
    if c.base_velocity == "kalman":
        camera = builder.AddSystem(TargetCamera(sp.camera, c.faults_of("camera")))
        builder.Connect(truth.GetOutputPort("base_attitude"), camera.base_attitude_port)
        builder.Connect(truth.GetOutputPort("base_position"), camera.base_position_port)
        builder.Connect(add_random_source(builder, 3, camera.period).get_output_port(), camera.random_port)
        kalman = apply_velocity_filter(c, builder, gyro.measurement_port, accel.measurement_port,
                                       camera.position_port, camera.sample_time_port, camera.period)
        linear_velocity = kalman.base_linear_velocity_port
        extra.update(camera=camera.position_port, camera_sample_time=camera.sample_time_port,
                     **velocity_filter_logs(kalman))
    elif c.base_velocity == "white_noise":
        noisy = _noisy(builder, WhiteNoiseSampler(3, h, c.base_velocity_white_noise, "base_velocity_noise"),
                       truth.GetOutputPort("base_linear_velocity"), 3, h)
        linear_velocity = noisy.measurement_port
    else:
        linear_velocity = held.GetOutputPort("base_linear_velocity")

    return Measurements(joint_positions=encoders.measurement_port, joint_velocities=rates.measurement_port,
                        base_angular_velocity=angular_velocity, base_linear_velocity=linear_velocity,
                        base_attitude=attitude, base_position=held.GetOutputPort("base_position"), extra=extra)


def apply_attitude_filter(config: MeasurementChainConfig, builder: DiagramBuilder, gyro: OutputPort,
                          star_tracker_attitude: OutputPort, star_tracker_sample_time: OutputPort,
                          star_tracker_period: float, random_start: OutputPort | None = None) -> AttitudeMEKF:
    """The ``AttitudeMEKF`` at the sample rate on the gyro (rad/s, B) and the star tracker's
    attitude (quaternion of ``R_WB``) with the time it was taken (s); a new star tracker
    sample is one whose time changed. Wired the same from sensors or a log's playback."""
    c = config
    mekf = _add_filter(builder, AttitudeMEKF(
        c.sample_period, c.attitude_filter, star_tracker_period, c.attitude_filter_initialization,
        true_attitude=[1.0, 0.0, 0.0, 0.0], true_gyro_bias=c.sensors.gyro.initial_bias),  # B = W at t = 0
        random_start)
    builder.Connect(gyro, mekf.gyro_port)
    builder.Connect(star_tracker_attitude, mekf.star_tracker_attitude_port)
    builder.Connect(star_tracker_sample_time, mekf.star_tracker_sample_time_port)
    return mekf


def attitude_filter_logs(mekf: AttitudeMEKF) -> dict:
    """The ``AttitudeMEKF`` signals a run logs."""
    return dict(mekf_attitude=mekf.attitude_port, mekf_gyro_bias=mekf.GetOutputPort("gyro_bias"),
                mekf_valid=mekf.GetOutputPort("valid"),
                mekf_attitude_covariance=mekf.GetOutputPort("attitude_covariance"))


def apply_velocity_filter(config: MeasurementChainConfig, builder: DiagramBuilder, gyro: OutputPort,
                          accelerometer: OutputPort, camera_position: OutputPort, camera_sample_time: OutputPort,
                          camera_period: float, random_start: OutputPort | None = None) -> BaseVelocityKalmanFilter:
    """The ``BaseVelocityKalmanFilter`` at the sample rate on the gyro (rad/s, B), the
    accelerometer (m/s^2, B) and the camera's target position (m, B) with the time it was
    taken (s). Wired the same from sensors or a log's playback."""
    c, start = config, config.kalman_filter_start
    kalman = _add_filter(builder, BaseVelocityKalmanFilter(
        c.sample_period, c.kalman_filter, camera_period, start.initialization, start.initial_velocity,
        start.true_initial_state), random_start)
    builder.Connect(gyro, kalman.angular_velocity_port)
    builder.Connect(accelerometer, kalman.acceleration_port)
    builder.Connect(camera_position, kalman.camera_position_port)
    builder.Connect(camera_sample_time, kalman.camera_sample_time_port)
    return kalman


def velocity_filter_logs(kalman: BaseVelocityKalmanFilter) -> dict:
    """The ``BaseVelocityKalmanFilter`` signals a run logs."""
    logs = dict(kalman_velocity=kalman.base_linear_velocity_port,
                kalman_velocity_covariance=kalman.velocity_covariance_port,
                kalman_velocity_correction=kalman.velocity_correction_port,
                kalman_correction_time=kalman.correction_time_port,
                kalman_valid=kalman.valid_port)
    if kalman.params.model == "bias_estimating":
        logs["kalman_accelerometer_bias"] = kalman.accelerometer_bias_port
    return logs


def apply_torque_sensor_config(config: TorqueSensorConfig, builder: DiagramBuilder, command: OutputPort) -> OutputPort:
    """Joint torque sensors: the torque the plant applies (``command``: its net actuation, the
    held command clamped to the effort limits) plus uniform noise."""
    size, period = command.size(), config.period
    adder = builder.AddSystem(UniformNoiseAdder(size, config.sigma, "joint_torque_sensors", config.faults, period))
    builder.Connect(command, adder.signal_port)
    builder.Connect(add_random_source(builder, size, period, RandomDistribution.kUniform).get_output_port(),
                    adder.random_port)
    return adder.measurement_port
