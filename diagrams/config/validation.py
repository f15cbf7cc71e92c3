"""The ``Scenario``'s own check: its top-level fields (ranges, units, sizes against the model)
and the checks that span nodes (the initial scene, the log's size, the joint limits). Every
config node checks its own fields where it is defined (``check(path, ...)`` in
``diagrams.systems``); ``check_scenario`` calls them with the values they need from elsewhere.
Every message starts with the path of the field (``contacts[0].end: ...``).

``diagrams.config.resolve.resolve_scenario`` runs the check once per scenario, on the robot,
sensors and filter parameters it resolves; ``validate_scenario`` checks a scenario by itself."""

from __future__ import annotations

import math

from pydrake.systems.analysis import GetIntegrationSchemes

from diagrams.config.scenario import SEED_MAX, Scenario
from diagrams.systems.checks import ScenarioError, non_negative, one_of, positive, vector3
from diagrams.systems.measurement_chain import ATTITUDE_SOURCES, BASE_VELOCITY_SOURCES
from diagrams.systems.objects import check_objects
from diagrams.systems.observer_stack import check_observer_stack
from diagrams.systems.robot import robot_description
from diagrams.systems.sensors import SENSOR_PRESETS, SensorParameters, scenario_sensors


def validate_scenario(s: Scenario) -> None:
    """Check a scenario against the model and itself; raise ``ScenarioError``."""
    sensors = scenario_sensors(s.sensors, s.sensor_parameters, s.sensor_noise_scale)
    check_scenario(s, robot=robot_description(s.model, s.robot), sensors=sensors,
                   kalman_filter=s.kalman_filter.parameters(sensors) if s.base_velocity == "kalman" else None,
                   attitude_filter=s.attitude_filter.parameters(sensors) if s.attitude == "mekf" else None)


def _check_measurements(s: Scenario, sensors: SensorParameters, kalman_filter, attitude_filter) -> None:
    # first: every sigma below is the scaled one, and a bad scale must be named as itself
    if not (math.isfinite(s.sensor_noise_scale) and s.sensor_noise_scale > 0):
        raise ScenarioError(f"sensor_noise_scale: must be a positive number (a factor on every sensor noise "
                            f"standard deviation; sensors: ideal for none), got {s.sensor_noise_scale!r}")
    sensors.check("sensor_parameters", s.sample_rate)
    one_of(s.base_velocity, BASE_VELOCITY_SOURCES, "base_velocity")
    one_of(s.attitude, ATTITUDE_SOURCES, "attitude")
    non_negative(s.base_velocity_white_noise, "base_velocity_white_noise")
    if s.sample_rate == 0:
        noisy = sensors != SENSOR_PRESETS["ideal"]()
        if noisy or s.base_velocity != "truth" or s.attitude != "truth" or s.joint_motions:
            raise ScenarioError("sample_rate: 0 (continuous) needs sensors: ideal, base_velocity: truth, "
                                "attitude: truth and no joint_motions; set a sample rate")
    h = 1.0 / s.sample_rate if s.sample_rate > 0 else 0.0
    if kalman_filter is not None:
        s.kalman_filter.check("kalman_filter", kalman_filter, h, 1.0 / sensors.camera.rate)
    if attitude_filter is not None:
        s.attitude_filter.check("attitude_filter", attitude_filter, h, 1.0 / sensors.star_tracker.rate)


