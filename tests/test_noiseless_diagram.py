"""Noiseless diagrams: residuals are the filtered true external force (eqs. 6, 21).

The ground truth is Drake's own ``CalcGeneralizedForces`` of the applied
spatial force (``ExternalGeneralizedForce``), passed through Drake's
``FirstOrderLowPassFilter`` with the observer's time constants, integrated
in the same simulation.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder

from diagrams.build import add_scenario, build_diagram, simulate
from diagrams.systems.robot import make_orbital_plant
from diagrams.config.scenario import ContactConfig, EstimateConfig, ObserverConfig, Scenario
from observers import CentroidJointsObserver, ObserverGains

GAINS = ObserverGains(force=30.0, moment=30.0, joints=30.0)
FORCE = [-10.0, 5.0, 8.0]
START, END = 0.5, 1.5


def contact_scenario(model, q0_deg, body, point, force_only=False, force=FORCE, sample_rate=0.0,
                     duration=2.0):
    observers = [ObserverConfig("base_joints", "base_joints", GAINS),
                 ObserverConfig("centroid_joints", "centroid_joints", GAINS)]
    estimates = [EstimateConfig(f"{o.name}_{res}", o.name, res, force_only, body, list(point))
                 for o in observers for res in ("all", "decoupled")]
    return Scenario(model=model, duration=duration, sample_rate=sample_rate,
                    initial_joint_positions_deg=list(q0_deg),
                    contacts=[ContactConfig(body, list(point), list(force), [0, 0, 0], START, END)],
                    observers=observers, estimates=estimates)


# A 3-joint arm cannot observe a full wrench on link 2 from the decoupled
# residuals (3 moment + 2 useful joint rows): its estimates take the force
# only (eq. 27). Its 40 kg base also moves fast under the paper's force,
# and the residuals, filtered versions of J(q(t))^T F, lag the map at the
# current configuration; a tenth of the force keeps that lag below 1%.
SMALL_FORCE = [0.1 * f for f in FORCE]
CASES = {
    "paper_link7_tip": ("paper_robot", [-3, 30, 0, 130, 0, -60, 0], "link7", [0, 0, 0], False, FORCE),
    "paper_link4_mid": ("paper_robot", [0, 40, 0, 110, 0, 45, 0], "link4", [0.06, 0, 0.65], False, FORCE),
    "three_link_link2": ("three_link_robot", [20, -40, 30], "link2", [0.035, 0, 0.2], True, SMALL_FORCE),
}


@pytest.fixture(scope="module")
def contact_runs():
    return {}


def run_case(contact_runs, name):
    if name not in contact_runs:
        contact_runs[name] = simulate(contact_scenario(*CASES[name]), ground_truth=True)
    return contact_runs[name]


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_residuals_are_the_filtered_true_generalized_force(contact_runs, case):
    result = run_case(contact_runs, case)
    for observer in ("base_joints", "centroid_joints"):
        residuals = result[f"{observer}_residuals"]
        expected = result[f"{observer}_filtered_truth"]
        peak = np.abs(expected).max(axis=0)
        error = np.abs(residuals - expected).max(axis=0)
        # 1% of each channel's own peak; channels the contact cannot excite
        # (peak ~ 0) must stay at the integrator's noise floor.
        assert np.all(error <= 0.01 * peak + 1e-6 * peak.max()), (observer, error, peak)
        applied = np.linalg.norm(result.scenario.contacts[0].force)
        assert peak[:3].max() > 0.5 * applied  # the contact did excite the residuals


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_every_estimate_converges_to_the_true_wrench(contact_runs, case):
    result = run_case(contact_runs, case)
    t = result.t
    settled = (t >= START + 5 / 30.0) & (t < END)
    true = result["true_wrench"][settled]
    f_norm = np.linalg.norm(result.scenario.contacts[0].force)
    for e in result.scenario.estimates:
        est = result[e.name][settled]
        assert np.linalg.norm(est[:, :3] - true[:, :3], axis=1).max() <= 0.01 * f_norm, e.name
        # No torque is applied: the moment about the contact point is zero.
        assert np.linalg.norm(est[:, 3:], axis=1).max() <= 0.01 * f_norm * 1.0, e.name


@pytest.mark.slow
def test_free_floating_motion_conserves_momentum_and_keeps_residuals_quiet(contact_runs):
    """No base control, large joint motion, no contact.

    Bound: with runge_kutta5 at accuracy 1e-8, the plant's spatial momentum
    about the world origin (zero at the start) stays below 1e-5 N s and
    1e-5 N m s, while the base alone carries up to ~200 N s (measured:
    8e-7 and 1.3e-6).
    """
    q0 = [-3, 30, 0, 130, 0, -60, 0]
    targets = [37, -20, 50, 80, 60, -10, 90]
    s = contact_scenario("paper_robot", q0, "link7", [0, 0, 0], duration=2.0)
    s = dataclasses.replace(s, contacts=[], joint_targets_deg=targets, log_period=0.01,
                            base_control=dataclasses.replace(s.base_control, mode="none"),
                            simulator=SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-8,
                                                      max_step_size=0.01))
    result = simulate(s)
    plant, robot = make_orbital_plant("paper_robot")
    context = plant.CreateDefaultContext()
    linear, angular, base_momentum, excursion = [], [], 0.0, 0.0
    q_start = np.radians(q0)
    for x in result["robot_state"]:
        plant.SetPositionsAndVelocities(context, robot.instance, x)
        h = plant.CalcSpatialMomentumInWorldAboutPoint(context, np.zeros(3))
        linear.append(np.linalg.norm(h.translational()))
        angular.append(np.linalg.norm(h.rotational()))
        v_base = plant.EvalBodySpatialVelocityInWorld(context, robot.base).translational()
        base_momentum = max(base_momentum, robot.base.default_mass() * np.linalg.norm(v_base))
        q = np.array([j.get_angle(context) for j in robot.joints])
        excursion = max(excursion, np.abs(q - q_start).max())
    assert np.degrees(excursion) > 60  # the motion is large
    assert base_momentum > 100.0  # and the base really is pushed around
    assert max(linear) < 1e-5 and max(angular) < 1e-5, (max(linear), max(angular))

    reference = run_case(contact_runs, "paper_link7_tip")
    for observer in ("base_joints", "centroid_joints"):
        quiet = np.abs(result[f"{observer}_residuals"]).max(axis=0)
        contact_peak = np.abs(reference[f"{observer}_residuals"]).max()
        assert quiet.max() < 0.01 * contact_peak, (observer, quiet.max(), contact_peak)


def test_swapping_the_observer_kind_needs_no_other_change():
    s = contact_scenario("paper_robot", [-3, 30, 0, 130, 0, -60, 0], "link7", [0, 0, 0],
                         sample_rate=200.0, duration=1.6)
    swapped = dataclasses.replace(s, observers=[
        dataclasses.replace(o, kind={"base_joints": "centroid_joints",
                                     "centroid_joints": "base_joints"}[o.kind]) for o in s.observers])
    result = simulate(swapped)
    settled = (result.t >= START + 5 / 30.0) & (result.t < END)
    for e in swapped.estimates:
        error = np.linalg.norm(result[e.name][settled, :3] - FORCE, axis=1)
        assert error.max() <= 0.01 * np.linalg.norm(FORCE), e.name
    assert type(build_diagram(swapped).observers["base_joints"]) is CentroidJointsObserver


def test_sampled_observer_has_no_hold_ripple():
    """200 Hz holds, contact-free motion: the naive continuous observer saws by
    about K |beta| h within each sample; ours is constant between samples,
    follows the discrete recursion exactly, and stays within its bound."""
    h, K = 1 / 200.0, 30.0
    s = contact_scenario("paper_robot", [-3, 30, 0, 130, 0, -60, 0], "link7", [0, 0, 0],
                         sample_rate=200.0, duration=1.0)
    s = dataclasses.replace(s, contacts=[], estimates=[], log_period=h / 8,
                            joint_targets_deg=[20, 10, 30, 100, 30, -30, 40],
                            observers=[ObserverConfig("ours", "centroid_joints", GAINS)])
    builder = DiagramBuilder()
    built = add_scenario(builder, s)
    naive = builder.AddSystem(CentroidJointsObserver(built.plant, built.robot, GAINS,
                                                     sample_period=0.0, dynamics=built.dynamics))
    naive.set_name("naive")
    built.measurements.connect_observer(builder, naive)
    built.add_log(builder, "naive_residuals", naive.residuals_port)
    ours = built.observers["ours"]
    built.add_log(builder, "ours_momentum", ours.momentum_port)
    built.add_log(builder, "ours_momentum_rate", ours.momentum_rate_port)
    built.diagram = builder.Build()
    result = simulate(s, built=built)

    # Log sample j sits at j h/8; the value logged at t_k is the one before the
    # update at t_k, so samples 8(k-1)+1 ... 8k share the k-th interval.
    def per_interval(signal):
        return signal[1:1 + 8 * ((len(signal) - 1) // 8)].reshape(-1, 8, signal.shape[1])

    r_ours = per_interval(result["ours_residuals"])
    r_naive = per_interval(result["naive_residuals"])
    beta = per_interval(result["ours_momentum_rate"])[:, 0]
    p = per_interval(result["ours_momentum"])[:, 0]
    naive_ripple = np.ptp(r_naive, axis=1).max(axis=0)
    assert np.all(np.ptp(r_ours, axis=1) == 0.0)  # constant between samples
    # The naive ripple is K |beta + r| h; beta dominates.
    channel = np.argmax(np.abs(beta).max(axis=0))
    assert naive_ripple[channel] >= 0.5 * K * h * np.abs(beta[:, channel]).max()
    # Discrete recursion r_{k+1} = (1 - K h) r_k + K (p_{k+1} - p_k - beta_k h).
    r = r_ours[:, 0]
    step_error = p[1:] - p[:-1] - beta[:-1] * h
    np.testing.assert_allclose(r[1:], (1 - K * h) * r[:-1] + K * step_error,
                               atol=1e-9 * np.abs(r).max() + 1e-12)
    bound = np.abs(step_error).max(axis=0) / h  # ~ max|dbeta/dt| h / 2
    assert np.all(np.abs(r).max(axis=0) <= bound + 1e-12)
    assert np.abs(r).max() < 0.1 * naive_ripple.max()


def test_an_estimate_whose_map_is_rank_deficient_is_flagged_not_valid():
    """The base-joints decoupled rows see a wrench on link 1 only through joint 1 and the
    base moment: rank 3 of 6, condition number inf, ``valid`` 0 all run long; the same
    observer's estimate at the end-effector (condition 4.3) stays valid. Both are logged."""
    from pathlib import Path

    from diagrams.views.outputs import compute_metrics
    from diagrams.config.loading import load_scenario

    text = (Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "smoke.yaml").read_text() + (
        "  - {name: bj_link1, observer: base_joints, residuals: decoupled, body: link1, point: [0, 0, 0.1]}\n"
        "  - {name: bj_decoupled, observer: base_joints, residuals: decoupled, body: link7, point: [0, 0, 0]}\n")
    r = simulate(load_scenario(data=text))
    assert np.all(np.isinf(r["bj_link1_condition_number"])) and np.all(r["bj_link1_valid"] == 0)
    assert np.all(r["bj_decoupled_condition_number"] < 10) and np.all(r["bj_decoupled_valid"] == 1)
    m = compute_metrics(r)["estimates"]
    assert m["bj_link1"]["samples_not_valid"] == len(r.t) and m["bj_decoupled"]["samples_not_valid"] == 0
    assert m["bj_decoupled"]["max_condition_number"] == r["bj_decoupled_condition_number"].max()


