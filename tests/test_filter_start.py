"""Filters that start converged, the paper's velocity filter, and diagrams that start right
without the ``latch_sample_holds`` helper."""

import dataclasses

import numpy as np
import pytest
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, RandomSource

from diagrams.build import build_diagram, simulate
from diagrams.systems.controllers import BaseActuator, BaseAttitudeController, JointPdController, base_attitude_gains, joint_pd_gains
from diagrams.config.resolve import measurement_chain_config
from diagrams.systems.measurement_chain import apply_measurement_chain_config
from diagrams.systems.measurements import FreeFloatingStateSensor
from diagrams.views.outputs import filter_metrics
from diagrams.systems.robot import add_orbital_plant
from diagrams.config.loading import load_scenario
from diagrams.systems.trajectories import SampledJointReference
from observers import FreeFloatingDynamics
from observers.filters.base_velocity_kalman import (
    BaseVelocityKalmanFilter,
    KalmanFilterParameters,
    _measurement_matrix,
    converged_covariance,
)
from observers.filters.kalman import joseph_update
from observers.contacts.residual_noise import chi2_quantile

COMPARISON = "diagrams/scenarios/paper_fig3_fig4.yaml"
PAPER = KalmanFilterParameters(camera_sigma=0.01, accelerometer_white_noise=9.81e-5,
                               accelerometer_bias_random_walk=6e-5, model="paper", unmodelled_accelerometer_bias=0.003)
H, CAMERA_PERIOD = 0.005, 1.0 / 3.0


def _filters_only(**changes):
    base = load_scenario(COMPARISON)
    return dataclasses.replace(base, observers=[], estimates=[], contacts=[], **changes)


@pytest.mark.parametrize("model", ["paper", "bias_estimating"])
def test_converged_covariance_is_a_fixed_point_of_the_filters_own_recursion(model):
    """Started at the steady state, the filter block itself (its 200 Hz prediction, its
    three camera updates a second at their own lags) comes back to it after 1 s: its
    covariance before the sample of t = 1 s, updated with that sample at lag 0, is the
    start covariance again."""
    params = dataclasses.replace(PAPER, model=model)
    P0 = converged_covariance(params, H, CAMERA_PERIOD)
    kf = BaseVelocityKalmanFilter(H, params, CAMERA_PERIOD, "converged", true_initial_state=np.zeros(params.size))
    context = kf.CreateDefaultContext()
    for port in (kf.angular_velocity_port, kf.acceleration_port, kf.camera_position_port):
        port.FixValue(context, np.zeros(3))
    for j in range(1, 201):  # the updates of (0, 1 s], as the simulator makes them
        t = j * H
        context.SetTime(t)
        # The camera samples of k/3 s; an update sees the ones taken strictly before it.
        kf.camera_sample_time_port.FixValue(context, [max(k / 3.0 for k in range(4) if k / 3.0 < t - 1e-12)])
        context.SetDiscreteState(kf.EvalUniquePeriodicDiscreteUpdate(context))
    n = params.size
    P = context.get_discrete_state(kf._P).get_value().reshape(n, n)
    _, P_back = joseph_update(np.zeros(n), P, np.zeros(3), _measurement_matrix(n, 0.0, np.zeros((3, 3))),
                              params.camera_sigma**2 * np.eye(3))
    sigma = np.sqrt(np.diag(P0))
    assert np.abs(P_back - P0).max() / sigma.max()**2 < 1e-6
    assert np.abs(P - P0).max() > 0.1 * np.abs(P0).max()  # a second did move it, and brought it back


