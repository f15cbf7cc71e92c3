"""Base-velocity Kalman filter and attitude MEKF in closed loop with the plant."""

import dataclasses

import numpy as np
import pytest

from diagrams.build import simulate
from diagrams.config.loading import load_scenario
from observers.quaternions import attitude_error, rotation_matrix

COMPARISON = "diagrams/scenarios/paper_fig3_fig4.yaml"
CHI2_3_975 = 9.348  # 97.5% point of chi-square with 3 degrees of freedom


@pytest.mark.slow
def test_kalman_filter_converges_to_the_true_velocity_on_a_noiseless_plant():
    """Noiseless sensors but for an accelerometer bias, the base drifting at constant
    velocity, a cold filter starting with zero bias: the unknown bias drives the velocity
    off, and the filter then learns it."""
    s = load_scenario(data="""
duration: 30.0
base_velocity: kalman
initial_base_linear_velocity: [0.02, -0.01, 0.005]
sensor_parameters: {accelerometer: {initial_bias: [0.003, -0.002, 0.001]}}
kalman_filter: {initialization: cold, camera_sigma: 1.0e-4, accelerometer_white_noise: 1.0e-4,
                accelerometer_bias_random_walk: 1.0e-5}
log_period: 0.05
""")
    r = simulate(s)
    error = np.abs(r["kalman_velocity"] - r["true_base_linear_velocity"])
    assert error[0].max() == 0.0  # the cold start takes the scenario's initial velocity
    assert error[r.t < 5.0].max() > 1e-3  # it really goes off
    assert error[r.t > 29.0].max() < 1e-6


@pytest.mark.slow
def test_kalman_filter_is_consistent_with_paper_noise():
    """A cold bias-estimating filter: NEES of the velocity at every camera update after 2 s,
    five seeds.

    Mean over the seeds (independent) within the 95% bounds of chi2(3*5)/5;
    every sample below the 97.5% point of chi2(3) but for at most 5%."""
    base = load_scenario(COMPARISON)
    cold = dataclasses.replace(base.kalman_filter, model="bias_estimating", initialization="cold")
    nees = []
    for seed in range(5):
        s = dataclasses.replace(base, random_seed=seed, observers=[], estimates=[], contacts=[], kalman_filter=cold)
        r = simulate(s)
        e = r["kalman_velocity"] - r["true_base_linear_velocity"]
        P = r["kalman_velocity_covariance"].reshape(-1, 3, 3)
        # Just after each camera update (the filter picks it up within one 5 ms tick).
        updates = [np.searchsorted(r.t, k / 3.0 + 0.006) for k in range(6, int(3 * s.duration))]
        nees.append([e[i] @ np.linalg.solve(P[i], e[i]) for i in updates])
    nees = np.array(nees)
    assert 6.262 / 5 < nees.mean(axis=1).mean() < 27.488 / 5, nees.mean(axis=1)
    assert np.mean(nees > CHI2_3_975) <= 0.05


@pytest.mark.slow
def test_mekf_attitude_within_three_sigma_and_bias_converges():
    s = load_scenario(data="""
duration: 20.0
sensors: paper
attitude: mekf
sensor_parameters: {gyro: {initial_bias: [2.0e-4, -1.0e-4, 1.5e-4]}}
attitude_filter: {initialization: cold, initial_gyro_bias_sigma: 5.0e-4}
""")
    r = simulate(s)
    error = np.array([attitude_error(a, b) for a, b in zip(r["true_base_attitude"], r["mekf_attitude"])])
    sigma = s.sensor_parameters.star_tracker.sigma
    assert np.abs(error[r.t > 2.0]).max() < 3 * sigma
    bias_error = np.linalg.norm(r["mekf_gyro_bias"] - r["gyro_bias"], axis=1)
    assert bias_error[0] == pytest.approx(np.linalg.norm([2e-4, -1e-4, 1.5e-4]), rel=1e-3)
    assert bias_error[r.t > 15.0].max() < 0.05 * bias_error[0]


def test_rotation_matrix_is_drakes_for_any_nonzero_quaternion():
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RotationMatrix

    rng = np.random.default_rng(3)
    for quat in rng.normal(size=(200, 4)) * rng.uniform(0.1, 10.0, size=(200, 1)):
        unit = quat / np.linalg.norm(quat)
        expected = RotationMatrix(Quaternion(unit)).matrix()
        np.testing.assert_allclose(rotation_matrix(quat), expected, rtol=0, atol=2e-15)  # a few ulps of entries <= 1


