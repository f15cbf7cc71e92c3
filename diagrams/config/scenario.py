"""Scenario: everything one simulation run needs, loaded from YAML.

Follows Drake's ``examples/hardware_sim`` pattern: a dataclass tree loaded
with ``pydrake.common.yaml.yaml_load_typed``. A scenario file holds one
scenario with its fields at the top level; a field left out keeps its
default. Before the typed load, the raw YAML is checked against the
dataclasses, so a mistake is reported with the path of the field
(``contacts[0].force``) and what is allowed there, as a ``ScenarioError``.

Units: seconds, metres, newtons, degrees where the field name says
``_deg``, radians otherwise. ``point`` is in the body frame; ``force`` and
``torque`` are in the world frame.
"""


import dataclasses
import math
import typing
from pathlib import Path

from pydrake.common.yaml import yaml_load_data
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from diagrams.config.data import check_data, to_data

from diagrams.systems.sensors import SENSOR_PRESETS, SensorParameters
from observers import OBSERVER_KINDS, ObserverGains
from observers.filters.attitude_mekf import AttitudeFilterParameters
from observers.filters import attitude_mekf, base_velocity_kalman
from observers.filters.base_velocity_kalman import KalmanFilterParameters
from observers.filters.kalman import FILTER_INITIALIZATIONS
from observers.momentum.wrench_estimator import RESIDUAL_SETS

BASE_VELOCITY_SOURCES = ("truth", "kalman", "white_noise")
ATTITUDE_SOURCES = ("truth", "mekf")