def test_an_estimate_away_from_the_contact_is_scored_against_the_moment_about_its_own_point():
    """Noiseless, true velocity: the all-residual estimate at a point 10 cm from the contact
    converges to ``[f; m + (p_c - p) x f]``, and the metrics score it against that, not
    against the moment about the contact point (1.2 N m away)."""
    from pathlib import Path

    from diagrams.views.analysis import true_wrench_about
    from diagrams.views.outputs import compute_metrics
    from diagrams.config.loading import load_scenario

    text = (Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "smoke.yaml").read_text() + (
        "  - {name: away, observer: base_joints, residuals: all, body: link7, point: [0.1, 0, 0]}\n")
    r = simulate(load_scenario(data=text))
    shifted = true_wrench_about(r, "link7", [0.1, 0, 0])
    at_contact = true_wrench_about(r, "link7", [0, 0, 0])
    np.testing.assert_array_equal(at_contact, r["true_wrench"])
    contact = (r.t >= 0.3) & (r.t < 0.7)
    lever = np.linalg.norm(shifted[contact, 3:] - r["true_wrench"][contact, 3:], axis=1)
    assert lever.min() > 1.1  # |(p_c - p) x f| for 0.1 m and a 14 N force at this pose
    m = compute_metrics(r)["estimates"]["away"]
    assert max(m["rms"][c] for c in ("mx", "my", "mz")) < 0.01 * lever.min()
    assert m["force_rms_norm"] < 0.01 * np.linalg.norm([-10, 5, 8])