def test_mekf_closed_form_prediction_is_the_discretized_series():
    """``_prediction`` (the MEKF's per-sample step, blocks written out) against the generic
    ``discretize`` of ``F = [[-W, -I], [0, 0]]``, at rates and steps large enough for every
    term of the series to count."""
    from observers.filters.attitude_mekf import (AttitudeFilterParameters, _prediction, _process_noise,
                                                 _transition)
    from observers.filters.kalman import discretize

    params = AttitudeFilterParameters(star_tracker_sigma=1e-4, gyro_white_noise=2e-3, gyro_bias_random_walk=5e-4)
    rng = np.random.default_rng(7)
    for w, dt in [(np.zeros(3), 0.005)] + [(rng.normal(size=3) * scale, dt) for scale in (0.02, 1.0, 5.0)
                                          for dt in (0.005, 0.1)]:
        Phi, Q = _prediction(w, dt, params.gyro_white_noise**2, params.gyro_bias_random_walk**2)
        Phi_ref, Q_ref = discretize(_transition(w), _process_noise(params), dt)
        np.testing.assert_allclose(Phi, Phi_ref, rtol=0, atol=1e-15 * np.abs(Phi_ref).max())
        np.testing.assert_allclose(Q, Q_ref, rtol=0, atol=1e-15 * np.abs(Q_ref).max())


def test_quaternion_helpers_are_drakes():
    """Products, exponentials and attitude errors on floats against Drake's ``Quaternion`` and
    ``RotationMatrix`` (and ``rotate_by_increment`` = product with the exponential)."""
    from pydrake.common.eigen_geometry import AngleAxis, Quaternion
    from pydrake.math import RotationMatrix

    from observers.quaternions import quaternion_multiply, rotate_by_increment, rotation_quaternion

    rng = np.random.default_rng(11)
    for _ in range(100):
        a, b = (q / np.linalg.norm(q) for q in rng.normal(size=(2, 4)))
        ours = quaternion_multiply(a, b)
        product = (Quaternion(a).multiply(Quaternion(b))).wxyz()
        product *= np.sign(product @ ours)  # Drake may canonicalize the sign: q and -q are one rotation
        np.testing.assert_allclose(ours, product, rtol=0, atol=1e-15)
        theta = rng.normal(size=3) * rng.choice([1e-14, 1e-6, 0.1, 2.0])
        angle = np.linalg.norm(theta)
        exp = Quaternion(AngleAxis(angle, theta / angle).rotation()).wxyz()
        exp *= np.sign(exp @ rotation_quaternion(theta))  # (the sign, as above)
        np.testing.assert_allclose(rotation_quaternion(theta), exp, rtol=0, atol=1e-15)
        assert rotation_quaternion(theta)[0] == pytest.approx(np.cos(angle / 2), abs=1e-15)  # exp(theta/2) itself
        turned = rotate_by_increment(a, theta)
        np.testing.assert_allclose(turned, quaternion_multiply(a, rotation_quaternion(theta)), rtol=0, atol=1e-15)
        if angle < np.pi:
            np.testing.assert_allclose(attitude_error(a, turned), theta, rtol=0, atol=1e-12 * max(angle, 1e-3))
        R = RotationMatrix(Quaternion(a)).matrix() @ RotationMatrix(Quaternion(exp)).matrix()
        np.testing.assert_allclose(rotation_matrix(turned), R, rtol=0, atol=1e-14)
    assert np.isnan(rotation_matrix(np.zeros(4))).all()  # a zero quaternion is no rotation: NaN, not an error


@pytest.mark.parametrize("model", ["paper", "bias_estimating"])
def test_velocity_filter_rate_polynomials_are_the_discretized_series(model):
    """``RateDiscretization`` (the velocity filter's per-sample ``Phi``, ``Q``, ``G``) against
    ``discretize`` of ``F = F0 - [w]^`` on the position and velocity blocks, and
    ``G = (I dt + F dt^2/2 + F^2 dt^3/6) B``, at rates and steps where every term counts."""
    from observers.dynamics import skew
    from observers.filters.base_velocity_kalman import KalmanFilterParameters, _model, _rate_generators
    from observers.filters.kalman import RateDiscretization, discretize

    params = KalmanFilterParameters(camera_sigma=0.01, accelerometer_white_noise=2e-3,
                                    accelerometer_bias_random_walk=1e-3, model=model,
                                    unmodelled_accelerometer_bias=0.003)
    F0, Qc, B = _model(params, 1 / 3)
    n = len(F0)
    rng = np.random.default_rng(5)
    for dt in (0.005, 0.2):
        polynomials = RateDiscretization(F0, _rate_generators(n), Qc, dt, B)
        for w in [np.zeros(3)] + [rng.normal(size=3) * scale for scale in (0.02, 1.0, 5.0)]:
            F = F0.copy()
            F[0:3, 0:3] = F[3:6, 3:6] = -skew(w)
            Phi_ref, Q_ref = discretize(F, Qc, dt)
            G_ref = (np.eye(n) * dt + F * dt**2 / 2 + F @ F * dt**3 / 6) @ B
            for value, ref in zip(polynomials(w), (Phi_ref, Q_ref, G_ref)):
                np.testing.assert_allclose(value, ref, rtol=0, atol=1e-15 * np.abs(ref).max())