PAPER_Q0_DEG = [-3.0, 30.0, 0.0, 130.0, 0.0, -60.0, 0.0]


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the field."""


CONTACT_FRAMES = ("world", "end_effector")
CONTACT_PROFILES = ("constant", "half_sine")
ESTIMATE_FRAMES = ("world", "base", "end_effector")


@dataclasses.dataclass
class ContactConfig:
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


@dataclasses.dataclass
class ObserverConfig:
    name: str = ""
    kind: str = "centroid_joints"  # base_joints | centroid_joints
    gains: ObserverGains = dataclasses.field(default_factory=ObserverGains)


@dataclasses.dataclass
class EstimateConfig:
    name: str = ""
    observer: str = ""  # name of an observer of this scenario
    residuals: str = "decoupled"  # all | decoupled
    force_only: bool = False  # estimate a pure force at the point (eq. 27)
    body: str = "link7"
    point: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Also log the estimate expressed in this frame, as <name>_in_<frame> (the world-frame
    # estimate <name> is always logged): world | base | end_effector (the model's ee frame,
    # rotated with the measured joint angles)
    frame: str = "world"
    # Above this condition number of its least-squares map the estimate is flagged not valid
    # (logged as <name>_valid, with <name>_condition_number); the shipped ones are 2-15.
    max_condition: float = 1000.0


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


@dataclasses.dataclass
class JointTorqueErrorConfig:
    """Unmodelled joint torques ``tau_err(q) = gravity_fraction * tau_g(q)``.

    ``tau_g(q)`` is the arm's joint gravity torque in a uniform field
    ``gravity`` (m/s^2, fixed in the base frame B): the residual of an
    imperfect gravity compensation (the OOS-Sim facility's, paper Sect. 7.1).
    It acts on the plant; neither the torque sensors nor the observers know it.
    """

    gravity_fraction: float = 0.0
    gravity: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, -9.81])


@dataclasses.dataclass
class ModelErrorConfig:
    """The observers' model differs from the plant (the plant stays exact).

    ``mass_scale`` and ``inertia_scale``: one factor per arm link (empty:
    1); ``com_offset`` (m): added to every arm link's CM, in the link frame;
    ``joint_torque_error``: unmodelled configuration-dependent joint torques.
    """

    mass_scale: typing.List[float] = dataclasses.field(default_factory=list)
    inertia_scale: typing.List[float] = dataclasses.field(default_factory=list)
    com_offset: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    joint_torque_error: JointTorqueErrorConfig = dataclasses.field(default_factory=JointTorqueErrorConfig)


@dataclasses.dataclass
class JointControlConfig:
    """Joint PD: every joint at ``frequency_hz`` with ``damping_ratio``."""

    frequency_hz: float = 1.5
    damping_ratio: float = 1.0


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


@dataclasses.dataclass
class JointMotionConfig:
    """A trapezoidal-velocity move of one joint about its initial angle."""

    joint: int = 1  # 1-based joint number
    start: float = 0.0  # s
    displacement_deg: float = 0.0
    max_velocity_deg: float = 10.0  # deg/s
    acceleration_deg: float = 20.0  # deg/s^2
    repeat_every: float = 0.0  # s; > 0: the move goes back and forth, one every repeat_every seconds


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


@dataclasses.dataclass
class AttitudeFilterConfig:
    """Attitude MEKF. Noise levels left out (null) are the sensors'. ``initialization``
    as for ``KalmanFilterConfig``."""

    initialization: str = "converged"  # converged | cold
    star_tracker_sigma: typing.Optional[float] = None  # rad
    gyro_white_noise: typing.Optional[float] = None  # rad/s^(1/2)
    gyro_bias_random_walk: typing.Optional[float] = None  # rad/s^(3/2)
    initial_gyro_bias_sigma: float = 1e-5  # rad/s


@dataclasses.dataclass
class DetectorConfig:
    """Contact detection on one observer's residuals (``observers.contacts.detector``)."""

    observer: str = ""  # name of an observer of this scenario
    channels: str = "decoupled"  # decoupled (moment and joints) | all
    threshold_multiple: float = 10.0  # times the calibration RMS
    thresholds: typing.List[float] = dataclasses.field(default_factory=list)  # 6+n values instead of calibrating
    calibration_start: float = 0.5  # s, contact-free window for the noise level
    calibration_end: float = 2.0  # s
    min_duration: float = 0.01  # s above threshold before the flag rises (and below before it falls)
    release_fraction: float = 0.5  # hysteresis: release below this fraction of the threshold


@dataclasses.dataclass
class IsolatorConfig:
    """Contact isolation on the detector's observer (``observers.contacts.isolator``)."""

    method: str = "surface_fit"  # surface_fit | decoupled (Sect. 5.2) | all_residuals (Sect. 5.1)
    # isolation starts this many time constants of the slowest gain after the detection
    settling_time_constants: float = 3.0
    period: float = 0.05  # s between isolations while the contact lasts
    ambiguity_margin: float = 2.0  # noise standard deviations to the runner-up for an isolated answer
    fit_quantile: float = 0.9999  # chi-square quantile above which the best body does not fit (no_fit)
    max_condition: float = 1000.0  # eq. 32 rank threshold of the paper's lines of action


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


FAULT_KINDS = ("camera_outage", "star_tracker_outage", "freeze", "spike", "nan", "failure")
SENSOR_NAMES = ("gyro", "accelerometer", "joint_encoders", "joint_rates", "joint_torques", "camera", "star_tracker")


def default_simulator_config() -> SimulatorConfig:
    """Drake's ``SimulatorConfig`` with our defaults: RK3 with error control, 1e-6 accuracy,
    10 ms largest step (every run of the paper's figures uses these)."""
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.01, accuracy=1e-6,
                           use_error_control=True)


