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

import dataclasses
import math
import typing

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.systems.sensors import Accelerometer, Gyroscope

from diagrams.systems.checks import ScenarioError, one_of
from diagrams.systems.measurements import FreeFloatingStateSensor
from diagrams.systems.sensors import (
    Fault,
    FrozenSensorMonitor,
    SensorParameters,
    ImuNoise,
    StarTracker,
    TargetCamera,
    UniformNoiseAdder,
    WhiteNoiseSampler,
    add_random_source,
)
from observers.filters import attitude_mekf, base_velocity_kalman
from observers.filters.attitude_mekf import AttitudeFilterParameters, AttitudeMEKF
from observers.filters.base_velocity_kalman import BaseVelocityKalmanFilter, KalmanFilterParameters
from observers.filters.kalman import FILTER_INITIALIZATIONS

OBSERVER_INPUTS = ("joint_positions", "joint_velocities", "base_angular_velocity", "base_linear_velocity",
                   "joint_torques", "base_force", "base_moment")

BASE_VELOCITY_SOURCES = ("truth", "kalman", "white_noise")
ATTITUDE_SOURCES = ("truth", "mekf")
FAULT_KINDS = ("camera_outage", "star_tracker_outage", "freeze", "spike", "nan", "failure")
SENSOR_NAMES = ("gyro", "accelerometer", "joint_encoders", "joint_rates", "joint_torques", "camera", "star_tracker")


def _filter_parameters(config, cls, sensor_values: dict):
    """``cls`` from a filter config whose ``None`` noise levels take the sensors' values."""
    values = {f.name: getattr(config, f.name) for f in dataclasses.fields(config) if f.name != "initialization"}
    for name, value in sensor_values.items():
        if values[name] is None:
            values[name] = value
    return cls(**values)


def _check_filter(path: str, config, params, from_sensors: dict, converged_covariance) -> None:
    """A filter's ``initialization``, its noise levels (a null one is the sensor's, named by
    ``from_sensors``) and its steady state, when it starts converged."""
    one_of(config.initialization, FILTER_INITIALIZATIONS, f"{path}.initialization")
    for field, source in from_sensors.items():
        if not getattr(params, field) > 0:
            raise ScenarioError(f"{path}.{field}: the filter needs a positive noise level and "
                                f"sensor_parameters.{source} is {getattr(params, field)}; set {path}.{field}")
    try:
        params.validate()
        if config.initialization == "converged":  # fails here if there is no steady state (and is cached)
            converged_covariance()
    except ValueError as e:
        raise ScenarioError(str(e)) from None


@dataclasses.dataclass
class KalmanFilterConfig:
    """Base-velocity filter (``observers.filters.base_velocity_kalman``). Noise levels left out
    (null) are the sensors'.

    ``model``: ``paper`` (eqs. 37-38, no bias state; its velocity process noise
    covers ``unmodelled_accelerometer_bias``, null: the RMS of the
    accelerometer's initial bias) or ``bias_estimating`` (the bias in the
    state). ``initialization``: ``converged`` (the filter's steady-state
    covariance and an estimate error drawn from it with the scenario's seed)
    or ``cold`` (from the first camera sample with the ``initial_*`` sigmas).
    """

    model: str = "bias_estimating"  # paper | bias_estimating
    initialization: str = "converged"  # converged | cold
    camera_sigma: typing.Optional[float] = None  # m
    accelerometer_white_noise: typing.Optional[float] = None  # m/s^(3/2)
    accelerometer_bias_random_walk: typing.Optional[float] = None  # m/s^(5/2)
    unmodelled_accelerometer_bias: typing.Optional[float] = None  # m/s^2 per axis (model: paper)
    process_noise_scale: float = 1.0  # multiplies the velocity process noise sigma
    initial_velocity_sigma: float = 0.05  # m/s
    initial_accelerometer_bias_sigma: float = 0.005  # m/s^2

    def parameters(self, sensors: SensorParameters) -> KalmanFilterParameters:
        """The filter's parameters, its null noise levels the ``sensors``'."""
        return _filter_parameters(self, KalmanFilterParameters, {
            "camera_sigma": sensors.camera.sigma, "accelerometer_white_noise": sensors.accelerometer.white_noise,
            "accelerometer_bias_random_walk": sensors.accelerometer.bias_random_walk,
            "unmodelled_accelerometer_bias": math.sqrt(sum(b * b for b in sensors.accelerometer.initial_bias) / 3.0)})

    def check(self, path: str, params: KalmanFilterParameters, sample_period: float, camera_period: float) -> None:
        _check_filter(path, self, params, {"camera_sigma": "camera.sigma",
                                           "accelerometer_white_noise": "accelerometer.white_noise"},
                      lambda: base_velocity_kalman.converged_covariance(params, sample_period, camera_period))


