"""Ten minutes without contact: no false alarm, no drift, flat memory, and filters that stay
what they claim."""

import pytest
from pathlib import Path

import numpy as np

from diagrams.build import build_diagram, make_simulator
from diagrams.config.loading import load_scenario

pytestmark = pytest.mark.slow  # a ten-minute simulated run: deselect with -m 'not slow'

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "long_run_10min.yaml"


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def test_ten_minutes_without_contact():
    s = load_scenario(SCENARIO)
    built = build_diagram(s)
    simulator = make_simulator(built)
    simulator.Initialize()
    memory = {}
    for minute in range(1, 11):
        simulator.AdvanceTo(60.0 * minute)
        memory[minute] = rss_bytes()
    context = simulator.get_context()
    logs = {name: logger.FindLog(context) for name, logger in built.loggers.items()}
    t = logs["detector_contact"].sample_times()
    assert t[-1] == s.duration

    # No false detection once calibrated.
    assert logs["detector_contact"].data().max() == 0

    # No drift: the last minute's mean within the first minute's noise, per decoupled channel.
    r = logs["centroid_joints_residuals"].data().T[:, 3:]
    first, last = r[(t >= 10) & (t < 70)], r[t >= 540]
    assert np.all(np.abs(last.mean(axis=0) - first.mean(axis=0)) <= first.std(axis=0)), (
        last.mean(axis=0), first.mean(axis=0), first.std(axis=0))

    # The converged bias-estimating velocity filter stays consistent: its error decays with an
    # 11 s time constant, so ten minutes hold about 600 / (2 * 11) = 27 independent 3-dof
    # samples; the mean NEES lies within the 95% bounds of chi2(81) / 27 (3.18 measured).
    from observers.contacts.residual_noise import chi2_quantile

    from diagrams.views.outputs import nees, per_axis_sigma

    error = logs["kalman_velocity"].data().T - logs["true_base_linear_velocity"].data().T
    covariance = logs["kalman_velocity_covariance"].data().T
    mean_nees = nees(error, covariance)[t >= 1.0].mean()
    assert chi2_quantile(0.025, 81) / 27 < mean_nees < chi2_quantile(0.975, 81) / 27, mean_nees
    # No drift: every minute's velocity error RMS below twice the filter's own sigma (about 1 mm/s).
    sigma = per_axis_sigma(covariance)
    for minute in range(10):
        window = (t >= 60 * minute) & (t < 60 * (minute + 1))
        assert np.sqrt(np.mean(error[window] ** 2)) < 2 * sigma, minute
    # The MEKF's attitude error never reaches the star tracker's sigma (it is about 12 urad RMS).
    from observers.quaternions import attitude_error

    attitude = np.array([attitude_error(a, b) for a, b in zip(logs["mekf_attitude"].data().T,
                                                                logs["true_base_attitude"].data().T)])
    assert np.abs(attitude).max() < s.sensor_parameters.star_tracker.sigma

    # Memory: from minute 2 to 10 the process grows by no more than the logs that were asked for.
    columns = sum(log.data().shape[0] for log in logs.values())
    log_growth = columns * 8 * (8 * 60 / s.log_period)
    growth = memory[10] - memory[2]
    assert growth < log_growth + 20e6, (growth / 1e6, log_growth / 1e6)