@dataclasses.dataclass
class Scenario:
    model: str = "paper_robot"
    duration: float = 6.0  # s
    random_seed: int = 0
    sample_rate: float = 200.0  # Hz of the measurement holds; 0 = continuous
    # s; the observers and estimators evaluate their configuration-dependent matrices from
    # joint angles latched every dynamics_period (a multiple of the sample period);
    # 0 = every sample
    dynamics_period: float = 0.0
    log_period: float = 0.005  # s
    initial_joint_positions_deg: typing.List[float] = dataclasses.field(
        default_factory=lambda: list(PAPER_Q0_DEG))
    initial_joint_velocities_deg: typing.List[float] = dataclasses.field(default_factory=list)
    joint_targets_deg: typing.List[float] = dataclasses.field(default_factory=list)  # [] = hold initial
    initial_base_angular_velocity: typing.List[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0])  # rad/s, in B
    initial_base_linear_velocity: typing.List[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0])  # m/s, in B
    joint_motions: typing.List[JointMotionConfig] = dataclasses.field(default_factory=list)
    sensors: str = "ideal"  # preset: ideal | paper
    # Sensor parameters; a scenario file gives only what it changes from the
    # preset. None (in Python) means the preset's.
    sensor_parameters: typing.Optional[SensorParameters] = None
    base_velocity: str = "truth"  # truth | kalman | white_noise
    base_velocity_white_noise: float = 1e-3  # m/s, sigma for base_velocity: white_noise
    attitude: str = "truth"  # truth | mekf
    kalman_filter: KalmanFilterConfig = dataclasses.field(default_factory=KalmanFilterConfig)
    attitude_filter: AttitudeFilterConfig = dataclasses.field(default_factory=AttitudeFilterConfig)
    joint_control: JointControlConfig = dataclasses.field(default_factory=JointControlConfig)
    base_control: BaseControlConfig = dataclasses.field(default_factory=BaseControlConfig)
    # End-effector impedance instead of the joint PD (None: joint PD)
    cartesian_impedance: typing.Optional[CartesianImpedanceConfig] = None
    model_error: typing.Optional[ModelErrorConfig] = None
    simulator: SimulatorConfig = dataclasses.field(default_factory=default_simulator_config)
    contacts: typing.List[ContactConfig] = dataclasses.field(default_factory=list)
    observers: typing.List[ObserverConfig] = dataclasses.field(default_factory=list)
    estimates: typing.List[EstimateConfig] = dataclasses.field(default_factory=list)
    detector: typing.Optional[DetectorConfig] = None
    isolator: typing.Optional[IsolatorConfig] = None
    faults: typing.List[FaultConfig] = dataclasses.field(default_factory=list)

    def __eq__(self, other) -> bool:  # by value: Drake's SimulatorConfig alone compares by identity
        return isinstance(other, Scenario) and to_data(self) == to_data(other)


def read_yaml(filename, data, what: str = "scenario", error=ScenarioError):
    """``(text, parsed data)`` of a YAML file or string; ``error`` if unreadable or not YAML."""
    if (filename is None) == (data is None):
        raise TypeError("give exactly one of filename or data")
    where = str(filename) if filename is not None else "<string>"
    if filename is not None:
        try:
            data = Path(filename).read_text()
        except OSError as e:
            raise error(f"{where}: cannot read the {what} file: {e.strerror}") from None
    try:
        return data, yaml_load_data(data)
    except Exception as e:  # a YAML syntax error
        raise error(f"{where}: not valid YAML: {e}") from None


def load_scenario(filename: str | Path | None = None, *, data: str | None = None) -> Scenario:
    """Load and validate a scenario from a YAML file (or a YAML string)."""
    return scenario_from_data(read_yaml(filename, data)[1])


