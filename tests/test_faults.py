"""Sensor faults: a camera outage through the contact (paper Sect. 6.3's remark)."""

import dataclasses

import numpy as np
import pytest

from diagrams.build import simulate
from diagrams.views.outputs import compute_metrics
from diagrams.config.loading import load_scenario
from diagrams.config.resolve import sensor_parameters
from diagrams.config.scenario import FAULT_KINDS, FaultConfig, ScenarioError
from messages import assert_names_field

COMPARISON = "diagrams/scenarios/paper_fig3_fig4.yaml"
OUTAGE = (1.5, 4.5)  # 3 s, spanning the contact at 2.5-3.5 s


@pytest.fixture(scope="module")
def runs():
    base = load_scenario(COMPARISON)
    outage = dataclasses.replace(base, faults=[FaultConfig("camera_outage", *OUTAGE)])
    return simulate(base), simulate(outage)


def rms_change(a, b, name, mask):
    return np.sqrt(np.mean(np.sum((a[name][mask, :3] - b[name][mask, :3]) ** 2, axis=1)))


@pytest.mark.slow
def test_camera_outage_leaves_the_centroid_decoupled_estimate_alone(runs):
    """The velocity estimate degrades without the camera; the centroid-joints decoupled
    estimate does not read it. The base-joints estimates do: they change with it. (Over
    3 s they even improve, because what hurts them is the jump at each camera update,
    not a slowly drifting velocity: the residuals see d/dt of the velocity error.)"""
    normal, outage = runs
    settled = (normal.t >= 2.5 + 5 / 30) & (normal.t < 3.5)
    m_normal = compute_metrics(normal)["estimates"]
    assert rms_change(outage, normal, "cj_decoupled", settled) < 0.02 * m_normal["cj_decoupled"]["force_rms_norm"]
    for name in ("bj_decoupled", "bj_all"):
        assert rms_change(outage, normal, name, settled) > 0.5 * m_normal[name]["force_rms_norm"], name
    error = {k: np.linalg.norm(r["kalman_velocity"] - r["true_base_linear_velocity"], axis=1)
             for k, r in (("normal", normal), ("outage", outage))}
    end = np.searchsorted(normal.t, OUTAGE[1] - 0.05)
    assert error["outage"][end] > 1.5 * error["normal"][end]


@pytest.mark.slow
def test_kalman_covariance_grows_during_the_outage_and_recovers(runs):
    normal, outage = runs
    variance = outage["kalman_velocity_covariance"][:, [0, 4, 8]].sum(axis=1)
    t = outage.t
    at = lambda time: variance[np.searchsorted(t, time)]  # noqa: E731
    assert at(4.45) > 2 * at(1.45)  # grows while the camera is out
    assert np.all(np.diff(variance[(t >= OUTAGE[0] + 0.01) & (t < OUTAGE[1])]) >= -1e-15)  # only predictions
    assert at(5.9) < 0.5 * at(4.45)  # and comes back once it sees again
    normal_variance = normal["kalman_velocity_covariance"][:, [0, 4, 8]].sum(axis=1)
    np.testing.assert_allclose(variance[t < OUTAGE[0]], normal_variance[t < OUTAGE[0]])


def test_unknown_fault_kind_is_rejected():
    with pytest.raises(ScenarioError) as refused:
        load_scenario(data="faults: [{kind: gremlins, start: 0.1, end: 0.2}]")
    assert_names_field(refused.value, "faults[0].kind", FAULT_KINDS)
    with pytest.raises(ScenarioError, match=r"faults\[0\]\.end: the window"):
        load_scenario(data="duration: 1.0\nfaults: [{kind: camera_outage, start: 0.5, end: 2.0}]")


NAN_START, NAN_END = 2.3, 2.35  # 50 ms, after the contact, in contact-free motion
TAU = 1 / 30.0


@pytest.fixture(scope="module")
def reference():
    s = dataclasses.replace(load_scenario(COMPARISON), duration=3.0, contacts=[
        dataclasses.replace(load_scenario(COMPARISON).contacts[0], start=1.0, end=1.8)])
    return s, simulate(s)


@pytest.mark.slow
@pytest.mark.parametrize("sensor, observer_input", [
    ("joint_encoders", True), ("joint_rates", True), ("gyro", True), ("joint_torques", True),
    ("accelerometer", False), ("camera", False), ("star_tracker", False)])
def test_nan_samples_for_50_ms_are_flagged_held_and_recovered(reference, sensor, observer_input):
    base, normal = reference
    s = dataclasses.replace(base, faults=[FaultConfig("nan", NAN_START, NAN_END, sensor=sensor, channel=0)])
    r = simulate(s)
    for name, signal in r.signals.items():
        if name == sensor:  # the faulty sensor's own log shows the fault
            continue
        if name.endswith("_condition_number"):  # inf while there is no map: documented, and flagged
            assert not np.any(np.isnan(signal)), f"NaN reached {name}"
            continue
        assert np.all(np.isfinite(signal)), f"NaN reached {name}"
    t = r.t
    during = (t > NAN_START + 0.006) & (t <= NAN_END)
    after = t > NAN_END + TAU
    for o in ("base_joints", "centroid_joints"):
        valid = r[f"{o}_valid"][:, 0]
        if observer_input:
            assert np.all(valid[during] == 0), (o, sensor)
            assert np.all(valid[after] == 1), (o, sensor)  # back within one time constant
        else:
            assert np.all(valid == 1)
        # Residuals back to the noise level: within the no-fault run's range over the same span.
        res, ref = r[f"{o}_residuals"], normal[f"{o}_residuals"]
        quiet = (t > NAN_END + 3 * TAU) & (t < 3.0)
        level = np.abs(ref[(t > 2.0) & (t < 3.0)]).max(axis=0)
        assert np.all(np.abs(res[quiet]).max(axis=0) <= 1.5 * level + 1e-9), (o, sensor)
    filters = {"accelerometer": "kalman_valid", "camera": "kalman_valid", "star_tracker": "mekf_valid",
               "gyro": "mekf_valid"}
    if sensor in filters:
        flag = r[filters[sensor]][:, 0]
        assert flag[during].min() == 0 and flag[t > NAN_END + 0.4].min() == 1