def check_scenario(s: Scenario, *, robot, sensors: SensorParameters, kalman_filter=None,
                   attitude_filter=None) -> None:
    """Check ``s`` with what is resolved from it: ``robot`` (its ``RobotDescription``),
    ``sensors`` (the preset, overrides and noise scale) and the filters' parameters (``None``
    for a filter the scenario does not use); raise ``ScenarioError``."""
    from diagrams.systems.robot import robot_summary  # the model is needed for names and sizes
    from models.description import ModelError

    try:
        summary = robot_summary(robot)
    except ModelError as e:  # its message starts with the key at fault
        raise ScenarioError(str(e)) from None
    except ValueError as e:
        raise ScenarioError(f"model: {e}") from None
    n, bodies = summary.num_joints, summary.body_names
    label = summary.label

    positive(s.duration, "duration", "s")
    if s.sample_rate < 0 or not math.isfinite(s.sample_rate):
        raise ScenarioError(f"sample_rate: must be >= 0 Hz (0 = continuous), got {s.sample_rate!r}")
    positive(s.log_period, "log_period", "s")
    if not 0 <= s.random_seed <= SEED_MAX:  # beyond, Drake would drop the high bits (or fail)
        raise ScenarioError(f"random_seed: must be an integer from 0 to {SEED_MAX} (2**32 - 1), got {s.random_seed}")
    if len(s.initial_joint_positions_deg) != n:
        raise ScenarioError(f"initial_joint_positions_deg: model {label!r} has {n} joints, "
                            f"got {len(s.initial_joint_positions_deg)} values")
    _check_inertia(s, robot)
    for name in ("initial_joint_velocities_deg", "joint_targets_deg"):
        value = getattr(s, name)
        if value and len(value) != n:
            raise ScenarioError(f"{name}: model {label!r} has {n} joints, got {len(value)} "
                                "values (or leave it empty)")
    vector3(s.initial_base_angular_velocity, "initial_base_angular_velocity")
    vector3(s.initial_base_linear_velocity, "initial_base_linear_velocity")
    for i, m in enumerate(s.joint_motions):
        m.check(f"joint_motions[{i}]", n)
    _check_measurements(s, sensors, kalman_filter, attitude_filter)
    for i, f in enumerate(s.faults):
        f.check(f"faults[{i}]", s.duration, s.sample_rate, n)
    _check_sect7(s, n, bodies, label)
    check_objects(s.objects, s.contact_solver, bodies)
    _validate_log_size(s, n)
    s.joint_control.check("joint_control")
    s.base_control.check("base_control")
    sim = s.simulator
    one_of(sim.integration_scheme, GetIntegrationSchemes(), "simulator.integration_scheme")
    positive(sim.accuracy, "simulator.accuracy", "-")
    positive(sim.max_step_size, "simulator.max_step_size", "s")
    if sim.start_time != 0:
        raise ScenarioError(f"simulator.start_time: must be 0 (a scenario's times count from its start); "
                            f"got {sim.start_time!r}")
    non_negative(sim.target_realtime_rate, "simulator.target_realtime_rate")
    _check_initial_scene(s, robot)  # needs the objects' fields and the simulator's step checked
    for i, c in enumerate(s.contacts):
        c.check(f"contacts[{i}]", bodies, label, s.duration)
    check_observer_stack(s.observers, s.estimates, s.detector, s.isolator, num_joints=n, bodies=bodies,
                         label=label, sample_rate=s.sample_rate, duration=s.duration, contacts=s.contacts,
                         contact_forces=s.contact_forces)
    from diagrams.config.motion_checks import check_joint_limits  # after every joint count and index is checked

    check_joint_limits(s, robot)


def _check_sect7(s: Scenario, n: int, bodies, label: str) -> None:
    """``dynamics_period``, ``cartesian_impedance`` and ``model_error``."""
    from observers.sampling import check_dynamics_period

    try:
        check_dynamics_period(s.dynamics_period, 1.0 / s.sample_rate if s.sample_rate > 0 else 0.0)
    except ValueError as e:
        raise ScenarioError(f"dynamics_period: {e}") from None
    if s.cartesian_impedance is not None:
        s.cartesian_impedance.check("cartesian_impedance", s.joint_motions)
    if s.model_error is not None:
        s.model_error.check("model_error", n, bodies, label)