def scenario_from_data(raw) -> Scenario:
    """Check and load a scenario from parsed YAML data (what ``load_scenario`` parses).

    ``check_data`` first, for messages that name the field; then Drake's public
    ``yaml_load_typed`` (strict: no YAML key without a schema field) on the
    data written back as text, over defaults that hold the sensor preset.
    The text is JSON (a subset of YAML, and written 10 times faster than
    YAML; YAML when a value is not finite): 4.6 ms per scenario, where
    Drake's private merge of parsed data took 0.5 ms.
    """
    import json

    from pydrake.common.yaml import yaml_dump, yaml_load_typed

    if raw is None:  # an empty document: every field at its default
        raw = {}
    if isinstance(raw, dict) and "integrator" in raw:  # the schema before Drake's SimulatorConfig
        raise ScenarioError(
            "integrator: replaced by simulator, Drake's SimulatorConfig (integration_scheme, max_step_size, "
            "accuracy, use_error_control); e.g. simulator: {integration_scheme: runge_kutta3, "
            "max_step_size: 0.01, accuracy: 1.0e-6}")
    check_data(raw, Scenario, "", ScenarioError)
    preset = raw.get("sensors", "ideal")
    if preset not in SENSOR_PRESETS:
        raise ScenarioError(f"sensors: must be one of {', '.join(SENSOR_PRESETS)}; got {preset!r}")
    # The file's sensor_parameters override the preset field by field.
    defaults = Scenario(sensors=preset, sensor_parameters=SENSOR_PRESETS[preset]())
    try:
        text = json.dumps(raw, allow_nan=False)
    except ValueError:  # inf or nan, which JSON cannot spell
        text = yaml_dump(raw)
    scenario = yaml_load_typed(schema=Scenario, data=text, defaults=defaults,
                               allow_yaml_with_no_schema=False, allow_schema_with_no_yaml=True,
                               retain_map_defaults=True)
    validate_scenario(scenario)
    return scenario


# -- resolved parameters -------------------------------------------------------------

def with_contacts_moved(s: "Scenario", moves: dict, duration: float) -> "Scenario":
    """A shorter copy of ``s``: only the contacts ``moves`` names (index -> new start, s,
    keeping its length; or -> ``(start, end)``), everything else as is, and ``duration``
    (s). For quick runs of the long shipped scenarios (tests, notebooks)."""
    contacts = []
    for i, t in moves.items():
        c = s.contacts[i]
        start, end = (t, t + c.end - c.start) if isinstance(t, (int, float)) else t
        contacts.append(dataclasses.replace(c, start=start, end=end))
    return dataclasses.replace(s, contacts=contacts, duration=duration)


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


def _validate_sensors(s: Scenario) -> None:
    sp = sensor_parameters(s)
    for name in ("gyro", "accelerometer"):
        imu = getattr(sp, name)
        for field in ("white_noise", "bias_random_walk"):
            _non_negative(getattr(imu, field), f"sensor_parameters.{name}.{field}")
        _vector3(imu.initial_bias, f"sensor_parameters.{name}.initial_bias")
    for name in ("joint_encoders", "joint_rates", "joint_torques"):
        _non_negative(getattr(sp, name).sigma, f"sensor_parameters.{name}.sigma")
    for name in ("camera", "star_tracker"):
        c = getattr(sp, name)
        _positive(c.rate, f"sensor_parameters.{name}.rate", "Hz")
        if s.sample_rate > 0 and c.rate > s.sample_rate:
            raise ScenarioError(f"sensor_parameters.{name}.rate: {c.rate} Hz is above the sample rate "
                                f"({s.sample_rate} Hz) of the filters that read it")
        _non_negative(c.sigma, f"sensor_parameters.{name}.sigma")
        _positive(c.correlation_time, f"sensor_parameters.{name}.correlation_time", "s")
    _vector3(sp.camera.target_position, "sensor_parameters.camera.target_position")

    if s.base_velocity not in BASE_VELOCITY_SOURCES:
        raise ScenarioError(f"base_velocity: must be one of {', '.join(BASE_VELOCITY_SOURCES)}; got {s.base_velocity!r}")
    if s.attitude not in ATTITUDE_SOURCES:
        raise ScenarioError(f"attitude: must be one of {', '.join(ATTITUDE_SOURCES)}; got {s.attitude!r}")
    _non_negative(s.base_velocity_white_noise, "base_velocity_white_noise")
    if s.sample_rate == 0:
        noisy = sp != SENSOR_PRESETS["ideal"]()
        if noisy or s.base_velocity != "truth" or s.attitude != "truth" or s.joint_motions:
            raise ScenarioError("sample_rate: 0 (continuous) needs sensors: ideal, base_velocity: truth, "
                                "attitude: truth and no joint_motions; set a sample rate")
    filters = []
    if s.base_velocity == "kalman":
        filters.append(("kalman_filter", kalman_filter_parameters(s),
                        {"camera_sigma": "camera.sigma", "accelerometer_white_noise": "accelerometer.white_noise"}))
    if s.attitude == "mekf":
        filters.append(("attitude_filter", attitude_filter_parameters(s),
                        {"star_tracker_sigma": "star_tracker.sigma", "gyro_white_noise": "gyro.white_noise"}))
    for name, params, from_sensors in filters:
        config = getattr(s, name)
        if config.initialization not in FILTER_INITIALIZATIONS:
            raise ScenarioError(f"{name}.initialization: must be one of {', '.join(FILTER_INITIALIZATIONS)}; "
                                f"got {config.initialization!r}")
        for field, source in from_sensors.items():
            if not getattr(params, field) > 0:
                raise ScenarioError(f"{name}.{field}: the filter needs a positive noise level and "
                                    f"sensor_parameters.{source} is {getattr(params, field)}; set {name}.{field}")
        try:
            params.validate()
            if config.initialization == "converged":  # fails here if there is no steady state (and is cached)
                filter_start_covariance(s, name)
        except ValueError as e:
            raise ScenarioError(str(e)) from None


