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

``Scenario`` embeds the config dataclasses of the subsystems, each defined
next to the function that applies it and checking itself there
(``check(path, ...)``): ``diagrams.systems.sensors`` (``SensorParameters``),
``measurement_chain`` (filters, faults), ``control`` (joint and base control,
joint motions, Cartesian impedance), ``contact_forces`` (prescribed
contacts), ``objects`` (solver contacts), ``robot`` (model file, model
error), ``observer_stack`` (observers, estimates, detector, isolator).
``diagrams.config.resolve.resolve_scenario`` checks a scenario once and
resolves it into what the builders read.
"""


import dataclasses
import typing

from pydrake.systems.analysis import SimulatorConfig

from diagrams.config.data import to_data
from diagrams.logs.config import RecordedLogConfig
from diagrams.systems.checks import ScenarioError
from diagrams.systems.contact_forces import CONTACT_FRAMES, CONTACT_PROFILES, ContactConfig
from diagrams.systems.control import (
    BaseControlConfig,
    CartesianImpedanceConfig,
    JointControlConfig,
    JointMotionConfig,
)
from diagrams.systems.measurement_chain import (
    ATTITUDE_SOURCES,
    BASE_VELOCITY_SOURCES,
    FAULT_KINDS,
    SENSOR_NAMES,
    AttitudeFilterConfig,
    FaultConfig,
    KalmanFilterConfig,
)
from diagrams.systems.objects import ContactMaterialConfig, ContactSolverConfig, ObjectConfig
from diagrams.systems.observer_stack import (
    ESTIMATE_FRAMES,
    ContactForcesConfig,
    DetectorConfig,
    EstimateConfig,
    IsolatorConfig,
    KnownPointConfig,
    ObserverConfig,
)
from diagrams.systems.robot import (
    BodyModelErrorConfig,
    JointTorqueErrorConfig,
    ModelErrorConfig,
    MountConfig,
    RobotConfig,
)
from diagrams.systems.sensors import SensorParameters

PAPER_Q0_DEG = [-3.0, 30.0, 0.0, 130.0, 0.0, -60.0, 0.0]

# The one range of seeds, a scenario's random_seed and a campaign's seed alike: 0 to 2**32 - 1.
# Drake's RandomGenerator (diagram.SetRandomContext) takes a 32-bit seed and silently drops
# the higher bits (2**32 + 5 runs as 5) or fails (from 2**64); a campaign's store keeps seeds
# as SQLite integers (signed 64-bit). Checked at load: diagrams.config.validation, diagrams.campaigns.campaign.
SEED_MAX = 2**32 - 1

# The config dataclasses of the subsystems, imported from the modules that apply them (each
# one class, also reachable from here as before).
__all__ = [
    "ATTITUDE_SOURCES", "BASE_VELOCITY_SOURCES", "CONTACT_FRAMES", "CONTACT_PROFILES", "ESTIMATE_FRAMES",
    "FAULT_KINDS", "PAPER_Q0_DEG", "SEED_MAX", "SENSOR_NAMES", "AttitudeFilterConfig", "BaseControlConfig",
    "BodyModelErrorConfig", "CartesianImpedanceConfig", "ContactConfig", "ContactForcesConfig", "ContactMaterialConfig",
    "ContactSolverConfig", "DetectorConfig", "EstimateConfig", "FaultConfig", "IsolatorConfig",
    "JointControlConfig", "JointMotionConfig", "JointTorqueErrorConfig", "KalmanFilterConfig", "KnownPointConfig",
    "ModelErrorConfig", "MountConfig", "ObjectConfig", "ObserverConfig", "RobotConfig", "Scenario",
    "ScenarioError", "SensorParameters", "default_simulator_config", "with_contacts_moved",
]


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
    # Forces at several points known in advance, from one observer (ContactForcesEstimator)
    contact_forces: typing.List[ContactForcesConfig] = dataclasses.field(default_factory=list)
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
