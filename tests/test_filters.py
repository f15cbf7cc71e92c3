"""Base-velocity Kalman filter and attitude MEKF in closed loop with the plant."""

import dataclasses

import numpy as np
import pytest

from diagrams.build import simulate
from diagrams.config.loading import load_scenario
from observers.quaternions import attitude_error, rotation_matrix

COMPARISON = "diagrams/scenarios/paper_fig3_fig4.yaml"
CHI2_3_975 = 9.348  # 97.5% point of chi-square with 3 degrees of freedom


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
