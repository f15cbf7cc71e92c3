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
import typing

from pydrake.systems.analysis import SimulatorConfig

from diagrams.config.data import to_data
from diagrams.logs.config import RecordedLogConfig
from diagrams.systems.sensors import SensorParameters
from observers import ObserverGains

BASE_VELOCITY_SOURCES = ("truth", "kalman", "white_noise")
ATTITUDE_SOURCES = ("truth", "mekf")

PAPER_Q0_DEG = [-3.0, 30.0, 0.0, 130.0, 0.0, -60.0, 0.0]

# The one range of seeds, a scenario's random_seed and a campaign's seed alike: 0 to 2**32 - 1.
# Drake's RandomGenerator (diagram.SetRandomContext) takes a 32-bit seed and silently drops
# the higher bits (2**32 + 5 runs as 5) or fails (from 2**64); a campaign's store keeps seeds
# as SQLite integers (signed 64-bit). Checked at load: diagrams.config.validation, diagrams.campaigns.campaign.
SEED_MAX = 2**32 - 1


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
    # m, in B: the set-point is the initial end-effector position plus this (a push into an
    # object in front of the end effector); zero holds the initial position
    target_offset: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])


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
class BodyModelErrorConfig:
    """One body's inertial error in the observers' model (``ModelErrorConfig.bodies``)."""

    mass_scale: float = 1.0
    inertia_scale: float = 1.0  # rotational inertia about the CM
    com_offset: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, body frame


@dataclasses.dataclass
class ModelErrorConfig:
    """The observers' model differs from the plant (the plant stays exact).

    ``mass_scale`` and ``inertia_scale``: one factor per arm link, in the
    observers' joint order (the child body of each joint; empty: 1);
    ``com_offset`` (m): added to every arm link's CM, in the link frame;
    ``bodies``: errors of bodies by name (any body of the robot, the base and
    welded bodies included), on top of the per-link ones;
    ``joint_torque_error``: unmodelled configuration-dependent joint torques.
    """

    mass_scale: typing.List[float] = dataclasses.field(default_factory=list)
    inertia_scale: typing.List[float] = dataclasses.field(default_factory=list)
    com_offset: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    bodies: typing.Dict[str, BodyModelErrorConfig] = dataclasses.field(default_factory=dict)
    joint_torque_error: JointTorqueErrorConfig = dataclasses.field(default_factory=JointTorqueErrorConfig)

    def changes_inertia(self) -> bool:
        return bool(self.mass_scale or self.inertia_scale or any(self.com_offset) or self.bodies)


@dataclasses.dataclass
class MountConfig:
    """An arm alone on a box-shaped bus (``models.description.Mount``): the bus is the free
    base, ``arm_root`` is welded to it at ``xyz`` (m) and ``rpy_deg`` in the bus frame."""

    arm_root: str = ""
    mass: float = 200.0  # kg
    inertia_diagonal: typing.List[float] = dataclasses.field(default_factory=lambda: [30.0, 30.0, 30.0])  # kg m^2
    size: typing.List[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0, 1.0])  # m
    xyz: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.5])  # m
    rpy_deg: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclasses.dataclass
class RobotConfig:
    """How a model file becomes the free-floating robot (``models.description``); only with
    ``model:`` a URDF/SDF file. Paths are relative to the scenario file."""

    package_paths: typing.Dict[str, str] = dataclasses.field(default_factory=dict)  # package name -> folder
    mount: typing.Optional[MountConfig] = None  # an arm alone goes on a bus
    base_body: str = ""  # or: the model's own free-floating base
    end_effector_frame: str = ""  # what body: ee and the Sect. 7 controllers use (empty: ee, else the last link)
    weld_joints: typing.List[str] = dataclasses.field(default_factory=list)  # locked at their default position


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
    # contacts held at once: 1 answers one contact per detection; 0 the most the rows allow
    # (3 per known contact's force, 5 for the newest, one left over: 3 on the 13 rows of a 7-joint arm, the
    # force rows used only for the third)
    max_contacts: int = 0
    change_false_alarm: float = 1e-4  # per block of a settling time: the change test's false-alarm probability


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


