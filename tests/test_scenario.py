"""Scenario loading: shipped files load, mistakes name their field."""

import math
from pathlib import Path

import pytest

from diagrams.config.loading import load_scenario
from diagrams.config.scenario import Scenario, ScenarioError
from diagrams.systems.sensors import ideal_sensors

SCENARIOS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios"

VALID = """
duration: 2.0
contacts:
  - {body: link7, point: [0, 0, 0], force: [-10, 5, 8], torque: [0, 0, 0], start: 0.5, end: 1.5}
observers:
  - {name: cj, kind: centroid_joints, gains: {force: 30, moment: 30, joints: 30}}
estimates:
  - {name: e, observer: cj, residuals: decoupled, body: link7, point: [0, 0, 0]}
"""


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_scenarios_load(path):
    s = load_scenario(path)
    # Every shipped scenario observes something: estimates of its contacts (prescribed, or the
    # contact solver's with its objects), an isolator that finds and estimates them (several
    # contacts, where one known point does not hold them all), or a detector watching for
    # contacts (the long contact-free run, the solver's impact).
    assert s.observers and (((s.contacts or s.objects) and (s.estimates or s.isolator))
                            or (not s.contacts and s.detector))


def test_defaults_and_valid_string():
    s = load_scenario(data=VALID)
    assert s.sample_rate == 200.0 and s.random_seed == 0
    assert s.observers[0].gains.joints == 30.0
    assert load_scenario(data="{}") == Scenario(sensor_parameters=ideal_sensors())