# -- semantic check ---------------------------------------------------------------

def _non_negative(value, path: str) -> None:
    if not math.isfinite(value) or value < 0:
        raise ScenarioError(f"{path}: must be >= 0, got {value!r}")


def _vector3(value, path: str) -> None:
    if len(value) != 3:
        raise ScenarioError(f"{path}: expected 3 numbers, got {len(value)}")


def _positive(value, path: str, unit: str) -> None:
    if not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{path}: must be a positive number ({unit}), got {value!r}")


def validate_scenario(s: Scenario) -> None:
    """Check a scenario against the model and itself; raise ``ScenarioError``."""
    from diagrams.systems.robot import robot_summary  # the model is needed for names and sizes

    try:
        summary = robot_summary(s.model)
    except ValueError as e:
        raise ScenarioError(f"model: {e}") from None
    n, bodies = summary.num_joints, summary.body_names

    _positive(s.duration, "duration", "s")
    if s.sample_rate < 0 or not math.isfinite(s.sample_rate):
        raise ScenarioError(f"sample_rate: must be >= 0 Hz (0 = continuous), got {s.sample_rate!r}")
    _positive(s.log_period, "log_period", "s")
    if s.random_seed < 0:
        raise ScenarioError(f"random_seed: must be >= 0, got {s.random_seed}")
    if len(s.initial_joint_positions_deg) != n:
        raise ScenarioError(f"initial_joint_positions_deg: model {s.model!r} has {n} joints, "
                            f"got {len(s.initial_joint_positions_deg)} values")
    for name in ("initial_joint_velocities_deg", "joint_targets_deg"):
        value = getattr(s, name)
        if value and len(value) != n:
            raise ScenarioError(f"{name}: model {s.model!r} has {n} joints, got {len(value)} "
                                "values (or leave it empty)")
    _vector3(s.initial_base_angular_velocity, "initial_base_angular_velocity")
    _vector3(s.initial_base_linear_velocity, "initial_base_linear_velocity")
    for i, m in enumerate(s.joint_motions):
        path = f"joint_motions[{i}]"
        if not 1 <= m.joint <= n:
            raise ScenarioError(f"{path}.joint: must be a joint number from 1 to {n}, got {m.joint}")
        if m.start < 0:
            raise ScenarioError(f"{path}.start: must be >= 0 s, got {m.start}")
        _positive(m.max_velocity_deg, f"{path}.max_velocity_deg", "deg/s")
        _positive(m.acceleration_deg, f"{path}.acceleration_deg", "deg/s^2")
        _non_negative(m.repeat_every, f"{path}.repeat_every")
        from diagrams.systems.trajectories import TrapezoidalMove

        try:
            once = TrapezoidalMove(0, 0.0, math.radians(m.displacement_deg), math.radians(m.max_velocity_deg),
                                   math.radians(m.acceleration_deg))
        except (ValueError, OverflowError) as e:  # a profile too extreme to time (e.g. 1e-195 deg/s^2)
            raise ScenarioError(f"{path}.acceleration_deg: no trapezoidal profile with "
                                f"{m.max_velocity_deg} deg/s and {m.acceleration_deg} deg/s^2: {e}") from None
        if m.repeat_every > 0:
            if m.repeat_every < once.end:
                raise ScenarioError(f"{path}.repeat_every: {m.repeat_every} s is shorter than one move ({once.end:.3f} s)")
    _validate_sensors(s)
    sizes = {"gyro": 3, "accelerometer": 3, "joint_encoders": n, "joint_rates": n, "joint_torques": n,
             "camera": 3, "star_tracker": 4}
    for i, f in enumerate(s.faults):
        path = f"faults[{i}]"
        if f.kind not in FAULT_KINDS:
            raise ScenarioError(f"{path}.kind: must be one of {', '.join(FAULT_KINDS)}; got {f.kind!r}")
        if not 0 <= f.start < f.end <= s.duration:
            raise ScenarioError(f"{path}.end: the window [{f.start}, {f.end}) s must lie in the run (0 to {s.duration} s)")
        if s.sample_rate <= 0:
            raise ScenarioError(f"{path}: sensor faults need sampled sensors (sample_rate > 0)")
        if f.kind.endswith("_outage"):
            continue
        if f.sensor not in SENSOR_NAMES:
            raise ScenarioError(f"{path}.sensor: must be one of {', '.join(SENSOR_NAMES)}; got {f.sensor!r}")
        if not -1 <= f.channel < sizes[f.sensor]:
            raise ScenarioError(f"{path}.channel: {f.sensor} has channels 0 to {sizes[f.sensor] - 1} (-1: all); got {f.channel}")
        if f.sensor == "joint_torques" and f.kind == "freeze":
            raise ScenarioError(f"{path}.kind: joint torque sensors measure the sampled command; use failure, nan or spike")
    _validate_sect7(s, n)
    _positive(s.joint_control.frequency_hz, "joint_control.frequency_hz", "Hz")
    _positive(s.joint_control.damping_ratio, "joint_control.damping_ratio", "-")
    if s.base_control.mode not in ("attitude_pd", "none"):
        raise ScenarioError(f"base_control.mode: must be one of attitude_pd, none; got {s.base_control.mode!r}")
    _positive(s.base_control.frequency_hz, "base_control.frequency_hz", "Hz")
    _positive(s.base_control.damping_ratio, "base_control.damping_ratio", "-")
    _non_negative(s.base_control.cm_frequency_hz, "base_control.cm_frequency_hz")
    sim = s.simulator
    if sim.integration_scheme not in GetIntegrationSchemes():
        raise ScenarioError(f"simulator.integration_scheme: must be one of {', '.join(GetIntegrationSchemes())}; "
                            f"got {sim.integration_scheme!r}")
    _positive(sim.accuracy, "simulator.accuracy", "-")
    _positive(sim.max_step_size, "simulator.max_step_size", "s")
    if sim.start_time != 0:
        raise ScenarioError(f"simulator.start_time: must be 0 (a scenario's times count from its start); "
                            f"got {sim.start_time!r}")
    _non_negative(sim.target_realtime_rate, "simulator.target_realtime_rate")

    def body_ok(name, path):
        if name not in bodies:
            raise ScenarioError(f"{path}: unknown body {name!r}; bodies of {s.model!r}: {', '.join(bodies)}")

    for i, c in enumerate(s.contacts):
        path = f"contacts[{i}]"
        body_ok(c.body, f"{path}.body")
        if c.frame not in CONTACT_FRAMES:
            raise ScenarioError(f"{path}.frame: must be one of {', '.join(CONTACT_FRAMES)}; got {c.frame!r}")
        if c.profile not in CONTACT_PROFILES:
            raise ScenarioError(f"{path}.profile: must be one of {', '.join(CONTACT_PROFILES)}; got {c.profile!r}")
        for field in ("point", "force", "torque"):
            _vector3(getattr(c, field), f"{path}.{field}")
        if c.start < 0:
            raise ScenarioError(f"{path}.start: {c.start} s is before the start of the run (0 s)")
        if c.end <= c.start:
            raise ScenarioError(f"{path}.end: {c.end} s must be after start ({c.start} s)")
        if c.end > s.duration:
            raise ScenarioError(f"{path}.end: {c.end} s is after the end of the run (duration {s.duration} s)")

    names = set()
    for i, o in enumerate(s.observers):
        path = f"observers[{i}]"
        if not o.name:
            raise ScenarioError(f"{path}.name: every observer needs a name")
        if o.name in names:
            raise ScenarioError(f"{path}.name: {o.name!r} is used twice")
        names.add(o.name)
        if o.kind not in OBSERVER_KINDS:
            raise ScenarioError(f"{path}.kind: must be one of {', '.join(OBSERVER_KINDS)}; got {o.kind!r}")
        try:
            o.gains.validate(f"{path}.gains")
        except ValueError as e:
            raise ScenarioError(str(e)) from None

    estimate_names = set()
    for i, e in enumerate(s.estimates):
        path = f"estimates[{i}]"
        if not e.name:
            raise ScenarioError(f"{path}.name: every estimate needs a name")
        if e.name in estimate_names or e.name in names:
            raise ScenarioError(f"{path}.name: {e.name!r} is used twice")
        estimate_names.add(e.name)
        if e.observer not in names:
            raise ScenarioError(f"{path}.observer: unknown observer {e.observer!r}; observers: "
                                f"{', '.join(sorted(names)) or '(none)'}")
        if e.residuals not in RESIDUAL_SETS:
            raise ScenarioError(f"{path}.residuals: must be one of {', '.join(RESIDUAL_SETS)}; got {e.residuals!r}")
        body_ok(e.body, f"{path}.body")
        _vector3(e.point, f"{path}.point")
        if e.frame not in ESTIMATE_FRAMES:
            raise ScenarioError(f"{path}.frame: must be one of {', '.join(ESTIMATE_FRAMES)}; got {e.frame!r}")
        if not (math.isfinite(e.max_condition) and e.max_condition >= 1):
            raise ScenarioError(f"{path}.max_condition: must be a finite number >= 1, got {e.max_condition!r}")
    _validate_detection(s, names, n)


