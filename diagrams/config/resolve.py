"""Everything scenario-wide, resolved once: the sensor preset and its overrides, the faults of
each sensor, the filters' noise levels (``None`` takes the sensors'), their converged start.
The builders (``diagrams.build`` and the ``apply_*_config`` functions of ``diagrams.systems``)
take the per-subsystem structs made here and never the whole scenario."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from diagrams.config.scenario import SENSOR_NAMES, Scenario, ScenarioError
from diagrams.systems.control import BaseControlConfig, JointControlConfig
from diagrams.systems.measurement_chain import KalmanFilterStart, MeasurementChainConfig, TorqueSensorConfig
from diagrams.systems.sensors import SENSOR_PRESETS, Fault, SensorParameters, scaled_noise
from diagrams.systems.trajectories import TrapezoidalMove
from observers.filters import attitude_mekf, base_velocity_kalman
from observers.filters.attitude_mekf import AttitudeFilterParameters
from observers.filters.base_velocity_kalman import KalmanFilterParameters


def robot_description(s: Scenario):
    """The scenario's robot as a ``models.description.RobotDescription`` (hashable: it keys the
    per-process plants; a file path relative to the working directory is made absolute)."""
    from models.description import MODEL_FILE_SUFFIXES, Mount, RobotDescription

    is_file = s.model.lower().endswith(MODEL_FILE_SUFFIXES)
    model = str(Path(s.model).resolve()) if is_file and not s.model.startswith("package://") else s.model
    r = s.robot
    if r is None:
        return RobotDescription(model=model)
    if not is_file:
        raise ScenarioError(f"robot: applies only to a model file (.urdf or .sdf); {s.model!r} is a shipped model")
    mount = None
    if r.mount is not None:
        m = r.mount
        mount = Mount(arm_root=m.arm_root, mass=m.mass, inertia_diagonal=tuple(m.inertia_diagonal),
                      size=tuple(m.size), xyz=tuple(m.xyz), rpy_deg=tuple(m.rpy_deg))
    return RobotDescription(
        model=model,
        package_paths=tuple((name, str(Path(folder).resolve())) for name, folder in r.package_paths.items()),
        mount=mount, base_body=r.base_body, end_effector_frame=r.end_effector_frame,
        weld_joints=tuple(r.weld_joints))


def sensor_faults(s: Scenario) -> dict[str, list[Fault]]:
    """The scenario's faults as ``diagrams.systems.sensors.Fault``s, by sensor name."""
    out = {name: [] for name in SENSOR_NAMES}
    for f in s.faults:
        if f.kind.endswith("_outage"):  # camera_outage, star_tracker_outage
            out[f.kind.removesuffix("_outage")].append(Fault("outage", f.start, f.end))
        else:
            out[f.sensor].append(Fault(f.kind, f.start, f.end, f.channel, f.magnitude))
    return out


def sensor_parameters(s: Scenario) -> SensorParameters:
    """The sensors of ``s``: the preset with the file's ``sensor_parameters``, every noise
    standard deviation times ``sensor_noise_scale`` (``diagrams.systems.sensors.scaled_noise``).
    Everything that reads the sensors' noise (the sensors, the filters' noise levels left null,
    the torque sensors, the checks) reads it from here."""
    if s.sensors not in SENSOR_PRESETS:
        raise ScenarioError(f"sensors: must be one of {', '.join(SENSOR_PRESETS)}; got {s.sensors!r}")
    sp = s.sensor_parameters if s.sensor_parameters is not None else SENSOR_PRESETS[s.sensors]()
    return scaled_noise(sp, s.sensor_noise_scale)


def _filter_parameters(config, cls, sensor_values: dict):
    """``cls`` from a filter config whose ``None`` noise levels take the sensors' values."""
    values = {f.name: getattr(config, f.name) for f in dataclasses.fields(config) if f.name != "initialization"}
    for name, value in sensor_values.items():
        if values[name] is None:
            values[name] = value
    return cls(**values)


def kalman_filter_parameters(s: Scenario) -> KalmanFilterParameters:
    sp = sensor_parameters(s)
    return _filter_parameters(s.kalman_filter, KalmanFilterParameters, {
        "camera_sigma": sp.camera.sigma, "accelerometer_white_noise": sp.accelerometer.white_noise,
        "accelerometer_bias_random_walk": sp.accelerometer.bias_random_walk,
        "unmodelled_accelerometer_bias": math.sqrt(sum(b * b for b in sp.accelerometer.initial_bias) / 3.0)})