def test_converged_start_is_the_truth_plus_a_draw_from_the_steady_state_covariance():
    """The error is ``L z``, ``L L^T = P0``, ``z`` from the filter's ``RandomSource``: the
    diagram's random context. Same seed, same start; another seed, another; over 400
    seeds the mean NEES of the start is within the 99% bounds of chi2(6 * 400) / 400."""
    truth = np.array([3.0, 0.1, -0.2, 0.01, 0.0, -0.02])
    kf = BaseVelocityKalmanFilter(H, PAPER, CAMERA_PERIOD, "converged", true_initial_state=truth)
    builder = DiagramBuilder()
    builder.AddSystem(kf)
    source = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, 6, 1e12))
    builder.Connect(source.get_output_port(), kf.random_start_port)
    for port in (kf.angular_velocity_port, kf.acceleration_port, kf.camera_position_port):
        builder.ExportInput(port)
    builder.ExportInput(kf.camera_sample_time_port)
    diagram = builder.Build()
    P0 = converged_covariance(PAPER, H, CAMERA_PERIOD)
    P_inv = np.linalg.inv(P0)

    def start(seed):
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        diagram.SetRandomContext(context, RandomGenerator(seed))
        for i, value in enumerate([np.zeros(3)] * 3 + [[0.0]]):
            diagram.get_input_port(i).FixValue(context, value)
        simulator.Initialize()
        kf_context = kf.GetMyContextFromRoot(context)
        np.testing.assert_array_equal(kf_context.get_discrete_state(kf._P).get_value(), (P0.ravel()))
        return kf.base_linear_velocity_port.Eval(kf_context), kf_context.get_discrete_state(kf._x).get_value().copy()

    np.testing.assert_array_equal(start(3)[1], start(3)[1])
    assert not np.array_equal(start(3)[1], start(4)[1])
    errors = np.array([start(seed)[1] - truth for seed in range(400)])
    nees = np.einsum("ki,ij,kj->k", errors, P_inv, errors)
    dof = 6 * len(errors)
    assert chi2_quantile(0.005, dof) / len(errors) < nees.mean() < chi2_quantile(0.995, dof) / len(errors)


@pytest.mark.slow
def test_a_filter_with_no_steady_state_is_refused_by_name():
    from diagrams.config.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="attitude_filter.initialization: converged.*use initialization: cold"):
        load_scenario(data="""
sensors: paper
attitude: mekf
attitude_filter: {gyro_bias_random_walk: 0.0}
""")


@pytest.mark.slow
def test_paper_filter_jumps_by_a_few_mm_s_and_the_bias_estimating_one_by_less_than_one():
    """The paper (Sect. 6.3): once converged, the velocity estimate "may vary suddenly of
    few mm/s" at the 3 Hz updates. Its filter (no bias state, process noise sized to the
    3 mm/s^2 bias) does; the bias-estimating one stays below 1.5 mm/s (95th percentile)."""
    for seed in range(3):
        paper = filter_metrics(simulate(_filters_only(random_seed=seed)))["kalman_filter"]
        assert paper["model"] == "paper" and paper["camera_updates"] == 15
        assert 1.5e-3 < paper["jump_p95_m_s"] < 5e-3
        better = filter_metrics(simulate(_filters_only(
            random_seed=seed, kalman_filter=dataclasses.replace(load_scenario(COMPARISON).kalman_filter,
                                                                model="bias_estimating"))))["kalman_filter"]
        assert better["jump_p95_m_s"] < 1.5e-3
        assert better["velocity_error_rms_m_s"] < paper["velocity_error_rms_m_s"] / 2


@pytest.mark.slow
def test_converged_bias_estimating_filter_is_consistent():
    """Mean NEES of the velocity over seeds 0-9, after 1 s, within the 95% bounds of
    chi2(30) / 10. The samples of one run are correlated: the filter's error decays by
    0.913 per second-long camera cycle (an 11 s time constant, longer than the 5 s
    scored), so a run holds about one independent 3-dof sample; averaging within a run
    only narrows each run's spread, so these bounds are if anything wide."""
    base = _filters_only()
    config = dataclasses.replace(base.kalman_filter, model="bias_estimating")
    nees = [filter_metrics(simulate(dataclasses.replace(base, random_seed=seed, kalman_filter=config)))
            ["kalman_filter"]["nees_mean"] for seed in range(10)]
    assert chi2_quantile(0.025, 30) / 10 < np.mean(nees) < chi2_quantile(0.975, 30) / 10, nees