def _validate_sect7(s: Scenario, n: int) -> None:
    """``dynamics_period``, ``cartesian_impedance`` and ``model_error``."""
    from observers.sampling import check_dynamics_period

    try:
        check_dynamics_period(s.dynamics_period, 1.0 / s.sample_rate if s.sample_rate > 0 else 0.0)
    except ValueError as e:
        raise ScenarioError(f"dynamics_period: {e}") from None
    if s.cartesian_impedance is not None:
        _positive(s.cartesian_impedance.frequency_hz, "cartesian_impedance.frequency_hz", "Hz")
        _positive(s.cartesian_impedance.damping_ratio, "cartesian_impedance.damping_ratio", "-")
        if s.joint_motions:
            raise ScenarioError("cartesian_impedance: holds the initial end-effector position; "
                                "it cannot follow joint_motions (remove one of them)")
    e = s.model_error
    if e is None:
        return
    for name in ("mass_scale", "inertia_scale"):
        values = getattr(e, name)
        if values and len(values) != n:
            raise ScenarioError(f"model_error.{name}: model {s.model!r} has {n} links, got {len(values)} "
                                "values (or leave it empty)")
        for i, v in enumerate(values):
            if not v > 0:
                raise ScenarioError(f"model_error.{name}[{i}]: must be a positive factor, got {v!r}")
    _vector3(e.com_offset, "model_error.com_offset")
    _non_negative(e.joint_torque_error.gravity_fraction, "model_error.joint_torque_error.gravity_fraction")
    _vector3(e.joint_torque_error.gravity, "model_error.joint_torque_error.gravity")