@dataclasses.dataclass
class AttitudeFilterConfig:
    """Attitude MEKF. Noise levels left out (null) are the sensors'. ``initialization``
    as for ``KalmanFilterConfig``."""

    initialization: str = "converged"  # converged | cold
    star_tracker_sigma: typing.Optional[float] = None  # rad
    gyro_white_noise: typing.Optional[float] = None  # rad/s^(1/2)
    gyro_bias_random_walk: typing.Optional[float] = None  # rad/s^(3/2)
    initial_gyro_bias_sigma: float = 1e-5  # rad/s

    def parameters(self, sensors: SensorParameters) -> AttitudeFilterParameters:
        """The filter's parameters, its null noise levels the ``sensors``'."""
        return _filter_parameters(self, AttitudeFilterParameters, {
            "star_tracker_sigma": sensors.star_tracker.sigma, "gyro_white_noise": sensors.gyro.white_noise,
            "gyro_bias_random_walk": sensors.gyro.bias_random_walk})

    def check(self, path: str, params: AttitudeFilterParameters, sample_period: float,
              star_tracker_period: float) -> None:
        _check_filter(path, self, params, {"star_tracker_sigma": "star_tracker.sigma",
                                           "gyro_white_noise": "gyro.white_noise"},
                      lambda: attitude_mekf.converged_covariance(params, sample_period, star_tracker_period))


@dataclasses.dataclass
class FaultConfig:
    """A sensor fault during ``[start, end)`` (``diagrams.systems.sensors.Fault``).

    ``camera_outage`` / ``star_tracker_outage``: no measurements (the filters
    only predict). On any ``sensor``: ``freeze`` (repeats its last sample),
    ``spike`` (adds ``magnitude``), ``nan`` (NaN samples), ``failure`` (reads
    zero); ``channel`` picks one component (-1: all).
    """

    kind: str = ""
    start: float = 0.0  # s
    end: float = 0.0  # s
    sensor: str = ""  # gyro | accelerometer | joint_encoders | joint_rates | joint_torques | camera | star_tracker
    channel: int = -1
    magnitude: float = 0.0  # for spike, in the sensor's unit

    def check(self, path: str, duration: float, sample_rate: float, num_joints: int) -> None:
        n = num_joints
        sizes = {"gyro": 3, "accelerometer": 3, "joint_encoders": n, "joint_rates": n, "joint_torques": n,
                 "camera": 3, "star_tracker": 4}
        one_of(self.kind, FAULT_KINDS, f"{path}.kind")
        if not 0 <= self.start < self.end <= duration:
            raise ScenarioError(f"{path}.end: the window [{self.start}, {self.end}) s must lie in the run "
                                f"(0 to {duration} s)")
        if sample_rate <= 0:
            raise ScenarioError(f"{path}: sensor faults need sampled sensors (sample_rate > 0)")
        if self.kind.endswith("_outage"):
            return
        one_of(self.sensor, SENSOR_NAMES, f"{path}.sensor")
        if not -1 <= self.channel < sizes[self.sensor]:
            raise ScenarioError(f"{path}.channel: {self.sensor} has channels 0 to {sizes[self.sensor] - 1} "
                                f"(-1: all); got {self.channel}")
        if self.sensor == "joint_torques" and self.kind == "freeze":
            raise ScenarioError(f"{path}.kind: joint torque sensors measure the sampled command; use failure, "
                                f"nan or spike")


def sensor_faults(faults) -> dict[str, list[Fault]]:
    """``FaultConfig``s as ``diagrams.systems.sensors.Fault``s, by sensor name."""
    out = {name: [] for name in SENSOR_NAMES}
    for f in faults:
        if f.kind.endswith("_outage"):  # camera_outage, star_tracker_outage
            out[f.kind.removesuffix("_outage")].append(Fault("outage", f.start, f.end))
        else:
            out[f.sensor].append(Fault(f.kind, f.start, f.end, f.channel, f.magnitude))
    return out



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
    random context) that never draws again, or reads ``random_start`` (a port of the
    standard normals a recorded run drew)."""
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
    sample is one whose time changed. Wired the same from sensors or a log's playback;
    ``random_start``: the converged start's standard normals (default: drawn, ``_add_filter``)."""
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
    taken (s). Wired the same from sensors or a log's playback; ``random_start`` as for
    ``apply_attitude_filter``."""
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
