"""A scenario checked and resolved once: ``resolve_scenario(s)`` gives the ``ResolvedScenario``
that the builders (``diagrams.build`` and the ``apply_*_config`` functions of
``diagrams.systems``) read; they never read the ``Scenario`` itself.

Resolving computes, once, what no single config node holds: the robot description, the
sensors (the preset, the file's overrides, ``sensor_noise_scale``), each sensor's faults, the
filters' parameters (their null noise levels the sensors') and converged start, the sample
period and the initial state in radians. The schema nodes the ``apply_*`` functions take
(``joint_control``, ``observers[i]``, ...) are handed on as they are, with the values they
need from elsewhere as explicit arguments.

A scenario is checked once: ``load_scenario`` resolves it, and the result is kept on the
scenario with a copy of its data, so ``build_diagram`` of a loaded scenario does not check it
again; a scenario made or changed in Python is checked at its first build.
"""

import dataclasses
import typing

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from diagrams.config.data import to_data
from diagrams.config.scenario import Scenario
from diagrams.config.validation import check_scenario
from diagrams.systems import robot as robot_config
from diagrams.systems.control import BaseControlConfig, CartesianImpedanceConfig, JointControlConfig
from diagrams.systems.measurement_chain import (
    KalmanFilterStart,
    MeasurementChainConfig,
    TorqueSensorConfig,
    sensor_faults,
)
from diagrams.systems.objects import ContactSolverConfig
from diagrams.systems.observer_stack import DetectorConfig, IsolatorConfig, Sampling
from diagrams.systems.robot import ModelErrorConfig
from diagrams.systems.sensors import SensorParameters, scenario_sensors


@dataclasses.dataclass(frozen=True)
class ResolvedScenario:
    """A checked scenario, resolved: everything the builders read. Angles in radians,
    velocities in rad/s and m/s (the base's in B)."""

    robot: object  # models.description.RobotDescription
    duration: float  # s
    random_seed: int
    sampling: Sampling  # sample and dynamics periods (s; 0: continuous, every sample)
    log_period: float  # s
    simulator: SimulatorConfig
    initial_joint_positions: np.ndarray  # rad
    initial_joint_velocities: np.ndarray  # rad/s
    initial_base_angular_velocity: np.ndarray  # rad/s, in B
    initial_base_linear_velocity: np.ndarray  # m/s, in B
    joint_targets: np.ndarray  # rad (the initial angles unless the file sets them)
    sensors: SensorParameters  # the preset, the file's overrides, sensor_noise_scale
    measurement_chain: MeasurementChainConfig
    torque_sensors: TorqueSensorConfig
    joint_control: JointControlConfig
    joint_motions: tuple
    cartesian_impedance: typing.Optional[CartesianImpedanceConfig]
    base_control: BaseControlConfig
    model_error: typing.Optional[ModelErrorConfig]
    contacts: tuple
    objects: tuple
    contact_solver: ContactSolverConfig
    observers: tuple
    estimates: tuple
    contact_forces: tuple
    detector: typing.Optional[DetectorConfig]
    isolator: typing.Optional[IsolatorConfig]

    @property
    def sample_period(self) -> float:
        return self.sampling.sample_period


def robot_description(s: Scenario):
    """The scenario's robot as a ``models.description.RobotDescription`` (hashable: it keys the
    per-process plants; a file path relative to the working directory is made absolute)."""
    return robot_config.robot_description(s.model, s.robot)


def sensor_parameters(s: Scenario) -> SensorParameters:
    """The sensors of ``s``: the preset with the file's ``sensor_parameters``, every noise
    standard deviation times ``sensor_noise_scale`` (``diagrams.systems.sensors.scaled_noise``)."""
    return scenario_sensors(s.sensors, s.sensor_parameters, s.sensor_noise_scale)


def sample_period(s: Scenario) -> float:
    """s between sensor samples; 0 for a continuous (``sample_rate: 0``) scenario."""
    return 1.0 / s.sample_rate if s.sample_rate > 0 else 0.0