def _check_calibration_window(s: Scenario, d: DetectorConfig, why: str) -> None:
    if not 0 <= d.calibration_start < d.calibration_end <= s.duration:
        raise ScenarioError(f"detector.calibration_end: the window [{d.calibration_start}, {d.calibration_end}) s "
                            f"must lie in the run (0 to {s.duration} s)")
    for i, c in enumerate(s.contacts):
        if c.start < d.calibration_end and c.end > d.calibration_start:
            raise ScenarioError(f"detector.calibration_end: the calibration window overlaps contacts[{i}] "
                                f"({c.start} to {c.end} s); {why}")


def _validate_detection(s: Scenario, observer_names, n: int) -> None:
    d, iso = s.detector, s.isolator
    if iso is not None and d is None:
        raise ScenarioError("isolator: needs a detector (it runs once a contact is detected)")
    if d is None:
        return
    if s.sample_rate <= 0:
        raise ScenarioError("detector: needs a sample rate (sample_rate > 0)")
    if d.observer not in observer_names:
        raise ScenarioError(f"detector.observer: unknown observer {d.observer!r}; observers: "
                            f"{', '.join(sorted(observer_names)) or '(none)'}")
    if d.channels not in ("decoupled", "all"):
        raise ScenarioError(f"detector.channels: must be one of decoupled, all; got {d.channels!r}")
    _positive(d.threshold_multiple, "detector.threshold_multiple", "-")
    _non_negative(d.min_duration, "detector.min_duration")
    if not 0 < d.release_fraction < 1:
        raise ScenarioError(f"detector.release_fraction: must be in (0, 1), got {d.release_fraction}")
    if d.thresholds:
        if len(d.thresholds) != 6 + n:
            raise ScenarioError(f"detector.thresholds: expected {6 + n} values (force, moment, joints), "
                                f"got {len(d.thresholds)}")
        if any(not t > 0 for t in d.thresholds[3 if d.channels == "decoupled" else 0:]):
            raise ScenarioError("detector.thresholds: must be positive on the monitored channels")
    else:
        _check_calibration_window(s, d, "it must be contact-free")
    if iso is not None:
        from observers.contacts.isolation import METHODS

        if iso.method not in METHODS:
            raise ScenarioError(f"isolator.method: must be one of {', '.join(METHODS)}; got {iso.method!r}")
        _non_negative(iso.settling_time_constants, "isolator.settling_time_constants")
        _positive(iso.period, "isolator.period", "s")
        if iso.period < 1.0 / s.sample_rate - 1e-12:
            raise ScenarioError(f"isolator.period: must be at least the sample period {1.0 / s.sample_rate} s, "
                                f"got {iso.period}")
        _non_negative(iso.ambiguity_margin, "isolator.ambiguity_margin")
        if not 0 < iso.fit_quantile < 1:
            raise ScenarioError(f"isolator.fit_quantile: must be in (0, 1), got {iso.fit_quantile}")
        _positive(iso.max_condition, "isolator.max_condition", "-")
        # The isolator measures the residual noise in the detector's calibration window, even with
        # given thresholds.
        _check_calibration_window(s, d, "the isolator needs it contact-free to measure the noise")
