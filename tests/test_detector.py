"""Contact detector: thresholds, minimum duration, hysteresis, false alarms."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from diagrams.build import simulate
from diagrams.views.outputs import compute_metrics
from diagrams.config.loading import load_scenario
from diagrams.config.scenario import JointMotionConfig
from observers.contacts.detector import ContactDetector

H = 0.005


def run_detector(times, values, duration, **kwargs):
    """Feed a piecewise-constant residual signal (n = 1 joint) to a detector."""
    builder = DiagramBuilder()
    signal = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, np.array(values).T)))
    detector = builder.AddSystem(ContactDetector(1, H, **kwargs))
    builder.Connect(signal.get_output_port(), detector.residuals_port)
    logs = {name: LogVectorOutput(detector.GetOutputPort(name), builder, H)
            for name in ("contact", "detection_time", "fired_channels")}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return {name: log.FindLog(context).data().T for name, log in logs.items()} | {
        "t": logs["contact"].FindLog(context).sample_times()}


def residual(t_on, t_off, level, channel=6, base=0.01):
    """A residual of 7 channels: noise-free base level, one channel stepping to ``level``."""
    times = [0.0, t_on, t_off, 10.0]
    values = [np.full(7, base) for _ in times]
    values[1] = values[1].copy()
    values[1][channel] = level
    return times, values


def test_a_step_is_detected_after_the_minimum_duration_and_released_with_hysteresis():
    thresholds = np.r_[np.zeros(3), np.full(4, 1.0)]
    times, values = residual(0.5, 1.0, 3.0)
    out = run_detector(times, values, 1.5, thresholds=thresholds, min_duration=0.02)
    t, flag = out["t"], out["contact"][:, 0]
    detected = out["detection_time"][-1, 0]
    # Above from 0.5 s; raised once it has been above for 20 ms (4 samples, counting the first).
    assert 0.5 + 0.02 - H <= detected <= 0.5 + 0.02 + H
    # Logs see a discrete update one period later.
    assert t[np.argmax(flag > 0)] == pytest.approx(detected + H)
    released = t[np.flatnonzero(flag > 0)[-1] + 1] - H
    assert 1.0 + 0.02 - H <= released <= 1.0 + 0.02 + H
    np.testing.assert_array_equal(out["fired_channels"][-1], [0, 0, 0, 0, 0, 0, 1])


def test_a_short_spike_and_a_level_between_release_and_threshold():
    thresholds = np.r_[np.zeros(3), np.full(4, 1.0)]
    times, values = residual(0.5, 0.5 + H, 5.0)  # one sample above
    assert run_detector(times, values, 1.0, thresholds=thresholds, min_duration=0.02)["contact"].max() == 0
    # Up, then down to 0.7 of the threshold: above the release level, the flag stays up.
    times = [0.0, 0.5, 0.7, 10.0]
    values = [np.full(7, 0.01), np.r_[np.zeros(6), 3.0], np.r_[np.zeros(6), 0.7], np.full(7, 0.01)]
    flag = run_detector(times, values, 1.5, thresholds=thresholds, min_duration=0.02)["contact"][:, 0]
    assert flag[-1] == 1.0


def test_calibrated_thresholds_are_a_multiple_of_the_noise():
    rng = np.random.default_rng(0)
    times = np.arange(0.0, 3.0, H)
    values = 0.1 * rng.normal(size=(len(times), 7))
    builder = DiagramBuilder()
    signal = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, values.T)))
    detector = builder.AddSystem(ContactDetector(1, H, calibration_window=(0.5, 2.0), threshold_multiple=10.0))
    builder.Connect(signal.get_output_port(), detector.residuals_port)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(2.9)
    context = detector.GetMyContextFromRoot(simulator.get_context())
    window = (times >= 0.5 - 1e-9) & (times < 2.0 - 1e-9)
    expected = np.r_[np.zeros(3), 10 * np.sqrt(np.mean(values[window, 3:] ** 2, axis=0))]
    np.testing.assert_allclose(detector.thresholds_port.Eval(context), expected, rtol=1e-9)
    assert detector.contact_port.Eval(context)[0] == 0  # 10 sigma of Gaussian noise: no alarm


def test_bad_detector_settings_are_rejected():
    with pytest.raises(ValueError, match="thresholds"):
        ContactDetector(1, H, thresholds=np.zeros(7))
    with pytest.raises(ValueError, match="calibration_window"):
        ContactDetector(1, H, calibration_window=(2.0, 1.0))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_no_false_alarm_in_30_s_of_motion_with_paper_noise(seed):
    """Decoupled centroid-joints residuals do not read the base linear velocity,
    so the true one is used here to save the Kalman filter's time."""
    s = load_scenario("diagrams/scenarios/paper_fig5.yaml")
    moves = []
    for k in range(6):
        moves.append(JointMotionConfig(1, 1.0 + 5 * k, 30 * (-1) ** k, 12, 24))
        moves.append(JointMotionConfig(4, 1.5 + 5 * k, -20 * (-1) ** k, 10, 20))
    s = dataclasses.replace(s, duration=30.0, random_seed=seed, contacts=[], estimates=[], isolator=None,
                            base_velocity="truth", joint_motions=moves, log_period=0.01)
    m = compute_metrics(simulate(s))
    assert m["detection"]["false_alarms"] == 0, m["detection"]["false_alarm_times"]
