"""The semantic checks of a loaded scenario: ranges, units, names that must exist in the
model, times inside the run, a consistent detector and isolator. Every message starts with
the path of the field (``contacts[0].end: ...``)."""

from __future__ import annotations

import math

from pydrake.systems.analysis import GetIntegrationSchemes

from diagrams.config.resolve import (attitude_filter_parameters, filter_start_covariance, kalman_filter_parameters,
                                     sensor_parameters)
from diagrams.config.scenario import (
    ATTITUDE_SOURCES,
    BASE_VELOCITY_SOURCES,
    CONTACT_FRAMES,
    CONTACT_PROFILES,
    ESTIMATE_FRAMES,
    FAULT_KINDS,
    SENSOR_NAMES,
    DetectorConfig,
    Scenario,
    ScenarioError,
)
from diagrams.systems.sensors import SENSOR_PRESETS
from observers import OBSERVER_KINDS
from observers.filters.kalman import FILTER_INITIALIZATIONS
from observers.momentum.wrench_estimator import RESIDUAL_SETS


def _validate_sensors(s: Scenario) -> None:
    # first: every sigma below is the scaled one, and a bad scale must be named as itself
    if not (math.isfinite(s.sensor_noise_scale) and s.sensor_noise_scale > 0):
        raise ScenarioError(f"sensor_noise_scale: must be a positive number (a factor on every sensor noise "
                            f"standard deviation; sensors: ideal for none), got {s.sensor_noise_scale!r}")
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
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import robot_summary  # the model is needed for names and sizes
    from models.description import ModelError

    try:
        summary = robot_summary(robot_description(s))
    except ModelError as e:  # its message starts with the key at fault
        raise ScenarioError(str(e)) from None
    except ValueError as e:
        raise ScenarioError(f"model: {e}") from None
    n, bodies = summary.num_joints, summary.body_names
    label = summary.label

    _positive(s.duration, "duration", "s")
    if s.sample_rate < 0 or not math.isfinite(s.sample_rate):
        raise ScenarioError(f"sample_rate: must be >= 0 Hz (0 = continuous), got {s.sample_rate!r}")
    _positive(s.log_period, "log_period", "s")
    from diagrams.config.scenario import SEED_MAX

    if not 0 <= s.random_seed <= SEED_MAX:  # beyond, Drake would drop the high bits (or fail)
        raise ScenarioError(f"random_seed: must be an integer from 0 to {SEED_MAX} (2**32 - 1), got {s.random_seed}")
    if len(s.initial_joint_positions_deg) != n:
        raise ScenarioError(f"initial_joint_positions_deg: model {label!r} has {n} joints, "
                            f"got {len(s.initial_joint_positions_deg)} values")
    _validate_inertia(s)
    for name in ("initial_joint_velocities_deg", "joint_targets_deg"):
        value = getattr(s, name)
        if value and len(value) != n:
            raise ScenarioError(f"{name}: model {label!r} has {n} joints, got {len(value)} "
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
    _validate_sect7(s, n, bodies, label)
    _validate_objects(s, bodies)
    _validate_log_size(s, n)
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
    _validate_initial_scene(s)  # needs the objects' fields and the simulator's step checked

    def body_ok(name, path):
        if name not in bodies:
            raise ScenarioError(f"{path}: unknown body {name!r}; bodies of {label!r}: {', '.join(bodies)}")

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
        rows, unknowns = (6 + n if e.residuals == "all" else 3 + n), (3 if e.force_only else 6)
        if rows < unknowns:  # rank-deficient at every configuration: never a valid estimate
            raise ScenarioError(f"{path}.residuals: the {rows} {e.residuals} rows of a {n}-joint robot cannot "
                                f"determine {unknowns} unknowns; use residuals: all, or force_only: true")
        body_ok(e.body, f"{path}.body")
        _vector3(e.point, f"{path}.point")
        if e.frame not in ESTIMATE_FRAMES:
            raise ScenarioError(f"{path}.frame: must be one of {', '.join(ESTIMATE_FRAMES)}; got {e.frame!r}")
        if not (math.isfinite(e.max_condition) and e.max_condition >= 1):
            raise ScenarioError(f"{path}.max_condition: must be a finite number >= 1, got {e.max_condition!r}")
    _validate_detection(s, names, n)
    from diagrams.config.motion_checks import check_joint_limits  # after every joint count and index is checked

    check_joint_limits(s)


def _validate_sect7(s: Scenario, n: int, bodies, label: str) -> None:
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
            raise ScenarioError(f"model_error.{name}: model {label!r} has {n} links, got {len(values)} "
                                "values (or leave it empty)")
        for i, v in enumerate(values):
            if not v > 0:
                raise ScenarioError(f"model_error.{name}[{i}]: must be a positive factor, got {v!r}")
    _vector3(e.com_offset, "model_error.com_offset")
    for name, b in e.bodies.items():
        where = f"model_error.bodies.{name}"
        if name not in bodies:
            raise ScenarioError(f"{where}: unknown body {name!r}; bodies of {label}: {', '.join(bodies)}")
        for key in ("mass_scale", "inertia_scale"):
            if not getattr(b, key) > 0:
                raise ScenarioError(f"{where}.{key}: must be a positive factor, got {getattr(b, key)!r}")
        _vector3(b.com_offset, f"{where}.com_offset")
    _non_negative(e.joint_torque_error.gravity_fraction, "model_error.joint_torque_error.gravity_fraction")
    _vector3(e.joint_torque_error.gravity, "model_error.joint_torque_error.gravity")


def _validate_material(m, path: str) -> None:
    _positive(m.stiffness, f"{path}.stiffness", "N/m")
    _non_negative(m.dissipation, f"{path}.dissipation")
    _non_negative(m.friction, f"{path}.friction")
    _positive(m.hydroelastic_modulus, f"{path}.hydroelastic_modulus", "Pa")
    _positive(m.resolution_hint, f"{path}.resolution_hint", "m")


def _validate_objects(s: Scenario, robot_bodies) -> None:
    """``objects`` and ``contact_solver``."""
    from diagrams.systems.objects import CONTACT_MODELS, OBJECT_SHAPES, SHAPE_SIZES

    c = s.contact_solver
    if c.model not in CONTACT_MODELS:
        raise ScenarioError(f"contact_solver.model: must be one of {', '.join(CONTACT_MODELS)}; got {c.model!r}")
    _validate_material(c.robot, "contact_solver.robot")
    _validate_material(c.objects, "contact_solver.objects")
    names = set()
    for i, o in enumerate(s.objects):
        path = f"objects[{i}]"
        if not o.name.isidentifier():
            raise ScenarioError(f"{path}.name: must be a name (letters, digits, _), got {o.name!r}")
        if o.name in names or o.name in robot_bodies:
            raise ScenarioError(f"{path}.name: {o.name!r} is already the name of "
                                + ("another object" if o.name in names else "a robot body"))
        names.add(o.name)
        if o.shape not in OBJECT_SHAPES:
            raise ScenarioError(f"{path}.shape: must be one of {', '.join(OBJECT_SHAPES)}; got {o.shape!r}")
        if len(o.size) != SHAPE_SIZES[o.shape] or not all(v > 0 and math.isfinite(v) for v in o.size):
            raise ScenarioError(f"{path}.size: a {o.shape} takes {SHAPE_SIZES[o.shape]} positive numbers "
                                f"(m), got {o.size!r}")
        if o.density is not None:
            _positive(o.density, f"{path}.density", "kg/m^3")
        else:
            _positive(o.mass, f"{path}.mass", "kg")
        if o.inertia_diagonal:
            _vector3(o.inertia_diagonal, f"{path}.inertia_diagonal")
            a, b, d = o.inertia_diagonal
            if not (min(a, b, d) > 0 and a + b >= d and b + d >= a and d + a >= b):
                raise ScenarioError(f"{path}.inertia_diagonal: must be positive and satisfy the triangle "
                                    f"inequality, got {o.inertia_diagonal!r}")
        _vector3(o.xyz, f"{path}.xyz")
        _vector3(o.rpy_deg, f"{path}.rpy_deg")
        if len(o.velocity) != 6:
            raise ScenarioError(f"{path}.velocity: expected 6 numbers [w (rad/s); v (m/s)] in W, got {len(o.velocity)}")
        if o.fixed and any(o.velocity):
            raise ScenarioError(f"{path}.velocity: a fixed object does not move; remove the velocity or fixed")
        if o.contact is not None:
            _validate_material(o.contact, f"{path}.contact")


def _validate_inertia(s: Scenario) -> None:
    """The mass matrix at the initial angles (``check_joints_can_move``): a joint with nothing
    to move fails Drake's forward dynamics at the first step."""
    import numpy as np

    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import check_joints_can_move, shared_orbital_plant
    from models.description import ModelError

    plant, _, robot = shared_orbital_plant(robot_description(s))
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
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import robot_summary

    out = []
    samples, channels, size = _log_size(s, robot_summary(robot_description(s)).num_joints)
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


def _validate_initial_scene(s: Scenario) -> None:
    """Objects at t = 0: none inside the robot or another object (``initial_overlaps``), and
    none so fast that it can cross a link within one integrator step."""
    if not s.objects:
        return
    import numpy as np

    from diagrams.config.resolve import robot_description
    from diagrams.systems.objects import (TOUCHING_TOLERANCE, initial_overlaps, robot_thinnest_geometry,
                                          shape_of, surface_speed, thickness)
    from diagrams.systems.robot import shared_orbital_plant

    plant, scene_graph, robot = shared_orbital_plant(robot_description(s))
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
        from observers.contacts.isolation import fit_rows

        if iso.method == "decoupled" and fit_rows(n) != "decoupled":
            raise ScenarioError(f"isolator.method: 'decoupled' (Sect. 5.2) needs 3 joints or more (its 3 + n rows "
                                f"must exceed a contact's 5 unknowns); this robot has {n}: use surface_fit or "
                                f"all_residuals, which fit all {6 + n} rows")
        _non_negative(iso.settling_time_constants, "isolator.settling_time_constants")
        _positive(iso.period, "isolator.period", "s")
        if iso.period < 1.0 / s.sample_rate - 1e-12:
            raise ScenarioError(f"isolator.period: must be at least the sample period {1.0 / s.sample_rate} s, "
                                f"got {iso.period}")
        _non_negative(iso.ambiguity_margin, "isolator.ambiguity_margin")
        if not 0 < iso.fit_quantile < 1:
            raise ScenarioError(f"isolator.fit_quantile: must be in (0, 1), got {iso.fit_quantile}")
        _positive(iso.max_condition, "isolator.max_condition", "-")
        if isinstance(iso.max_contacts, bool) or not isinstance(iso.max_contacts, int) or iso.max_contacts < 0:
            raise ScenarioError(f"isolator.max_contacts: must be an integer >= 0 (0: as many as the residual rows "
                                f"allow), got {iso.max_contacts!r}")
        most = max(0, (6 + n - 6) // 3) + 1  # 3 rows per known contact's force, 5 for the newest, 1 to spare
        if iso.max_contacts > most:
            raise ScenarioError(f"isolator.max_contacts: at most {most} on the {6 + n} residual rows of a "
                                f"{n}-joint robot (0: as many as they allow), got {iso.max_contacts}")
        if iso.max_contacts > 1 and iso.method != "surface_fit":
            raise ScenarioError(f"isolator.max_contacts: several contacts need method surface_fit, "
                                f"got method {iso.method!r}")
        if not 0 < iso.change_false_alarm < 1:
            raise ScenarioError(f"isolator.change_false_alarm: must be in (0, 1), got {iso.change_false_alarm}")
        # The isolator measures the residual noise in the detector's calibration window, even with
        # given thresholds.
        _check_calibration_window(s, d, "the isolator needs it contact-free to measure the noise")
