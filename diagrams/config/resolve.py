"""Everything scenario-wide, resolved once: the sensor preset and its overrides, the faults of
each sensor, the filters' noise levels (``None`` takes the sensors'), their converged start.
The builders (``diagrams.build`` and the ``apply_*_config`` functions of ``diagrams.systems``)
take the per-subsystem structs made here and never the whole scenario."""

from __future__ import annotations

import dataclasses
import math

from diagrams.config.scenario import Scenario, ScenarioError
from diagrams.systems.sensors import SENSOR_PRESETS
from diagrams.systems.sensors import SensorParameters
from observers.filters import attitude_mekf, base_velocity_kalman
from observers.filters.attitude_mekf import AttitudeFilterParameters
from observers.filters.base_velocity_kalman import KalmanFilterParameters


def sensor_faults(s: "Scenario", sensor: str):
    """The ``diagrams.systems.sensors.Fault``s of the scenario on ``sensor``."""
    from diagrams.systems.sensors import Fault

    out = []
    for f in s.faults:
        if f.kind == f"{sensor}_outage":
            out.append(Fault("outage", f.start, f.end))
        elif f.sensor == sensor and not f.kind.endswith("_outage"):
            out.append(Fault(f.kind, f.start, f.end, f.channel, f.magnitude))
    return out


def sensor_parameters(s: Scenario) -> SensorParameters:
    if s.sensors not in SENSOR_PRESETS:
        raise ScenarioError(f"sensors: must be one of {', '.join(SENSOR_PRESETS)}; got {s.sensors!r}")
    return s.sensor_parameters if s.sensor_parameters is not None else SENSOR_PRESETS[s.sensors]()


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