def _check_inertia(s: Scenario, robot_model) -> None:
    """The mass matrix at the initial angles (``check_joints_can_move``): a joint with nothing
    to move fails Drake's forward dynamics at the first step."""
    import numpy as np

    from diagrams.systems.robot import check_joints_can_move, shared_orbital_plant
    from models.description import ModelError

    plant, _, robot = shared_orbital_plant(robot_model)
    try:
        check_joints_can_move(plant, robot, np.radians(s.initial_joint_positions_deg))
    except ModelError as e:
        raise ScenarioError(str(e)) from None


def logged_channels(s: Scenario, n: int) -> int:
    """At least how many numbers a run logs per sample (``diagrams.build.add_scenario``): the
    true wrench, the robot's state, the joint torques and base moment, every observer's
    residuals and every estimate's rows, the solver's truth with objects (sensors, filters,
    detector; the filters and the isolator add more: 128 logged for smoke.yaml's 100, 593 for
    paper_fig5.yaml's 106)."""
    per_object_run = 16 if s.objects else 0  # solver wrench, point and impulse
    observer = (6 + n) * (2 if s.objects else 1) + 1  # residuals (and their integral), valid
    estimate = 6 + 2 + (6 if s.objects else 0)  # wrench, valid, condition number (and the integral)
    detector = 2 + 2 * (6 + n) if s.detector is not None else 0  # flag, time, fired channels, thresholds
    return (6 + (7 + n) + (6 + n) + 2 * n + 3 + 6 * len(s.contacts) + per_object_run
            + observer * len(s.observers) + estimate * len(s.estimates) + detector)


LOG_WARNING_VALUES = 1e7  # numbers logged (8 bytes each in memory, more in timeseries.csv)
LONG_RUN_S = 3600.0  # simulated s: 6 min to an hour of wall time at the shipped scenarios' 1x-10x
REAL_TIME_FACTORS = (10.0, 1.0)  # simulated s per wall s, the fast and slow ends (README "Performance")


def _log_size(s: Scenario, n: int) -> tuple[float, int, float]:
    samples = math.floor(s.duration / s.log_period) + 1
    channels = logged_channels(s, n)
    return samples, channels, 8.0 * samples * channels


def _physical_memory() -> float:
    import os

    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # not a POSIX system: no limit known
        return math.inf


def _validate_log_size(s: Scenario, n: int) -> None:
    """Refuse a log that cannot fit in this machine's memory: the logger keeps every sample
    until the run ends (``duration`` / ``log_period`` samples of every logged channel)."""
    samples, channels, size = _log_size(s, n)
    memory = _physical_memory()
    if size > memory:
        raise ScenarioError(f"log_period: {s.log_period:g} s over duration {s.duration:g} s logs {samples:.3g} samples "
                            f"of at least {channels} channels, {size / 1e9:.3g} GB, more than this machine's memory "
                            f"({memory / 1e9:.3g} GB); allowed: log_period >= "
                            f"{8.0 * channels * s.duration / memory:.3g} s, or a shorter duration")


def _wall(seconds: float) -> str:
    for unit, length in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= length:
            return f"{seconds / length:.3g} {unit}"
    return f"{seconds:.3g} s"


def run_warnings(s: Scenario) -> list[str]:
    """What a run of a valid scenario should be told before it starts, one line each: a log
    of more than ``LOG_WARNING_VALUES`` numbers, and a duration longer than ``LONG_RUN_S``
    with the wall time it takes at the shipped scenarios' real-time factors."""
    from diagrams.systems.robot import robot_summary

    out = []
    samples, channels, size = _log_size(s, robot_summary(robot_description(s.model, s.robot)).num_joints)
    if samples * channels > LOG_WARNING_VALUES:
        out.append(f"log_period: {s.log_period:g} s over {s.duration:g} s logs {samples:.3g} samples of at least "
                   f"{channels} channels ({samples * channels:.3g} values, {size / 1e9:.3g} GB in memory and more in "
                   f"timeseries.csv); a larger log_period makes it smaller")
    from diagrams.config.motion_checks import motion_warnings

    out += motion_warnings(s)
    if s.duration > LONG_RUN_S:
        fast, slow = (_wall(s.duration / f) for f in REAL_TIME_FACTORS)
        out.append(f"duration: {s.duration:g} s takes about {fast} to {slow} of wall time (the shipped scenarios run "
                   f"at {REAL_TIME_FACTORS[1]:g}x to {REAL_TIME_FACTORS[0]:g}x real time); the progress bar says "
                   f"the rate of this one")
    return out