def resolve_scenario(s: Scenario) -> ResolvedScenario:
    """``s`` checked (``ScenarioError`` naming the field) and resolved, once per value of ``s``:
    a second call on the same, unchanged scenario returns the first result without checking."""
    data = to_data(s)
    kept = s.__dict__.get("_resolved")
    if kept is not None and kept[0] == data:
        return kept[1]
    robot = robot_config.robot_description(s.model, s.robot)
    sensors = scenario_sensors(s.sensors, s.sensor_parameters, s.sensor_noise_scale)
    kalman = s.kalman_filter.parameters(sensors) if s.base_velocity == "kalman" else None
    attitude = s.attitude_filter.parameters(sensors) if s.attitude == "mekf" else None
    check_scenario(s, robot=robot, sensors=sensors, kalman_filter=kalman, attitude_filter=attitude)
    resolved = _resolve(s, robot, sensors, kalman, attitude)
    s.__dict__["_resolved"] = (data, resolved)
    return resolved


def _resolve(s: Scenario, robot, sensors: SensorParameters, kalman, attitude) -> ResolvedScenario:
    h = sample_period(s)
    q0 = np.radians(s.initial_joint_positions_deg)
    faults = sensor_faults(s.faults)
    start = None
    if kalman is not None:
        # The base starts at the world origin with identity attitude (B = W), so the true p_bt
        # is the target's position and v_b the initial base velocity; the true accelerometer
        # bias is the sensor's initial bias.
        v0 = np.asarray(s.initial_base_linear_velocity, float)
        truth = np.concatenate([sensors.camera.target_position, v0] + (
            [sensors.accelerometer.initial_bias] if kalman.model == "bias_estimating" else []))
        start = KalmanFilterStart(s.kalman_filter.initialization, v0, truth)
    chain = MeasurementChainConfig(
        sample_period=h, sensors=sensors, faults=faults, attitude=s.attitude, base_velocity=s.base_velocity,
        base_velocity_white_noise=s.base_velocity_white_noise, attitude_filter=attitude,
        attitude_filter_initialization=s.attitude_filter.initialization, kalman_filter=kalman,
        kalman_filter_start=start)
    return ResolvedScenario(
        robot=robot, duration=s.duration, random_seed=s.random_seed, sampling=Sampling(h, s.dynamics_period),
        log_period=s.log_period, simulator=s.simulator, initial_joint_positions=q0,
        initial_joint_velocities=(np.radians(s.initial_joint_velocities_deg) if s.initial_joint_velocities_deg
                                  else np.zeros(len(q0))),
        initial_base_angular_velocity=np.asarray(s.initial_base_angular_velocity, float),
        initial_base_linear_velocity=np.asarray(s.initial_base_linear_velocity, float),
        joint_targets=np.radians(s.joint_targets_deg) if s.joint_targets_deg else q0,
        sensors=sensors, measurement_chain=chain,
        torque_sensors=TorqueSensorConfig(sigma=sensors.joint_torques.sigma, period=h,
                                          faults=faults["joint_torques"]),
        joint_control=s.joint_control, joint_motions=tuple(s.joint_motions),
        cartesian_impedance=s.cartesian_impedance, base_control=s.base_control, model_error=s.model_error,
        contacts=tuple(s.contacts), objects=tuple(s.objects), contact_solver=s.contact_solver,
        observers=tuple(s.observers), estimates=tuple(s.estimates), contact_forces=tuple(s.contact_forces),
        detector=s.detector, isolator=s.isolator)


def measurement_chain_config(s: Scenario) -> MeasurementChainConfig:
    """The sensors, filters and sources of ``s`` (``resolve_scenario(s).measurement_chain``)."""
    return resolve_scenario(s).measurement_chain


def torque_sensor_config(s: Scenario) -> TorqueSensorConfig:
    """The joint torque sensors of ``s`` (``resolve_scenario(s).torque_sensors``)."""
    return resolve_scenario(s).torque_sensors

