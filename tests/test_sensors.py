"""Sensor noise systems: statistics of long runs, and seeding."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from diagrams.systems.sensors import (
    CameraParameters,
    ImuNoise,
    ImuNoiseParameters,
    TargetCamera,
    UniformNoiseAdder,
    WhiteNoiseSampler,
    add_random_source,
    correlation_factor,
)


def run(system, inputs, random_size, period, duration, outputs, seed=0,
        distribution=RandomDistribution.kGaussian):
    """Simulate ``system`` alone with constant inputs; return logged outputs."""
    builder = DiagramBuilder()
    system = builder.AddSystem(system)
    for name, value in inputs.items():
        builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(), system.GetInputPort(name))
    source = add_random_source(builder, random_size, period, distribution)
    builder.Connect(source.get_output_port(), system.GetInputPort("random"))
    logs = {name: LogVectorOutput(system.GetOutputPort(name), builder, period) for name in outputs}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(seed))
    simulator.AdvanceTo(duration)
    return {name: log.FindLog(context).data().T[2:] for name, log in logs.items()}  # skip the initial samples


def sigma_tolerance(samples: int) -> float:
    """5 standard errors of a sample standard deviation over ``samples`` independent
    Gaussian samples (relative: 1 / sqrt(2 n)), the bound of the sigma checks below."""
    return 5.0 / math.sqrt(2.0 * samples)


def test_imu_white_noise_standard_deviation():
    dt = 1 / 200.0
    params = ImuNoiseParameters(white_noise=0.316e-6, bias_random_walk=0.0, initial_bias=[0, 0, 0])
    x = np.array([1e-3, -2e-3, 0.5e-3])
    out = run(ImuNoise(dt, params, "gyro"), {"ideal": x}, 6, dt, 100.0, ["measurement"])["measurement"]
    sigma = params.white_noise / math.sqrt(dt)  # per-sample standard deviation
    assert np.allclose(np.std(out - x, axis=0), sigma, rtol=sigma_tolerance(len(out)))  # 2.5% for 20000
    assert np.all(np.abs(np.mean(out - x, axis=0)) < 4 * sigma / math.sqrt(len(out)))


def test_imu_white_part_carries_the_bias_walk_term():
    """Eq. 36 discretized (Crassidis-Markley): the sample minus the truth and the interval's
    mean bias ``(b[k+1] + b[k]) / 2`` has variance ``sigma_v^2 / dt + sigma_u^2 dt / 12``; the
    second term (the bias moving within the interval) made dominant here, at 10 Hz."""
    dt = 0.1
    params = ImuNoiseParameters(white_noise=1e-4, bias_random_walk=0.05, initial_bias=[0, 0, 0])
    logs = run(ImuNoise(dt, params, "gyro"), {"ideal": np.zeros(3)}, 6, dt, 2000.0, ["measurement", "bias"])
    y, b = logs["measurement"][1:], logs["bias"]
    white = y - 0.5 * (b[1:] + b[:-1])
    expected = math.sqrt(params.white_noise**2 / dt + params.bias_random_walk**2 * dt / 12)
    assert params.bias_random_walk**2 * dt / 12 > 10 * params.white_noise**2 / dt
    assert np.allclose(np.std(white, axis=0), expected, rtol=sigma_tolerance(len(white)))


def test_imu_bias_random_walk_variance_grows_linearly():
    dt = 1 / 200.0
    params = ImuNoiseParameters(white_noise=1e-6, bias_random_walk=6e-5, initial_bias=[0.003] * 3)
    bias = run(ImuNoise(dt, params, "accelerometer"), {"ideal": np.zeros(3)}, 6, dt, 200.0, ["bias"])["bias"]
    # Structure function: Var(b(t + L) - b(t)) = sigma_u^2 L, from non-overlapping windows.
    lags = np.array([0.5, 1.0, 2.0, 4.0])
    variances = []
    for lag in lags:
        step = int(round(lag / dt))
        increments = bias[step::step] - bias[:-step:step][: len(bias[step::step])]
        variances.append(np.mean(increments**2))
    slope = np.sum(np.array(variances) * lags) / np.sum(lags**2)
    assert slope == pytest.approx(params.bias_random_walk**2, rel=0.2)


def test_correlated_camera_error_has_the_eq39_autocorrelation():
    params = CameraParameters(rate=3.0, sigma=0.01, correlation_time=1.0, target_position=[3, 0, 0])
    camera = TargetCamera(params)
    out = run(camera, {"base_attitude": [1, 0, 0, 0], "base_position": [0, 0, 0]}, 3, 1 / 3.0, 3000.0,
              ["position"])["position"]
    e = out - [3, 0, 0]
    K = correlation_factor(3.0, 1.0)
    lag1 = np.mean([np.corrcoef(e[:-1, i], e[1:, i])[0, 1] for i in range(3)])
    # Correlated samples: N (1 - K^2) / (1 + K^2) of them count as independent.
    effective = len(e) * (1 - K**2) / (1 + K**2)
    # Bartlett: the lag-1 autocorrelation of an AR(1) has variance (1 - K^2) / N; 3 axes averaged.
    assert lag1 == pytest.approx(K, abs=5 * math.sqrt((1 - K**2) / (3 * len(e))))
    assert np.allclose(np.std(e, axis=0), params.sigma, rtol=sigma_tolerance(effective))


def test_uniform_torque_noise_bounds_and_standard_deviation():
    sigma = 0.2
    out = run(UniformNoiseAdder(7, sigma, "joint_torque_sensors"), {"signal": np.full(7, 5.0)}, 7, 0.005, 50.0,
              ["measurement"], distribution=RandomDistribution.kUniform)["measurement"]
    noise = out - 5.0
    assert np.all(np.abs(noise) <= sigma * math.sqrt(3))
    # A uniform variable's sample variance has relative variance 0.8 / n (kurtosis 1.8):
    # 5 standard errors of the standard deviation are 5 sqrt(0.2 / n).
    assert np.allclose(np.std(noise, axis=0), sigma, rtol=5 * math.sqrt(0.2 / len(noise)))
    assert np.abs(noise).max() > 0.95 * sigma * math.sqrt(3)  # it does fill its range


def test_white_gaussian_sampler_standard_deviation():
    out = run(WhiteNoiseSampler(7, 0.005, 5e-5, "joint_encoders"), {"ideal": np.zeros(7)}, 7, 0.005, 50.0,
              ["measurement"])["measurement"]
    assert np.allclose(np.std(out, axis=0), 5e-5, rtol=sigma_tolerance(len(out)))


def test_white_gaussian_sampler_of_rows_samples_those_rows():
    """With ``rows`` the sampler reads its rows of a longer input (the joint angles of the plant's
    state): the same numbers as the same sampler fed those rows alone; rows outside the input or
    of the wrong count are refused by name."""
    state = np.arange(27.0)
    rows = np.array([7, 8, 9, 10, 11, 12, 13])
    whole = run(WhiteNoiseSampler(7, 0.005, 5e-5, "joint_encoders", rows=rows, ideal_size=27), {"ideal": state},
                7, 0.005, 0.5, ["measurement"])["measurement"]
    alone = run(WhiteNoiseSampler(7, 0.005, 5e-5, "joint_encoders"), {"ideal": state[rows]}, 7, 0.005, 0.5,
                ["measurement"])["measurement"]
    np.testing.assert_array_equal(whole, alone)
    assert not np.array_equal(whole, np.broadcast_to(state[rows], whole.shape))  # noisy, about those rows
    for bad in (np.array([20, 21, 22, 23, 24, 25, 27]), np.arange(6)):
        with pytest.raises(ValueError, match="joint_encoders: rows must be 7 row indices"):
            WhiteNoiseSampler(7, 0.005, 5e-5, "joint_encoders", rows=bad, ideal_size=27)


def test_same_seed_same_numbers_other_seed_other_numbers():
    from diagrams.build import simulate
    from diagrams.config.loading import load_scenario

    s = load_scenario("diagrams/scenarios/paper_fig3_fig4.yaml")
    s = dataclasses.replace(s, duration=0.4, contacts=[])
    a, b = simulate(s), simulate(s)
    c = simulate(dataclasses.replace(s, random_seed=1))
    for name in ("cj_decoupled", "bj_all", "kalman_velocity", "gyro", "centroid_joints_residuals"):
        np.testing.assert_array_equal(a[name], b[name])
        assert not np.array_equal(a[name], c[name]), name


def test_frozen_sensor_monitor_flags_repeats_per_channel_and_sensor():
    """Random samples with channels held for a few samples: the flags after each update are
    those of an independent per-channel count (``repeats`` identical samples in a row)."""
    from diagrams.systems.sensors import FrozenSensorMonitor

    rng = np.random.default_rng(3)
    sizes, repeats = {"a": 3, "b": 4}, 3
    monitor = FrozenSensorMonitor(sizes, 0.005, repeats)
    context = monitor.CreateDefaultContext()
    last = {name: None for name in sizes}
    run_length = {name: np.zeros(size) for name, size in sizes.items()}
    held = {("a", 1): range(5, 12), ("b", 0): range(20, 23), ("b", 3): range(30, 31), ("a", 2): range(40, 60)}
    current = {name: rng.normal(size=size) for name, size in sizes.items()}
    flagged = 0
    for k in range(70):
        for name, size in sizes.items():
            fresh = rng.normal(size=size)
            for channel in range(size):
                if k not in held.get((name, channel), ()):
                    current[name][channel] = fresh[channel]
            monitor.GetInputPort(name).FixValue(context, current[name])
        context.SetDiscreteState(monitor.EvalUniquePeriodicDiscreteUpdate(context))
        for name in sizes:
            same = last[name] == current[name] if last[name] is not None else np.zeros(sizes[name], bool)
            run_length[name] = np.where(same, run_length[name] + 1, 0)
            last[name] = current[name].copy()
            expected = (run_length[name] >= repeats - 1).astype(float)
            got = monitor.GetOutputPort(f"{name}_frozen_channels").Eval(context)
            np.testing.assert_array_equal(got, expected, err_msg=f"{name} at update {k}")
            assert monitor.GetOutputPort(f"{name}_frozen").Eval(context)[0] == float(expected.any())
            flagged += int(expected.sum())
    assert flagged > 20  # the held channels were flagged, for a while


def test_state_sensor_outputs_against_the_plants_own_queries():
    """A random state of the robot: the joint angles and rates (Drake ``MatrixGain`` rows) are
    the joints' own, the base position, attitude and velocities in B those of the plant's
    base pose and spatial velocity (``R_WB^T`` of the W vectors), to the last bit where they
    are copies."""
    from pydrake.math import RollPitchYaw, RigidTransform

    from diagrams.systems.measurements import FreeFloatingStateSensor
    from diagrams.systems.robot import add_orbital_plant

    builder = DiagramBuilder()
    plant, _, robot = add_orbital_plant(builder)
    sensor = builder.AddSystem(FreeFloatingStateSensor(plant, robot))
    builder.Connect(plant.get_state_output_port(robot.instance), sensor.robot_state_port)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(5)
    plant.SetFreeBodyPose(plant_context, robot.base, RigidTransform(RollPitchYaw(rng.normal(size=3)), rng.normal(size=3)))
    plant.SetVelocities(plant_context, rng.normal(size=plant.num_velocities()))
    for joint in robot.joints:
        joint.set_angle(plant_context, rng.normal())
    own = sensor.GetMyContextFromRoot(context)
    out = {name: sensor.GetOutputPort(name).Eval(own) for name in (
        "joint_positions", "joint_velocities", "base_attitude", "base_position", "base_angular_velocity",
        "base_linear_velocity")}
    np.testing.assert_array_equal(out["joint_positions"], [j.get_angle(plant_context) for j in robot.joints])
    np.testing.assert_array_equal(out["joint_velocities"], [j.get_angular_rate(plant_context) for j in robot.joints])
    X_WB = plant.EvalBodyPoseInWorld(plant_context, robot.base)
    V_WB = plant.EvalBodySpatialVelocityInWorld(plant_context, robot.base)
    R = X_WB.rotation().matrix()
    np.testing.assert_array_equal(out["base_position"], X_WB.translation())
    np.testing.assert_allclose(out["base_attitude"], X_WB.rotation().ToQuaternion().wxyz(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(out["base_angular_velocity"], R.T @ V_WB.rotational(), rtol=0, atol=1e-14)
    np.testing.assert_allclose(out["base_linear_velocity"], R.T @ V_WB.translational(), rtol=0, atol=1e-14)


# -- the star tracker's misalignment -------------------------------------------------------


def _star_tracker_attitude(params, attitude, random):
    """The star tracker's first sample (``latch``) of ``attitude`` with standard normals ``random``."""
    from diagrams.systems.sensors import StarTracker

    tracker = StarTracker(params)
    context = tracker.CreateDefaultContext()
    tracker.base_attitude_port.FixValue(context, attitude)
    tracker.random_port.FixValue(context, random)
    tracker.latch(context)
    return tracker.attitude_port.Eval(context)


