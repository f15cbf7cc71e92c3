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

from pydrake.common.yaml import yaml_load_data, yaml_load_typed

from observers import OBSERVER_KINDS, ObserverGains
from observers.wrench_estimator import RESIDUAL_SETS

PAPER_Q0_DEG = [-3.0, 30.0, 0.0, 130.0, 0.0, -60.0, 0.0]


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the field."""


@dataclasses.dataclass
class ContactConfig:
    body: str = "link7"
    point: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    force: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    torque: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    start: float = 0.0  # s
    end: float = 0.0  # s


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


@dataclasses.dataclass
class JointControlConfig:
    """Joint PD: every joint at ``frequency_hz`` with ``damping_ratio``."""

    frequency_hz: float = 1.5
    damping_ratio: float = 1.0


@dataclasses.dataclass
class BaseControlConfig:
    """``mode: attitude_pd`` holds the initial attitude; ``none`` leaves the base free."""

    mode: str = "attitude_pd"
    frequency_hz: float = 0.5
    damping_ratio: float = 1.0


@dataclasses.dataclass
class IntegratorConfig:
    """Passed to Drake's ``SimulatorConfig``."""

    scheme: str = "runge_kutta3"
    accuracy: float = 1e-6
    max_step: float = 0.01  # s


@dataclasses.dataclass
class Scenario:
    model: str = "paper_robot"
    duration: float = 6.0  # s
    random_seed: int = 0
    sample_rate: float = 200.0  # Hz of the measurement holds; 0 = continuous
    log_period: float = 0.005  # s
    initial_joint_positions_deg: typing.List[float] = dataclasses.field(
        default_factory=lambda: list(PAPER_Q0_DEG))
    initial_joint_velocities_deg: typing.List[float] = dataclasses.field(default_factory=list)
    joint_targets_deg: typing.List[float] = dataclasses.field(default_factory=list)  # [] = hold initial
    initial_base_angular_velocity: typing.List[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0])  # rad/s, in B
    initial_base_linear_velocity: typing.List[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0])  # m/s, in B
    joint_control: JointControlConfig = dataclasses.field(default_factory=JointControlConfig)
    base_control: BaseControlConfig = dataclasses.field(default_factory=BaseControlConfig)
    integrator: IntegratorConfig = dataclasses.field(default_factory=IntegratorConfig)
    contacts: typing.List[ContactConfig] = dataclasses.field(default_factory=list)
    observers: typing.List[ObserverConfig] = dataclasses.field(default_factory=list)
    estimates: typing.List[EstimateConfig] = dataclasses.field(default_factory=list)


# -- structural check of raw YAML against the dataclasses ---------------------

def _type_name(t) -> str:
    if t is float:
        return "a number"
    if t is int:
        return "an integer"
    if t is str:
        return "a string"
    if t is bool:
        return "a boolean"
    if typing.get_origin(t) in (list, typing.List):
        return f"a list of {_type_name(typing.get_args(t)[0]).split(' ', 1)[1]}s"
    return "a mapping"


def _check(value, t, path: str) -> None:
    if dataclasses.is_dataclass(t):
        if not isinstance(value, dict):
            raise ScenarioError(f"{path or 'scenario'}: expected a mapping with fields "
                                f"{[f.name for f in dataclasses.fields(t)]}, got {value!r}")
        hints = typing.get_type_hints(t)
        for key, item in value.items():
            if key not in hints:
                raise ScenarioError(
                    f"{path + '.' if path else ''}{key}: unknown field; allowed fields: "
                    f"{', '.join(f.name for f in dataclasses.fields(t))}")
            _check(item, hints[key], f"{path + '.' if path else ''}{key}")
    elif typing.get_origin(t) in (list, typing.List):
        if not isinstance(value, list):
            raise ScenarioError(f"{path}: expected {_type_name(t)}, got {value!r}")
        (inner,) = typing.get_args(t)
        for i, item in enumerate(value):
            _check(item, inner, f"{path}[{i}]")
    elif t is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{path}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{path}: must be finite, got {value!r}")
    elif t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{path}: expected an integer, got {value!r}")
    elif t is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{path}: expected true or false, got {value!r}")
    elif t is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{path}: expected a string, got {value!r}")
    else:  # pragma: no cover - a schema type this checker does not know
        raise TypeError(f"unsupported schema type {t!r} at {path}")


def load_scenario(filename: str | Path | None = None, *, data: str | None = None) -> Scenario:
    """Load and validate a scenario from a YAML file (or a YAML string)."""
    if (filename is None) == (data is None):
        raise TypeError("give exactly one of filename or data")
    where = str(filename) if filename is not None else "<string>"
    if filename is not None:
        try:
            data = Path(filename).read_text()
        except OSError as e:
            raise ScenarioError(f"{where}: cannot read the scenario file: {e.strerror}") from None
    try:
        raw = yaml_load_data(data)
    except Exception as e:  # a YAML syntax error
        raise ScenarioError(f"{where}: not valid YAML: {e}") from None
    if raw is None:
        raw = {}
    _check(raw, Scenario, "")
    scenario = yaml_load_typed(schema=Scenario, data=data)
    validate_scenario(scenario)
    return scenario


# -- semantic check ---------------------------------------------------------------

def _vector3(value, path: str) -> None:
    if len(value) != 3:
        raise ScenarioError(f"{path}: expected 3 numbers, got {len(value)}")


def _positive(value, path: str, unit: str) -> None:
    if not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{path}: must be a positive number ({unit}), got {value!r}")


def validate_scenario(s: Scenario) -> None:
    """Check a scenario against the model and itself; raise ``ScenarioError``."""
    from diagrams.robot import robot_summary  # the model is needed for names and sizes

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
    _positive(s.joint_control.frequency_hz, "joint_control.frequency_hz", "Hz")
    _positive(s.joint_control.damping_ratio, "joint_control.damping_ratio", "-")
    if s.base_control.mode not in ("attitude_pd", "none"):
        raise ScenarioError(f"base_control.mode: must be one of attitude_pd, none; got {s.base_control.mode!r}")
    _positive(s.base_control.frequency_hz, "base_control.frequency_hz", "Hz")
    _positive(s.base_control.damping_ratio, "base_control.damping_ratio", "-")
    schemes = ("runge_kutta2", "runge_kutta3", "runge_kutta5", "bogacki_shampine3",
               "radau3", "implicit_euler")
    if s.integrator.scheme not in schemes:
        raise ScenarioError(f"integrator.scheme: must be one of {', '.join(schemes)}; got {s.integrator.scheme!r}")
    _positive(s.integrator.accuracy, "integrator.accuracy", "-")
    _positive(s.integrator.max_step, "integrator.max_step", "s")

    def body_ok(name, path):
        if name not in bodies:
            raise ScenarioError(f"{path}: unknown body {name!r}; bodies of {s.model!r}: {', '.join(bodies)}")

    for i, c in enumerate(s.contacts):
        path = f"contacts[{i}]"
        body_ok(c.body, f"{path}.body")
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
