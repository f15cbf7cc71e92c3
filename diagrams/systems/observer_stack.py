"""The observers, wrench estimators, contact detector and isolator, each wired from its own
config (the scenario's ``observers[i]``, ``estimates[i]``, ``contact_forces[i]``, ``detector``,
``isolator``).

They all see the robot through one ``ObserverModel``: the plant, handles and
dynamics the observers believe in, which is a perturbed copy of the true
robot under a scenario's ``model_error`` (mass, inertia, CM) and the true
one otherwise. Timing is the scenario's ``sample_period`` (s; 0 for
continuous) and ``dynamics_period`` (s; the configuration-dependent matrices
are evaluated at joint angles latched this often, 0 = every sample).
"""

import dataclasses
import math
import typing

from pydrake.systems.framework import DiagramBuilder

from diagrams.systems.checks import ScenarioError, known_body, non_negative, one_of, positive, vector3
from observers import OBSERVER_KINDS, FreeFloatingDynamics, ObserverGains
from observers.contacts.detector import ContactDetector
from observers.contacts.isolation import METHODS, ContactLocator, fit_rows
from observers.contacts.isolator import ContactIsolator
from observers.momentum.contact_forces_estimator import ContactForcesEstimator
from observers.momentum.wrench_estimator import RESIDUAL_SETS, WrenchEstimator

ESTIMATE_FRAMES = ("world", "base", "end_effector")
DETECTOR_CHANNELS = ("decoupled", "all")


@dataclasses.dataclass
class ObserverConfig:
    """A momentum observer (``observers[i]``)."""

    name: str = ""
    kind: str = "centroid_joints"  # base_joints | centroid_joints
    gains: ObserverGains = dataclasses.field(default_factory=ObserverGains)

    def check(self, path: str) -> None:
        if not self.name:
            raise ScenarioError(f"{path}.name: every observer needs a name")
        one_of(self.kind, OBSERVER_KINDS, f"{path}.kind")
        try:
            self.gains.validate(f"{path}.gains")
        except ValueError as e:
            raise ScenarioError(str(e)) from None


@dataclasses.dataclass
class EstimateConfig:
    """A wrench estimate from one observer's residuals (``estimates[i]``)."""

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

    def check(self, path: str, observer_names, num_joints: int, bodies, label: str) -> None:
        if self.observer not in observer_names:
            raise ScenarioError(f"{path}.observer: unknown observer {self.observer!r}; observers: "
                                f"{', '.join(sorted(observer_names)) or '(none)'}")
        one_of(self.residuals, RESIDUAL_SETS, f"{path}.residuals")
        n = num_joints
        rows, unknowns = (6 + n if self.residuals == "all" else 3 + n), (3 if self.force_only else 6)
        if rows < unknowns:  # rank-deficient at every configuration: never a valid estimate
            raise ScenarioError(f"{path}.residuals: the {rows} {self.residuals} rows of a {n}-joint robot cannot "
                                f"determine {unknowns} unknowns; use residuals: all, or force_only: true")
        known_body(self.body, bodies, label, f"{path}.body")
        vector3(self.point, f"{path}.point")
        one_of(self.frame, ESTIMATE_FRAMES, f"{path}.frame")
        if not (math.isfinite(self.max_condition) and self.max_condition >= 1):
            raise ScenarioError(f"{path}.max_condition: must be a finite number >= 1, got {self.max_condition!r}")


@dataclasses.dataclass
class KnownPointConfig:
    """A contact point known in advance (a finger of a grasp, a docking probe, a bumper)."""

    body: str = "link7"
    point: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, body frame