def test_rate_monomials_written_out_are_the_index_loops_products():
    """``rate_monomials`` (the per-sample monomials, written out) against the loop over index
    triples ``a <= b <= c`` of ``w~ = [1, w]`` that ``RateDiscretization``'s table is built on:
    the same products in the same order, bit for bit."""
    from observers.filters.kalman import RateDiscretization, rate_monomials

    table = RateDiscretization(np.zeros((6, 6)), [np.eye(6)] * 3, np.eye(6), 0.005, np.ones((6, 3)))
    rng = np.random.default_rng(7)
    for w in rng.normal(size=(50, 3)) * rng.choice([1e-3, 1.0, 1e3], size=(50, 1)):
        wt = (1.0, *w.tolist())
        assert rate_monomials(*w.tolist()) == [wt[a] * wt[b] * wt[c] for a, b, c in table._monomials]


@pytest.mark.parametrize("model", ["paper", "bias_estimating"])
def test_filter_outputs_are_their_state_at_every_step(model):
    """The outputs kept as copies of the state (state output ports: the velocity and its
    covariance, the attitude covariance) against the slices of ``x`` and ``P`` they copy (the
    former Python outputs), step after step of both filters on random IMU samples, camera and
    star-tracker samples every third step, one of them not finite, and a cold start."""
    from observers.filters.attitude_mekf import AttitudeFilterParameters, AttitudeMEKF
    from observers.filters.base_velocity_kalman import BaseVelocityKalmanFilter, KalmanFilterParameters
    from observers.quaternions import rotation_quaternion

    h, rng = 0.005, np.random.default_rng(9)
    kf = BaseVelocityKalmanFilter(h, KalmanFilterParameters(camera_sigma=0.01, accelerometer_white_noise=2e-3,
                                                            accelerometer_bias_random_walk=1e-3, model=model),
                                  1 / 3, initial_velocity=[0.01, 0.0, -0.02])
    mekf = AttitudeMEKF(h, AttitudeFilterParameters(star_tracker_sigma=1e-4, gyro_white_noise=2e-3,
                                                    gyro_bias_random_walk=5e-4))
    kf_context, mekf_context = kf.CreateDefaultContext(), mekf.CreateDefaultContext()
    n = kf.params.size
    for step in range(40):
        t = step * h
        kf_context.SetTime(t)
        mekf_context.SetTime(t)
        w = rng.normal(size=3) * 0.05
        kf.angular_velocity_port.FixValue(kf_context, w)
        kf.acceleration_port.FixValue(kf_context, rng.normal(size=3) * 0.01)
        mekf.gyro_port.FixValue(mekf_context, w if step != 7 else np.full(3, np.nan))
        if step % 3 == 0:
            bad = step == 12
            kf.camera_position_port.FixValue(kf_context, np.full(3, np.nan) if bad else rng.normal(size=3) + [3, 0, 0])
            kf.camera_sample_time_port.FixValue(kf_context, [t - 0.001])
            quat = rotation_quaternion(rng.normal(size=3) * 0.01)
            mekf.star_tracker_attitude_port.FixValue(mekf_context, np.full(4, np.nan) if bad and step else quat)
            mekf.star_tracker_sample_time_port.FixValue(mekf_context, [t - 0.002])
        for system, context in ((kf, kf_context), (mekf, mekf_context)):
            state = context.get_discrete_state().Clone()
            system._update(context, state)
            context.SetDiscreteState(state)
        x, P = kf_context.get_discrete_state(kf._x).get_value(), kf_context.get_discrete_state(kf._P).get_value()
        np.testing.assert_array_equal(kf.base_linear_velocity_port.Eval(kf_context), x[3:6])
        np.testing.assert_array_equal(kf.velocity_covariance_port.Eval(kf_context), P.reshape(n, n)[3:6, 3:6].ravel())
        np.testing.assert_array_equal(kf.target_position_port.Eval(kf_context), x[0:3])
        P = mekf_context.get_discrete_state(mekf._P).get_value()
        np.testing.assert_array_equal(mekf.attitude_covariance_port.Eval(mekf_context), P.reshape(6, 6)[:3, :3].ravel())
    assert kf.valid_port.Eval(kf_context)[0] == 1.0 and mekf.valid_port.Eval(mekf_context)[0] == 1.0