def test_a_frozen_encoder_is_flagged_only_while_frozen(reference):
    base, normal = reference
    assert normal["joint_encoders_frozen"].max() == 0  # noisy sensors never repeat by chance
    assert normal["gyro_frozen"].max() == 0 and normal["joint_rates_frozen"].max() == 0
    s = dataclasses.replace(base, faults=[FaultConfig("freeze", 2.0, 2.5, sensor="joint_encoders", channel=2)])
    r = simulate(s)
    t, flags = r.t, r["joint_encoders_frozen"]
    assert np.all(flags[(t > 2.0 + 0.03) & (t < 2.5), 2] == 1)  # within a few samples
    assert flags[:, [0, 1, 3, 4, 5, 6]].max() == 0  # only the frozen channel
    assert flags[t > 2.5 + 0.02, 2].max() == 0  # and released once it moves again
    assert np.all(r["centroid_joints_valid"] == 1)  # frozen data is finite: flagged, not an invalid input


def test_a_torque_spike_gives_the_exact_first_order_response(reference):
    """One spiked torque sample (5 N m on joint 1) changes only that joint's residual, by
    the discrete observer's exact response: -K h 5 at the next sample, then a factor
    (1 - K h) per sample. The plant never sees the measurement, so the run with the spike
    differs from the one without by that response alone."""
    base, normal = reference
    h, K, magnitude, start = 1 / base.sample_rate, 30.0, 5.0, 2.0
    s = dataclasses.replace(base, faults=[FaultConfig("spike", start, start + h / 2, sensor="joint_torques",
                                                      channel=0, magnitude=magnitude)])
    r = simulate(s)
    # The spiked sample [t, t + h) is integrated by t + h; that residual holds over the next
    # sample, and a log at t_k shows the outputs just before t_k.
    k0 = int(np.flatnonzero(np.isclose(r.t, start + 2 * h))[0])
    steps = np.arange(60)
    expected = -K * h * magnitude * (1 - K * h) ** steps
    for o in ("base_joints", "centroid_joints"):
        difference = r[f"{o}_residuals"] - normal[f"{o}_residuals"]
        np.testing.assert_allclose(difference[k0 + steps, 6], expected, rtol=0, atol=1e-12, err_msg=o)
        assert np.abs(difference[:k0]).max() == 0.0  # nothing before
        others = np.delete(difference, 6, axis=1)
        assert np.abs(others).max() < 1e-12, o  # and no other channel
        assert np.all(r[f"{o}_valid"] == 1)  # a spike is finite: it is not flagged as a bad input


def test_a_failed_torque_sensor_shows_as_the_missing_torque(reference):
    """A torque sensor that reads zero hides the motor's torque from the observers: that
    joint's residual takes up the missing torque (eq. 6; for eq. 21 too, W's joint block
    being the identity) by the discrete observer's exact recursion
    ``d_{k+1} = (1 - K h) d_k + K h tau_k``, and no other channel moves. The missing
    measurement is the command plus the sensor's uniform noise, at most sqrt(3) sigma,
    and the recursion's gains sum to one: that bounds the difference."""
    base, normal = reference
    h, K, start, end, joint = 1 / base.sample_rate, 30.0, 2.0, 2.6, 3
    s = dataclasses.replace(base, faults=[FaultConfig("failure", start, end, sensor="joint_torques", channel=joint)])
    r = simulate(s)
    t, command = r.t, r["joint_torques"][:, joint]  # logs at t_k: what held over the sample before
    expected = np.zeros(len(t))
    for k in range(1, len(t)):
        missing = command[k] if start <= t[k - 1] < end else 0.0  # the sample [t_k-1, t_k)
        expected[k] = (1 - K * h) * expected[k - 1] + K * h * missing
    expected = np.concatenate([[0.0], expected[:-1]])  # a residual shows a sample after its input
    noise_bound = np.sqrt(3) * sensor_parameters(base).joint_torques.sigma
    assert np.abs(expected).max() > 10 * noise_bound  # a real torque to find
    for o in ("base_joints", "centroid_joints"):
        difference = r[f"{o}_residuals"] - normal[f"{o}_residuals"]
        np.testing.assert_allclose(difference[:, 6 + joint], expected, rtol=0, atol=noise_bound, err_msg=o)
        assert np.all(difference[t <= start + h, 6 + joint] == 0)
        assert np.abs(np.delete(difference, 6 + joint, axis=1)).max() < 1e-9, o