def _hand_built(s):
    """Plant, sensors, filters and the controllers of ``s``, wired by hand: no helper."""
    h = 1.0 / s.sample_rate
    builder = DiagramBuilder()
    plant, _, robot = add_orbital_plant(builder, s.model)
    truth = builder.AddSystem(FreeFloatingStateSensor(plant, robot))
    builder.Connect(plant.get_state_output_port(robot.instance), truth.robot_state_port)
    m = apply_measurement_chain_config(measurement_chain_config(s), builder, plant, robot, truth)
    dynamics = FreeFloatingDynamics(plant, robot)
    q0 = np.radians(s.initial_joint_positions_deg)
    joint_pd = builder.AddSystem(JointPdController(*joint_pd_gains(dynamics, q0, s.joint_control.frequency_hz,
                                                                   s.joint_control.damping_ratio), period=h))
    reference = builder.AddSystem(SampledJointReference(q0, [], h))
    builder.Connect(reference.joint_reference_port, joint_pd.joint_reference_port)
    builder.Connect(m.joint_positions, joint_pd.joint_positions_port)
    builder.Connect(m.joint_velocities, joint_pd.joint_velocities_port)
    builder.Connect(joint_pd.joint_torques_port, plant.get_actuation_input_port(robot.instance))
    kp, kd = base_attitude_gains(dynamics, q0, s.base_control.frequency_hz, s.base_control.damping_ratio)
    base = builder.AddSystem(BaseAttitudeController([1.0, 0.0, 0.0, 0.0], kp, kd, period=h))
    builder.Connect(m.base_attitude, base.GetInputPort("base_attitude"))
    builder.Connect(m.base_angular_velocity, base.GetInputPort("base_angular_velocity"))
    actuator = builder.AddSystem(BaseActuator(plant, robot))
    builder.Connect(base.GetOutputPort("base_force"), actuator.GetInputPort("base_force"))
    builder.Connect(base.GetOutputPort("base_moment"), actuator.GetInputPort("base_moment"))
    builder.Connect(plant.get_body_poses_output_port(), actuator.GetInputPort("body_poses"))
    builder.Connect(actuator.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port())
    loggers = {name: LogVectorOutput(m.extra[name], builder, s.log_period)
               for name in ("kalman_velocity", "kalman_velocity_covariance", "mekf_attitude", "accelerometer")}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(s.random_seed))
    ApplySimulatorConfig(s.simulator, simulator)
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for joint, angle in zip(robot.joints, q0):
        joint.set_angle(plant_context, angle)
    v = plant.GetVelocities(plant_context)
    vs = robot.base.floating_velocities_start_in_v()
    v[vs + 3:vs + 6] = s.initial_base_linear_velocity
    plant.SetVelocities(plant_context, v)
    simulator.Initialize()
    simulator.AdvanceTo(s.duration)
    return {name: logger.FindLog(context).data().T for name, logger in loggers.items()}


def test_sensors_and_filters_wired_by_hand_match_build_diagram_without_the_helper():
    """No ``latch_sample_holds``: the sensors take their first sample in initialization
    events, the converged filters start from their default state. Same seed, the same
    numbers as ``build_diagram`` (which calls the helper), to the last bit."""
    s = _filters_only(duration=1.5, joint_motions=[], initial_base_linear_velocity=[0.01, -0.004, 0.002])
    assert s.kalman_filter.initialization == s.attitude_filter.initialization == "converged"
    expected = simulate(s)
    got = _hand_built(s)
    for name, value in got.items():
        np.testing.assert_array_equal(value, expected[name], err_msg=name)
    assert np.abs(got["kalman_velocity"][-1] - expected["true_base_linear_velocity"][-1]).max() < 0.02


def test_a_sampled_observer_without_the_helper_fails_loudly():
    s = load_scenario(COMPARISON)
    built = build_diagram(dataclasses.replace(s, duration=0.1, contacts=[]))
    simulator = Simulator(built.diagram)  # no make_simulator: the initial state is not set, nothing is latched
    # Drake's truth hold outputs zeros until latched: its zero quaternion divides by zero on
    # the way to the check, which is the point of failing here.
    with pytest.raises(RuntimeError, match="latch_sample_holds"), np.errstate(invalid="ignore"):
        simulator.Initialize()