def test_a_star_tracker_misalignment_shows_up_exactly_in_its_attitude():
    """A noiseless tracker turned by ``misalignment_rad`` m measures ``q (x) exp(m / 2)``: the
    rotation from the true attitude to the measured one is m, in the base frame."""
    from diagrams.systems.sensors import StarTrackerParameters
    from observers.quaternions import attitude_error, normalized

    rng = np.random.default_rng(3)
    m = np.array([2e-3, -1e-3, 5e-4])
    for _ in range(5):
        q = normalized(rng.normal(size=4))
        measured = _star_tracker_attitude(StarTrackerParameters(sigma=0.0, misalignment_rad=list(m)), q,
                                          rng.normal(size=3))
        np.testing.assert_allclose(attitude_error(q, measured), m, rtol=0, atol=1e-15)
        assert np.linalg.norm(attitude_error(q, measured) - m) < 1e-3 * np.linalg.norm(m)


def test_a_zero_misalignment_gives_the_attitude_of_a_tracker_without_one_bit_for_bit():
    from diagrams.systems.sensors import CorrelatedNoiseParameters, StarTrackerParameters
    from observers.quaternions import quaternion_multiply, rotation_quaternion

    rng = np.random.default_rng(4)
    for _ in range(5):
        q, w = rng.normal(size=4), rng.normal(size=3)
        zero = _star_tracker_attitude(StarTrackerParameters(sigma=1e-4, misalignment_rad=[0.0, 0.0, 0.0]), q, w)
        default = _star_tracker_attitude(StarTrackerParameters(sigma=1e-4), q, w)
        # The measurement without the field: q (x) exp(e / 2), e = sigma w at the first sample.
        unturned = quaternion_multiply(q / np.linalg.norm(q), rotation_quaternion(1e-4 * w))
        np.testing.assert_array_equal(zero, default)
        np.testing.assert_array_equal(zero, unturned / np.linalg.norm(unturned))
    assert issubclass(StarTrackerParameters, CorrelatedNoiseParameters)