@dataclasses.dataclass
class ContactForcesConfig:
    """The forces at several known points from one observer's residuals (``contact_forces[i]``:
    ``observers.momentum.ContactForcesEstimator``, eq. 3 / 22 with the points' maps stacked).

    Logged as ``<name>`` (3 per point, N, in W, point by point), ``<name>_valid`` and
    ``<name>_condition_number``."""

    name: str = ""
    observer: str = ""  # name of an observer of this scenario
    residuals: str = "decoupled"  # all | decoupled
    contacts: typing.List[KnownPointConfig] = dataclasses.field(default_factory=list)
    max_condition: float = 1000.0  # above it the estimate is flagged not valid

    def check(self, path: str, observer_names, num_joints: int, bodies, label: str) -> None:
        if self.observer not in observer_names:
            raise ScenarioError(f"{path}.observer: unknown observer {self.observer!r}; observers: "
                                f"{', '.join(sorted(observer_names)) or '(none)'}")
        one_of(self.residuals, RESIDUAL_SETS, f"{path}.residuals")
        rows = 6 + num_joints if self.residuals == "all" else 3 + num_joints
        if not 1 <= len(self.contacts) <= rows // 3:
            raise ScenarioError(f"{path}.contacts: between 1 and {rows // 3} points (3 force unknowns each on "
                                f"the {rows} {self.residuals} rows), got {len(self.contacts)}")
        for j, c in enumerate(self.contacts):
            known_body(c.body, bodies, label, f"{path}.contacts[{j}].body")
            vector3(c.point, f"{path}.contacts[{j}].point")
        if not (math.isfinite(self.max_condition) and self.max_condition >= 1):
            raise ScenarioError(f"{path}.max_condition: must be a finite number >= 1, got {self.max_condition!r}")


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

    def check(self, path: str, observer_names, num_joints: int, sample_rate: float, duration: float,
              contacts) -> None:
        """``contacts``: the scenario's prescribed ones, which the calibration window must not overlap."""
        if sample_rate <= 0:
            raise ScenarioError(f"{path}: needs a sample rate (sample_rate > 0)")
        if self.observer not in observer_names:
            raise ScenarioError(f"{path}.observer: unknown observer {self.observer!r}; observers: "
                                f"{', '.join(sorted(observer_names)) or '(none)'}")
        one_of(self.channels, DETECTOR_CHANNELS, f"{path}.channels")
        positive(self.threshold_multiple, f"{path}.threshold_multiple", "-")
        non_negative(self.min_duration, f"{path}.min_duration")
        if not 0 < self.release_fraction < 1:
            raise ScenarioError(f"{path}.release_fraction: must be in (0, 1), got {self.release_fraction}")
        n = num_joints
        if self.thresholds:
            if len(self.thresholds) != 6 + n:
                raise ScenarioError(f"{path}.thresholds: expected {6 + n} values (force, moment, joints), "
                                    f"got {len(self.thresholds)}")
            if any(not t > 0 for t in self.thresholds[3 if self.channels == "decoupled" else 0:]):
                raise ScenarioError(f"{path}.thresholds: must be positive on the monitored channels")
        else:
            self.check_calibration_window(path, duration, contacts, "it must be contact-free")

    def check_calibration_window(self, path: str, duration: float, contacts, why: str) -> None:
        if not 0 <= self.calibration_start < self.calibration_end <= duration:
            raise ScenarioError(f"{path}.calibration_end: the window [{self.calibration_start}, "
                                f"{self.calibration_end}) s must lie in the run (0 to {duration} s)")
        for i, c in enumerate(contacts):
            if c.start < self.calibration_end and c.end > self.calibration_start:
                raise ScenarioError(f"{path}.calibration_end: the calibration window overlaps contacts[{i}] "
                                    f"({c.start} to {c.end} s); {why}")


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
    # per block of a settling time: the change test's false-alarm probability with the noise covariance known
    # (a 1.5 s calibration estimates it: measured on a held push, 1e-4 is about 2e-3 a block)
    change_false_alarm: float = 1e-4

    def check(self, path: str, num_joints: int, sample_rate: float) -> None:
        n = num_joints
        one_of(self.method, METHODS, f"{path}.method")
        if self.method == "decoupled" and fit_rows(n) != "decoupled":
            raise ScenarioError(f"{path}.method: 'decoupled' (Sect. 5.2) needs 3 joints or more (its 3 + n rows "
                                f"must exceed a contact's 5 unknowns); this robot has {n}: use surface_fit or "
                                f"all_residuals, which fit all {6 + n} rows")
        non_negative(self.settling_time_constants, f"{path}.settling_time_constants")
        positive(self.period, f"{path}.period", "s")
        if self.period < 1.0 / sample_rate - 1e-12:
            raise ScenarioError(f"{path}.period: must be at least the sample period {1.0 / sample_rate} s, "
                                f"got {self.period}")
        non_negative(self.ambiguity_margin, f"{path}.ambiguity_margin")
        if not 0 < self.fit_quantile < 1:
            raise ScenarioError(f"{path}.fit_quantile: must be in (0, 1), got {self.fit_quantile}")
        positive(self.max_condition, f"{path}.max_condition", "-")
        if isinstance(self.max_contacts, bool) or not isinstance(self.max_contacts, int) or self.max_contacts < 0:
            raise ScenarioError(f"{path}.max_contacts: must be an integer >= 0 (0: as many as the residual rows "
                                f"allow), got {self.max_contacts!r}")
        most = max(0, (6 + n - 6) // 3) + 1  # 3 rows per known contact's force, 5 for the newest, 1 to spare
        if self.max_contacts > most:
            raise ScenarioError(f"{path}.max_contacts: at most {most} on the {6 + n} residual rows of a "
                                f"{n}-joint robot (0: as many as they allow), got {self.max_contacts}")
        if self.max_contacts > 1 and self.method != "surface_fit":
            raise ScenarioError(f"{path}.max_contacts: several contacts need method surface_fit, "
                                f"got method {self.method!r}")
        if not 0 < self.change_false_alarm < 1:
            raise ScenarioError(f"{path}.change_false_alarm: must be in (0, 1), got {self.change_false_alarm}")


def check_observer_stack(observers, estimates, detector: DetectorConfig | None, isolator: IsolatorConfig | None,
                         *, num_joints: int, bodies, label: str, sample_rate: float, duration: float,
                         contacts, contact_forces=()) -> None:
    """The scenario's ``observers``, ``estimates``, ``contact_forces``, ``detector`` and
    ``isolator``: each node's own check, and the names that tie them (unique, and every
    reference to an observer known)."""
    names = set()
    for i, o in enumerate(observers):
        o.check(f"observers[{i}]")
        if o.name in names:
            raise ScenarioError(f"observers[{i}].name: {o.name!r} is used twice")
        names.add(o.name)
    estimate_names = set()  # the estimates' and the known-point forces' (one log name each)
    for key, nodes in (("estimates", estimates), ("contact_forces", contact_forces)):
        for i, e in enumerate(nodes):
            path = f"{key}[{i}]"
            if not e.name:
                raise ScenarioError(f"{path}.name: every estimate needs a name")
            if e.name in estimate_names or e.name in names:
                raise ScenarioError(f"{path}.name: {e.name!r} is used twice")
            estimate_names.add(e.name)
            e.check(path, names, num_joints, bodies, label)
    if isolator is not None and detector is None:
        raise ScenarioError("isolator: needs a detector (it runs once a contact is detected)")
    if detector is None:
        return
    detector.check("detector", names, num_joints, sample_rate, duration, contacts)
    if isolator is not None:
        isolator.check("isolator", num_joints, sample_rate)
        # The isolator measures the residual noise in the detector's calibration window, even with
        # given thresholds.
        detector.check_calibration_window("detector", duration, contacts,
                                          "the isolator needs it contact-free to measure the noise")


@dataclasses.dataclass
class ObserverModel:
    """The robot as the observers model it: a plant, its ``RobotHandles`` and dynamics."""

    plant: object
    robot: object
    dynamics: FreeFloatingDynamics


@dataclasses.dataclass
class Sampling:
    sample_period: float  # s; 0 = continuous
    dynamics_period: float = 0.0  # s; 0 = every sample


def apply_observer_config(config, builder: DiagramBuilder, model: ObserverModel, sampling: Sampling,
                          measurements):
    """A momentum observer (``config.kind``: base_joints, eq. 5 | centroid_joints, eq. 20) named
    ``config.name`` with ``config.gains``, on ``measurements``."""
    observer = builder.AddSystem(OBSERVER_KINDS[config.kind](
        model.plant, model.robot, config.gains, sample_period=sampling.sample_period, dynamics=model.dynamics,
        dynamics_period=sampling.dynamics_period))
    observer.set_name(config.name)
    measurements.connect_observer(builder, observer)
    return observer


def apply_estimate_config(config, builder: DiagramBuilder, model: ObserverModel, sampling: Sampling,
                          measurements, observer, coordinates: str) -> WrenchEstimator:
    """The wrench at ``config.point`` of ``config.body`` (eqs. 3, 24, 25) from ``observer``'s
    residuals (``coordinates``: that observer's kind)."""
    estimator = builder.AddSystem(WrenchEstimator(
        model.plant, model.plant.GetBodyByName(config.body, model.robot.instance), config.point,
        coordinates=coordinates, residuals=config.residuals, force_only=config.force_only,
        dynamics=model.dynamics, sample_period=sampling.sample_period,
        frame=model.robot.ee_frame if config.frame == "end_effector" else None,
        dynamics_period=sampling.dynamics_period, max_condition=config.max_condition))
    estimator.set_name(config.name)
    measurements.connect_estimator(builder, estimator, observer)
    return estimator


def apply_contact_forces_config(config: ContactForcesConfig, builder: DiagramBuilder, model: ObserverModel,
                                measurements, observer, coordinates: str) -> ContactForcesEstimator:
    """The forces at ``config.contacts`` from ``observer``'s residuals (``coordinates``: that
    observer's kind), with the points' maps stacked. It computes once per change of its inputs,
    which sampled measurements change once per sample."""
    estimator = builder.AddSystem(ContactForcesEstimator(
        model.plant, model.robot, [(c.body, c.point) for c in config.contacts], coordinates=coordinates,
        residuals=config.residuals, dynamics=model.dynamics, max_condition=config.max_condition))
    estimator.set_name(config.name)
    measurements.connect_estimator(builder, estimator, observer)
    return estimator


def apply_detector_config(config, builder: DiagramBuilder, num_joints: int, sampling: Sampling,
                          observer) -> ContactDetector:
    """Thresholds on ``observer``'s residuals, calibrated on ``config``'s contact-free window."""
    detector = builder.AddSystem(ContactDetector(
        num_joints, sampling.sample_period, config.channels, thresholds=config.thresholds or None,
        threshold_multiple=config.threshold_multiple,
        calibration_window=(config.calibration_start, config.calibration_end), min_duration=config.min_duration,
        release_fraction=config.release_fraction))
    builder.Connect(observer.residuals_port, detector.residuals_port)
    return detector


def apply_isolator_config(config, builder: DiagramBuilder, plant, scene_graph, model: ObserverModel,
                          sampling: Sampling, measurements, observer, coordinates: str,
                          calibration_window: tuple, detector) -> ContactIsolator:
    """Isolation (Sect. 5) of the contacts ``detector`` flags, on ``observer``'s residuals.

    The collision geometry is the robot's (``plant``, ``scene_graph``: a plant that has it,
    ``shared_orbital_plant``; the simulated plant keeps it only with objects); the
    residuals are the observer's, so the locator uses the observer's model.
    The settling time and noise bandwidth follow the observer's slowest gain.
    """
    locator = ContactLocator(plant, scene_graph, model.robot, coordinates=coordinates, dynamics=model.dynamics,
                             ambiguity_margin=config.ambiguity_margin, fit_quantile=config.fit_quantile,
                             max_condition=config.max_condition)
    gains = observer.gains
    slowest = 1.0 / min(gains.moment, gains.joints, gains.force)
    isolator = builder.AddSystem(ContactIsolator(
        locator, sampling.sample_period, gains.joints, calibration_window, config.method,
        settling_time=config.settling_time_constants * slowest, period=config.period,
        noise_bandwidth=3 * slowest, change_false_alarm=config.change_false_alarm,
        max_contacts=_max_contacts(config, locator), residual_gains=gains.diagonal(model.dynamics.n)))
    builder.Connect(observer.residuals_port, isolator.residuals_port)
    builder.Connect(measurements.joint_positions, isolator.joint_positions_port)
    builder.Connect(measurements.base_attitude, isolator.base_attitude_port)
    builder.Connect(measurements.base_position, isolator.base_position_port)
    builder.Connect(detector.contact_port, isolator.contact_port)
    builder.Connect(detector.detection_time_port, isolator.detection_time_port)
    return isolator


def _max_contacts(config, locator) -> int:
    """The isolator's contact list: ``config.max_contacts`` (0: as many as the rows allow; only
    ``surface_fit`` can hold known contacts). A request beyond the rows is refused by the block."""
    if config.method != "surface_fit":
        return 1
    return config.max_contacts or locator.max_known_contacts("all") + 1