def largest_step(s: Scenario) -> float:
    """The longest integrator step of a run (s): ``simulator.max_step_size``, cut by the events
    the simulator stops at, every sample period and every ``log_period``."""
    periods = [s.simulator.max_step_size, s.log_period] + ([1.0 / s.sample_rate] if s.sample_rate > 0 else [])
    return min(periods)


# An object may move at most this fraction of the thinnest geometry it can hit in one step. Drake's
# point contact sees an overlap only at the integrator's stages; an object that crosses a link
# between two of them is never pushed back (at 1e6 m/s one passed through the arm with no contact).
# At half the thickness every step sees it at least once halfway in, and error control shrinks
# the step from there.
MAX_STEP_FRACTION_OF_THICKNESS = 0.5


def _check_initial_scene(s: Scenario, robot_model) -> None:
    """Objects at t = 0: none inside the robot or another object (``initial_overlaps``), and
    none so fast that it can cross a link within one integrator step."""
    if not s.objects:
        return
    import numpy as np

    from diagrams.systems.objects import (TOUCHING_TOLERANCE, initial_overlaps, robot_thinnest_geometry,
                                          shape_of, surface_speed, thickness)
    from diagrams.systems.robot import shared_orbital_plant

    plant, scene_graph, robot = shared_orbital_plant(robot_model)
    try:
        overlaps = initial_overlaps(plant, scene_graph, robot, np.radians(s.initial_joint_positions_deg), s.objects)
    except RuntimeError as e:  # a pair of shapes Drake's penetration query does not take
        raise ScenarioError(f"objects: Drake cannot check the initial scene for overlaps: {e}") from None
    for i, other, depth in overlaps:
        # A penalty contact at this depth starts with a large force out of nothing (1 cm made a
        # 612 N "impact" at t = 0), and a deep one makes the integrator crawl for minutes.
        raise ScenarioError(f"objects[{i}].xyz: {s.objects[i].name!r} overlaps {other} by {1e3 * depth:.3g} mm at "
                            f"t = 0; move it out (touching within {TOUCHING_TOLERANCE:g} m is allowed)")
    step = largest_step(s)
    robot_thickness, robot_body = robot_thinnest_geometry(plant, scene_graph, robot)
    extents = [thickness(shape_of(o)) for o in s.objects]
    for i, o in enumerate(s.objects):
        if o.fixed:
            continue
        speed = surface_speed(o)
        candidates = [(extents[i], "its own smallest extent"), (robot_thickness, f"robot body {robot_body!r}")]
        candidates += [(extents[j], f"object {p.name!r}") for j, p in enumerate(s.objects) if j != i]
        thinnest, what = min(candidates)
        if speed * step > MAX_STEP_FRACTION_OF_THICKNESS * thinnest:
            raise ScenarioError(
                f"objects[{i}].velocity: {o.name!r} moves at {speed:.4g} m/s, {speed * step:.3g} m per integrator "
                f"step of {step:g} s (the least of simulator.max_step_size, the sample period and log_period), more "
                f"than {MAX_STEP_FRACTION_OF_THICKNESS:g} of the thinnest geometry it can hit ({thinnest:.3g} m, "
                f"{what}), so the contact solver could miss the contact; allowed: up to "
                f"{MAX_STEP_FRACTION_OF_THICKNESS * thinnest / step:.3g} m/s at this step, or a smaller "
                f"simulator.max_step_size")