def attitude_filter_parameters(s: Scenario) -> AttitudeFilterParameters:
    sp = sensor_parameters(s)
    return _filter_parameters(s.attitude_filter, AttitudeFilterParameters, {
        "star_tracker_sigma": sp.star_tracker.sigma, "gyro_white_noise": sp.gyro.white_noise,
        "gyro_bias_random_walk": sp.gyro.bias_random_walk})


def filter_start_covariance(s: Scenario, name: str):
    """The converged covariance of the scenario's ``kalman_filter`` or ``attitude_filter``."""
    sp, h = sensor_parameters(s), 1.0 / s.sample_rate
    if name == "kalman_filter":
        return base_velocity_kalman.converged_covariance(kalman_filter_parameters(s), h, 1.0 / sp.camera.rate)
    return attitude_mekf.converged_covariance(attitude_filter_parameters(s), h, 1.0 / sp.star_tracker.rate)


def sample_period(s: Scenario) -> float:
    """s between sensor samples; 0 for a continuous (``sample_rate: 0``) scenario."""
    return 1.0 / s.sample_rate if s.sample_rate > 0 else 0.0


def kalman_filter_start(s: Scenario) -> KalmanFilterStart:
    """How the scenario's ``BaseVelocityKalmanFilter`` starts.

    The base starts at the world origin with identity attitude (B = W), so the
    true ``p_bt`` is the target's position and ``v_b`` the scenario's initial
    base velocity; the true accelerometer bias is the sensor's initial bias.
    """
    v0 = np.asarray(s.initial_base_linear_velocity, float)
    sp, params = sensor_parameters(s), kalman_filter_parameters(s)
    truth = np.concatenate([sp.camera.target_position, v0] + (
        [sp.accelerometer.initial_bias] if params.model == "bias_estimating" else []))
    return KalmanFilterStart(s.kalman_filter.initialization, v0, truth)


def measurement_chain_config(s: Scenario) -> MeasurementChainConfig:
    """The sensors, filters and sources of a sampled scenario."""
    kalman = s.base_velocity == "kalman"
    mekf = s.attitude == "mekf"
    return MeasurementChainConfig(
        sample_period=sample_period(s), sensors=sensor_parameters(s), faults=sensor_faults(s),
        attitude=s.attitude, base_velocity=s.base_velocity, base_velocity_white_noise=s.base_velocity_white_noise,
        attitude_filter=attitude_filter_parameters(s) if mekf else None,
        attitude_filter_initialization=s.attitude_filter.initialization,
        kalman_filter=kalman_filter_parameters(s) if kalman else None,
        kalman_filter_start=kalman_filter_start(s) if kalman else None)


def torque_sensor_config(s: Scenario) -> TorqueSensorConfig:
    return TorqueSensorConfig(sigma=sensor_parameters(s).joint_torques.sigma, period=sample_period(s),
                              faults=sensor_faults(s)["joint_torques"])


def joint_control_config(s: Scenario) -> JointControlConfig:
    """Joint PD (or the Sect. 7 Cartesian impedance) about the scenario's set-point, with its
    trapezoidal moves (0-based joints, radians)."""
    q0 = np.radians(s.initial_joint_positions_deg)
    moves = [TrapezoidalMove(joint=m.joint - 1, start=m.start, displacement=np.radians(m.displacement_deg),
                             max_velocity=np.radians(m.max_velocity_deg),
                             acceleration=np.radians(m.acceleration_deg), repeat_every=m.repeat_every)
             for m in s.joint_motions]
    impedance = s.cartesian_impedance
    return JointControlConfig(
        initial_positions=q0, targets=np.radians(s.joint_targets_deg) if s.joint_targets_deg else q0,
        moves=moves, frequency_hz=s.joint_control.frequency_hz, damping_ratio=s.joint_control.damping_ratio,
        sample_period=sample_period(s),
        impedance=(impedance.frequency_hz, impedance.damping_ratio) if impedance is not None else None,
        impedance_offset=np.asarray(impedance.target_offset, float) if impedance is not None else np.zeros(3))


def base_control_config(s: Scenario) -> BaseControlConfig:
    b = s.base_control
    return BaseControlConfig(mode=b.mode, frequency_hz=b.frequency_hz, damping_ratio=b.damping_ratio,
                             cm_frequency_hz=b.cm_frequency_hz,
                             initial_positions=np.radians(s.initial_joint_positions_deg),
                             sample_period=sample_period(s))