@dataclasses.dataclass
class ContactMaterialConfig:
    """How a body's surface takes contact from Drake's solver (``diagrams.systems.objects``)."""

    stiffness: float = 1.0e5  # N/m, point contact (penalty)
    dissipation: float = 2.0  # s/m, Hunt-Crossley
    friction: float = 0.3  # Coulomb, static = dynamic
    hydroelastic_modulus: float = 1.0e7  # Pa (contact_solver.model: hydroelastic_with_fallback)
    resolution_hint: float = 0.05  # m, the hydroelastic mesh's edge length


@dataclasses.dataclass
class ContactSolverConfig:
    """Contacts that Drake's solver makes between ``objects`` and the robot (and between
    objects); robot-robot pairs are filtered. ``model``: point | hydroelastic_with_fallback."""

    model: str = "point"
    robot: ContactMaterialConfig = dataclasses.field(default_factory=ContactMaterialConfig)
    objects: ContactMaterialConfig = dataclasses.field(default_factory=ContactMaterialConfig)  # unless an object has its own


@dataclasses.dataclass
class ObjectConfig:
    """A rigid object in the scene (``diagrams.systems.objects``): a free-floating target, or
    ``fixed`` in the inertial frame (a fixture). ``size``: box edges (3); sphere radius (1);
    cylinder or capsule radius and length along the object's z (2), m. Mass (kg) or
    ``density`` (kg/m^3, then the mass is the solid shape's); inertia about the CM (kg m^2,
    empty: the solid shape's). Pose and ``velocity`` (``[w; v]``, rad/s and m/s) in W."""

    name: str = ""
    shape: str = "box"
    size: typing.List[float] = dataclasses.field(default_factory=lambda: [0.2, 0.2, 0.2])
    mass: float = 10.0
    density: typing.Optional[float] = None
    inertia_diagonal: typing.List[float] = dataclasses.field(default_factory=list)
    xyz: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    velocity: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0] * 6)
    fixed: bool = False
    contact: typing.Optional[ContactMaterialConfig] = None  # default: contact_solver.objects


def default_simulator_config() -> SimulatorConfig:
    """Drake's ``SimulatorConfig`` with our defaults: RK3 with error control, 1e-6 accuracy,
    10 ms largest step (every run of the paper's figures uses these)."""
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.01, accuracy=1e-6,
                           use_error_control=True)


@dataclasses.dataclass
class Scenario:
    # a shipped model (paper_robot, three_link_robot, lwr_satellite) or a URDF/SDF file,
    # relative to the scenario file (made absolute when the file is loaded)
    model: str = "paper_robot"
    robot: typing.Optional[RobotConfig] = None
    duration: float = 6.0  # s
    random_seed: int = 0  # 0 to SEED_MAX (2**32 - 1); seeds every random source of the run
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
    # Multiplies every sensor noise standard deviation (> 0): the gyro's and accelerometer's
    # white noise, bias random walk and initial bias, and the joint encoders', joint rates',
    # joint torques', camera's and star tracker's sigma (not the rates or correlation times).
    # The filters' noise levels left null follow (they are the sensors'); values set in
    # kalman_filter or attitude_filter, base_velocity_white_noise and fault magnitudes do not.
    sensor_noise_scale: float = 1.0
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
    # Objects that Drake's contact solver makes contacts with (none by default: the contacts
    # are the prescribed ones above, through the applied spatial force port)
    objects: typing.List[ObjectConfig] = dataclasses.field(default_factory=list)
    contact_solver: ContactSolverConfig = dataclasses.field(default_factory=ContactSolverConfig)
    observers: typing.List[ObserverConfig] = dataclasses.field(default_factory=list)
    estimates: typing.List[EstimateConfig] = dataclasses.field(default_factory=list)
    detector: typing.Optional[DetectorConfig] = None
    isolator: typing.Optional[IsolatorConfig] = None
    faults: typing.List[FaultConfig] = dataclasses.field(default_factory=list)
    recorded_log: typing.Optional[RecordedLogConfig] = None  # a log's MCAP topics and messy-log limits (diagrams.logs.config)

    def __eq__(self, other) -> bool:  # by value: Drake's SimulatorConfig alone compares by identity
        return isinstance(other, Scenario) and to_data(self) == to_data(other)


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
