"""The observers, wrench estimators, contact detector and isolator, each wired from its own
config (the scenario's ``observers[i]``, ``estimates[i]``, ``detector``, ``isolator``).

They all see the robot through one ``ObserverModel``: the plant, handles and
dynamics the observers believe in, which is a perturbed copy of the true
robot under a scenario's ``model_error`` (mass, inertia, CM) and the true
one otherwise. Timing is the scenario's ``sample_period`` (s; 0 for
continuous) and ``dynamics_period`` (s; the configuration-dependent matrices
are evaluated at joint angles latched this often, 0 = every sample).
"""

from __future__ import annotations

import dataclasses

from pydrake.systems.framework import DiagramBuilder

from observers import OBSERVER_KINDS, FreeFloatingDynamics
from observers.contacts.detector import ContactDetector
from observers.contacts.isolation import ContactLocator
from observers.contacts.isolator import ContactIsolator
from observers.momentum.wrench_estimator import WrenchEstimator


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
        max_contacts=_max_contacts(config, locator)))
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