def test_a_scenario_s_star_tracker_misalignment_reaches_the_logged_measurement():
    """``sensor_parameters.star_tracker.misalignment_rad`` from YAML: at t = 0 (B = W) the noiseless
    tracker reads the misalignment's rotation itself; a wrong size is refused naming the field."""
    from diagrams.build import simulate
    from diagrams.config.loading import load_scenario
    from diagrams.config.scenario import ScenarioError
    from observers.quaternions import rotation_quaternion

    text = """
duration: 0.05
attitude: mekf
attitude_filter: {star_tracker_sigma: 1.0e-4, gyro_white_noise: 1.0e-6, gyro_bias_random_walk: 1.0e-9}
sensor_parameters: {star_tracker: {misalignment_rad: [0.002, -0.001, 0.0005]}}
"""
    result = simulate(load_scenario(data=text))
    np.testing.assert_allclose(result["star_tracker"][0], rotation_quaternion([0.002, -0.001, 0.0005]),
                               rtol=0, atol=1e-15)
    with pytest.raises(ScenarioError, match=r"^sensor_parameters\.star_tracker\.misalignment_rad: expected 3 "
                                            r"numbers, got 2"):
        load_scenario(data="sensor_parameters: {star_tracker: {misalignment_rad: [0.1, 0.2]}}")