BAD = {
    "unknown top-level key": ("durration: 3", r"durration: unknown field; allowed fields: model, robot, duration"),
    "unknown nested key": (VALID.replace("moment: 30,", "momentum: 30,"), r"observers\[0\]\.gains\.momentum: unknown field"),
    "wrong type": (VALID.replace("duration: 2.0", "duration: two"), r"duration: expected a number, got 'two'"),
    "wrong list type": (VALID.replace("point: [0, 0, 0], force", "point: 3, force"), r"contacts\[0\]\.point: expected a list of numbers"),
    "short vector": (VALID.replace("force: [-10, 5, 8]", "force: [-10, 5]"), r"contacts\[0\]\.force: expected 3 numbers, got 2"),
    "nan": (VALID.replace("duration: 2.0", "duration: .nan"), r"duration: must be finite"),
    "unknown body": (VALID.replace("{body: link7, point: [0, 0, 0], force", "{body: link9, point: [0, 0, 0], force"),
                     r"contacts\[0\]\.body: unknown body 'link9'; bodies of 'paper_robot': base, link1"),
    "unknown estimate body": (VALID.replace("decoupled, body: link7", "decoupled, body: gripper"), r"estimates\[0\]\.body: unknown body 'gripper'"),
    "unknown observer": (VALID.replace("observer: cj", "observer: bj"), r"estimates\[0\]\.observer: unknown observer 'bj'; observers: cj"),
    "unknown kind": (VALID.replace("kind: centroid_joints", "kind: centroid"), r"observers\[0\]\.kind: must be one of base_joints, centroid_joints"),
    "unknown residuals": (VALID.replace("residuals: decoupled", "residuals: some"), r"estimates\[0\]\.residuals: must be one of all, decoupled"),
    "negative gain": (VALID.replace("force: 30,", "force: -30,"), r"observers\[0\]\.gains\.force: must be a positive"),
    "zero gain": (VALID.replace("joints: 30", "joints: 0"), r"observers\[0\]\.gains\.joints: must be a positive"),
    "contact after the run": (VALID.replace("end: 1.5", "end: 2.5"), r"contacts\[0\]\.end: 2.5 s is after the end of the run \(duration 2.0 s\)"),
    "contact before the run": (VALID.replace("start: 0.5", "start: -0.5"), r"contacts\[0\]\.start: -0.5 s is before the start"),
    "contact ends before it starts": (VALID.replace("end: 1.5", "end: 0.2"), r"contacts\[0\]\.end: 0.2 s must be after start"),
    "wrong joint count": ("initial_joint_positions_deg: [0, 0, 0]", r"initial_joint_positions_deg: model 'paper_robot' has 7 joints, got 3"),
    "negative sample rate": ("sample_rate: -200", r"sample_rate: must be >= 0 Hz"),
    "unknown model": ("model: hubble", r"model: unknown model 'hubble'; shipped models"),
    "duplicate observer": (VALID.replace("estimates:", "  - {name: cj, kind: base_joints}\nestimates:"), r"observers\[1\]\.name: 'cj' is used twice"),
    "not a mapping": ("- 1\n- 2", r"scenario: expected a mapping"),
    "bad yaml": ("duration: [1, 2", r"not valid YAML"),
    "bad scheme": ("simulator: {integration_scheme: euler}", r"simulator\.integration_scheme: must be one of .*runge_kutta3"),
    "old integrator field": ("integrator: {scheme: runge_kutta3}", r"integrator: replaced by simulator, Drake's SimulatorConfig"),
    "simulator start time": ("simulator: {start_time: 1.0}", r"simulator\.start_time: must be 0"),
    "simulator unknown field": ("simulator: {max_step: 0.01}", r"simulator\.max_step: unknown field; allowed fields: integration_scheme, max_step_size"),
    "unknown sensor preset": ("sensors: realistic", r"sensors: must be one of ideal, paper"),
    "negative sensor sigma": ("sensors: paper\nsensor_parameters: {joint_encoders: {sigma: -1.0e-5}}",
                              r"sensor_parameters\.joint_encoders\.sigma: must be >= 0"),
    "negative gyro noise": ("sensor_parameters: {gyro: {white_noise: -1}}", r"sensor_parameters\.gyro\.white_noise: must be >= 0"),
    "zero camera rate": ("sensor_parameters: {camera: {rate: 0}}", r"sensor_parameters\.camera\.rate: must be a positive number"),
    "camera above the sample rate": ("sample_rate: 100\nsensor_parameters: {camera: {rate: 150}}",
                                     r"sensor_parameters\.camera\.rate: 150.0 Hz is above the sample rate"),
    "zero star tracker correlation time": ("sensor_parameters: {star_tracker: {correlation_time: 0}}",
                                           r"sensor_parameters\.star_tracker\.correlation_time: must be a positive"),
    "unknown sensor field": ("sensor_parameters: {gyro: {noise: 1}}", r"sensor_parameters\.gyro\.noise: unknown field"),
    "unknown velocity source": ("base_velocity: camera", r"base_velocity: must be one of truth, kalman, white_noise"),
    "unknown attitude source": ("attitude: gps", r"attitude: must be one of truth, mekf"),
    "kalman without noise levels": ("base_velocity: kalman", r"kalman_filter\.camera_sigma: the filter needs a positive noise level"),
    "mekf without noise levels": ("attitude: mekf", r"attitude_filter\.star_tracker_sigma: the filter needs a positive"),
    "noisy continuous run": ("sample_rate: 0\nsensors: paper", r"sample_rate: 0 \(continuous\) needs sensors: ideal"),
    "bad joint number": ("joint_motions: [{joint: 8, displacement_deg: 10}]", r"joint_motions\[0\]\.joint: must be a joint number from 1 to 7"),
    "unknown detector observer": (VALID + "detector: {observer: nope}", r"detector\.observer: unknown observer 'nope'; observers: cj"),
    "calibration over a contact": (VALID + "detector: {observer: cj, calibration_start: 0.2, calibration_end: 1.0}",
                                   r"detector\.calibration_end: the calibration window overlaps contacts\[0\]"),
    "isolator without detector": (VALID + "isolator: {method: decoupled}", r"isolator: needs a detector"),
    "unknown isolation method": (VALID.replace("start: 0.5, end: 1.5", "start: 1.6, end: 1.9") +
                                 "detector: {observer: cj, calibration_start: 0.2, calibration_end: 1.0}\nisolator: {method: guess}",
                                 r"isolator\.method: must be one of surface_fit, decoupled, all_residuals; got 'guess'"),
    "isolator calibration over a contact": (VALID + "detector: {observer: cj, thresholds: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1], "
                                            "calibration_start: 0.2, calibration_end: 1.0}\nisolator: {}",
                                            r"detector\.calibration_end: the calibration window overlaps contacts\[0\]"
                                            r".*the isolator needs it contact-free to measure the noise"),
    "bad ambiguity margin": (VALID.replace("start: 0.5, end: 1.5", "start: 1.6, end: 1.9") +
                             "detector: {observer: cj, calibration_start: 0.2, calibration_end: 1.0}\n"
                             "isolator: {ambiguity_margin: -1}", r"isolator\.ambiguity_margin: must be"),
    "wrong threshold count": (VALID + "detector: {observer: cj, thresholds: [1, 2]}", r"detector\.thresholds: expected 13 values"),
    "zero joint speed": ("joint_motions: [{joint: 1, max_velocity_deg: 0}]", r"joint_motions\[0\]\.max_velocity_deg: must be a positive"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_scenario_names_the_field(case):
    text, message = BAD[case]
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data=text)


def test_sensor_overrides_apply_on_top_of_the_preset():
    s = load_scenario(data="sensors: paper\nsensor_parameters: {camera: {sigma: 0.02}, gyro: {white_noise: 1.0e-6}}")
    assert s.sensor_parameters.camera.sigma == 0.02
    assert s.sensor_parameters.gyro.white_noise == 1e-6
    assert s.sensor_parameters.star_tracker.sigma == 1.04e-4  # untouched: the preset's
    assert s.sensor_parameters.joint_torques.sigma == 0.2
    assert load_scenario(data="sensors: ideal").sensor_parameters.camera.sigma == 0.0


def test_missing_file():
    with pytest.raises(ScenarioError, match="cannot read the scenario file"):
        load_scenario("/nonexistent/scenario.yaml")


def test_resolution_gives_each_sensor_its_own_faults_and_each_filter_its_noise():
    """What ``diagrams.config.resolve`` hands the measurement chain: a fault reaches only the
    sensor it names (an outage by its kind), and a filter's unset noise takes the sensor's."""
    from diagrams.config.resolve import measurement_chain_config, torque_sensor_config
    from diagrams.systems.sensors import Fault

    s = load_scenario(data="""
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, camera_sigma: 0.002}
faults:
  - {kind: camera_outage, start: 1.0, end: 1.5}
  - {kind: spike, sensor: gyro, channel: 1, magnitude: 0.1, start: 2.0, end: 2.01}
  - {kind: failure, sensor: joint_torques, start: 3.0, end: 3.2}
""")
    c = measurement_chain_config(s)
    assert c.faults_of("camera") == [Fault("outage", 1.0, 1.5)]
    assert c.faults_of("gyro") == [Fault("spike", 2.0, 2.01, 1, 0.1)]
    assert all(c.faults_of(name) == [] for name in ("accelerometer", "joint_encoders", "joint_rates", "star_tracker"))
    assert torque_sensor_config(s).faults == [Fault("failure", 3.0, 3.2)]
    assert c.kalman_filter.camera_sigma == 0.002  # set in the file
    assert c.kalman_filter.accelerometer_white_noise == s.sensor_parameters.accelerometer.white_noise
    assert c.attitude_filter.star_tracker_sigma == s.sensor_parameters.star_tracker.sigma
    assert c.sample_period == 1.0 / s.sample_rate
    assert list(c.kalman_filter_start.true_initial_state[:3]) == list(s.sensor_parameters.camera.target_position)
    # A source not chosen gets no filter.
    truth = measurement_chain_config(load_scenario(data="sensors: paper"))
    assert truth.kalman_filter is None and truth.attitude_filter is None


@pytest.mark.slow
def test_sensor_noise_scale_multiplies_every_noise_sigma_and_only_those():
    """``sensor_noise_scale: 0.1``: every noise standard deviation the measurement chain, the
    torque sensors and the filters (their levels left null) get is a tenth of the preset's;
    rates, correlation times and the camera's target do not change, nor a filter's own level."""
    import dataclasses

    from diagrams.config.resolve import measurement_chain_config, torque_sensor_config

    text = "sensors: paper\nbase_velocity: kalman\nattitude: mekf\nattitude_filter: {star_tracker_sigma: 2.0e-4}\n"
    one, tenth = load_scenario(data=text), load_scenario(data=text + "sensor_noise_scale: 0.1\n")
    a, b = measurement_chain_config(one).sensors, measurement_chain_config(tenth).sensors
    noise = {"white_noise", "bias_random_walk", "initial_bias", "sigma"}
    checked = set()
    for sensor in dataclasses.fields(a):
        for field in dataclasses.fields(getattr(a, sensor.name)):
            x, y = getattr(getattr(a, sensor.name), field.name), getattr(getattr(b, sensor.name), field.name)
            if field.name in noise:
                assert x != 0 and y == pytest.approx([0.1 * v for v in x] if isinstance(x, list) else 0.1 * x, rel=1e-12)
                checked.add(f"{sensor.name}.{field.name}")
            else:
                assert y == x, f"{sensor.name}.{field.name}"
    assert len(checked) == 2 * 3 + 5  # gyro, accelerometer: 3 each; 5 sigmas
    assert torque_sensor_config(tenth).sigma == pytest.approx(0.1 * torque_sensor_config(one).sigma)
    kalman = measurement_chain_config(tenth).kalman_filter
    assert kalman.camera_sigma == pytest.approx(0.1 * measurement_chain_config(one).kalman_filter.camera_sigma)
    attitude = measurement_chain_config(tenth).attitude_filter
    assert attitude.gyro_white_noise == pytest.approx(0.1 * a.gyro.white_noise)
    assert attitude.star_tracker_sigma == 2.0e-4  # set in the file: the filter's assumption, not a sensor's
    assert measurement_chain_config(load_scenario(data=text + "sensor_noise_scale: 1\n")).sensors == a


@pytest.mark.parametrize("value, message", [("0", "must be a positive number .*, got 0.0"),
                                            ("-0.5", "must be a positive number .*, got -0.5"),
                                            (".inf", "must be finite")])
def test_sensor_noise_scale_must_be_positive(value, message):
    with pytest.raises(ScenarioError, match=rf"^sensor_noise_scale: {message}"):
        load_scenario(data=f"sensors: paper\nsensor_noise_scale: {value}\n")


# -- one config tree: resolved once, checked once ------------------------------------------


def _count_checks(monkeypatch) -> list:
    """Count the calls of the scenario check that ``resolve_scenario`` makes."""
    import diagrams.config.resolve as resolve

    calls = []
    check = resolve.check_scenario

    def counted(s, **resolved):
        calls.append(s)
        return check(s, **resolved)

    monkeypatch.setattr(resolve, "check_scenario", counted)
    return calls


def test_a_loaded_scenario_is_checked_once_and_build_diagram_reuses_its_resolution(monkeypatch):
    from diagrams.build import build_diagram
    from diagrams.config.resolve import resolve_scenario

    calls = _count_checks(monkeypatch)
    s = load_scenario(data=VALID)
    assert len(calls) == 1
    built = build_diagram(s)
    build_diagram(s)
    assert len(calls) == 1  # the load's check and resolution serve every build
    assert built.config is resolve_scenario(s)
    assert built.config.sample_period == 1.0 / s.sample_rate
    assert list(built.config.initial_joint_positions) == pytest.approx(
        [math.radians(a) for a in s.initial_joint_positions_deg], rel=1e-15)


def test_a_scenario_made_or_changed_in_python_is_checked_at_its_build(monkeypatch):
    """Not loaded: checked once at the first build. Changed after its load: checked again,
    and a bad value is refused naming its field."""
    import dataclasses

    from diagrams.build import build_diagram

    calls = _count_checks(monkeypatch)
    s = Scenario(duration=1.0)
    build_diagram(s)
    build_diagram(s)
    assert len(calls) == 1
    loaded = load_scenario(data=VALID)
    loaded.contacts[0].end = 5.0  # after the run's 2 s
    with pytest.raises(ScenarioError, match=r"^contacts\[0\]\.end: 5.0 s is after the end of the run"):
        build_diagram(loaded)
    with pytest.raises(ScenarioError, match=r"^joint_control\.frequency_hz: must be a positive number \(Hz\)"):
        build_diagram(dataclasses.replace(s, joint_control=dataclasses.replace(s.joint_control, frequency_hz=0.0)))


def test_every_class_of_the_project_has_a_name_of_its_own():
    """No two classes share a name (e.g. a schema node and a resolved twin of it)."""
    import collections
    import importlib
    import inspect
    import pkgutil

    import diagrams
    import models
    import observers

    where = collections.defaultdict(set)
    for package in (diagrams, models, observers):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if info.name.endswith("__main__"):
                continue
            module = importlib.import_module(info.name)
            for value in vars(module).values():
                if inspect.isclass(value) and value.__module__ == module.__name__:
                    where[value.__name__].add(module.__name__)
    assert not {name: modules for name, modules in where.items() if len(modules) > 1}


def test_the_config_classes_live_with_the_functions_that_apply_them():
    """``diagrams.config.scenario`` embeds them; each is defined in its subsystem's module."""
    from diagrams.config import scenario

    homes = {"ContactConfig": "contact_forces", "JointControlConfig": "control", "BaseControlConfig": "control",
             "JointMotionConfig": "control", "CartesianImpedanceConfig": "control",
             "KalmanFilterConfig": "measurement_chain", "AttitudeFilterConfig": "measurement_chain",
             "FaultConfig": "measurement_chain", "ObserverConfig": "observer_stack",
             "EstimateConfig": "observer_stack", "DetectorConfig": "observer_stack",
             "IsolatorConfig": "observer_stack", "ObjectConfig": "objects", "ContactSolverConfig": "objects",
             "ModelErrorConfig": "robot", "RobotConfig": "robot", "SensorParameters": "sensors"}
    for name, module in homes.items():
        assert getattr(scenario, name).__module__ == f"diagrams.systems.{module}", name
