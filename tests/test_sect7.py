"""Paper Sect. 7 (OOS-Sim experiments) as simulated scenarios: the satellite-arm model, its
controller, the known-force experiment with and without model errors, the matrix update
period, and the consecutive-contacts experiment."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from diagrams.build import simulate
from diagrams.systems.contact_forces import JointTorqueError
from diagrams.views.analysis import true_wrench_in_frame
from diagrams.views.outputs import compute_metrics
from diagrams.systems.robot import make_orbital_plant
from diagrams.config.loading import load_scenario
from diagrams.config.scenario import (CONTACT_FRAMES, CONTACT_PROFILES, ESTIMATE_FRAMES, ScenarioError,
                                      with_contacts_moved)
from messages import assert_names_field
from models import chain
from observers import FreeFloatingDynamics
from observers.dynamics import contact_map

from oracle import PinocchioRobot

pytestmark = pytest.mark.slow  # the Sect. 7 scenarios at 1 kHz, 8-10 s each: deselect with -m 'not slow'


def _dh(d, a, alpha, q):
    """Standard DH transform Rz(q) Tz(d) Tx(a) Rx(alpha), written out independently."""
    cq, sq, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array([[cq, -sq * ca, sq * sa, a * cq], [sq, cq * ca, -cq * sa, a * sq],
                     [0, sa, ca, d], [0, 0, 0, 1.0]])


@pytest.fixture(scope="module")
def lwr():
    plant, robot = make_orbital_plant("lwr_satellite")
    return plant, robot, plant.CreateDefaultContext()


def test_satellite_arm_totals_match_the_declared_parameters(lwr):
    plant, robot, context = lwr
    links, tip, base = chain.LWR_LINKS, chain.LWR_TIP, chain.LWR_SATELLITE_BASE
    # Paper Sect. 7: 150 kg satellite, diag(21.8, 15.0, 18.88) kg m^2.
    assert base.mass == 150.0 and base.inertia == (21.8, 15.0, 18.88)
    M_base = robot.base.default_spatial_inertia()
    assert M_base.get_mass() == 150.0
    np.testing.assert_allclose(M_base.CalcRotationalInertia().CopyToFullMatrix3(), np.diag(base.inertia), atol=1e-12)
    # The box edges reproduce the inertias (a uniform box of 150 kg).
    a, b, c = base.size
    np.testing.assert_allclose([150 * (b * b + c * c) / 12, 150 * (a * a + c * c) / 12, 150 * (a * a + b * b) / 12],
                               base.inertia, rtol=1e-5)
    # Gaz et al. (2014) link masses 4, 4, 3, 2.7, 1.7, 1.8, 0.3 kg, plus the payload.
    assert [l.mass for l in links] == [4.0, 4.0, 3.0, 2.7, 1.7, 1.8, 0.3]
    total = base.mass + sum(l.mass for l in links) + tip.mass
    assert plant.CalcTotalMass(context) == pytest.approx(total, abs=1e-12)
    # System CM at a bent configuration, by independent DH forward kinematics.
    q = np.radians([10, 40, -20, 60, 30, 105, 90])
    for joint, angle in zip(robot.joints, q):
        joint.set_angle(context, angle)
    T = np.eye(4)
    T[:3, 3] = chain.LWR_MOUNT
    moment = np.zeros(3)
    for i, (link, angle) in enumerate(zip(links, q)):
        T = T @ _dh(link.d, link.a, link.alpha, angle)
        moment += link.mass * (T @ np.r_[link.com, 1.0])[:3]
        if i == len(links) - 1:
            moment += tip.mass * (T @ np.r_[tip.com, 1.0])[:3]
            ee = (T @ np.r_[tip.ee, 1.0])[:3]
            R_ee = T[:3, :3]
    np.testing.assert_allclose(plant.CalcCenterOfMassPositionInWorld(context), moment / total, atol=1e-12)
    X = plant.CalcRelativeTransform(context, plant.world_frame(), robot.ee_frame)
    np.testing.assert_allclose(X.translation(), ee, atol=1e-12)
    np.testing.assert_allclose(X.rotation().matrix(), R_ee, atol=1e-12)


def test_satellite_arm_dynamics_match_pinocchio(lwr, rng):
    plant, robot, _ = lwr
    dynamics, oracle = FreeFloatingDynamics(plant, robot), PinocchioRobot("lwr_satellite")
    for _ in range(3):
        q = rng.uniform(-2, 2, 7)
        M = dynamics.mass_matrix(q)
        np.testing.assert_allclose(M, oracle.mass_matrix(q), atol=1e-10 * np.abs(M).max())


# -- Sect. 7.1: known force ------------------------------------------------------------

SCENARIOS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios"
F_STEP = 8.373  # N, paper Sect. 7.1
STEP_START, STEP_END, DURATION = 0.3, 1.3, 1.5


def known_force(**changes):
    """The shipped known-force scenario, shortened: the mass sits in the container
    from 0.3 s to 1.3 s (the lay-down impact kept), 1.5 s in all."""
    s = with_contacts_moved(load_scenario(SCENARIOS / "paper_sect7_known_force.yaml"),
                            {0: (STEP_START, STEP_END), 1: STEP_START}, DURATION)
    return dataclasses.replace(s, **changes)


@pytest.fixture(scope="module")
def runs():
    return {}


def run(runs, name, **changes):
    if name not in runs:
        runs[name] = simulate(known_force(**changes))
    return runs[name]


def settled(result):
    t = result.t
    return (t >= STEP_START + 5 / 30.0) & (t < STEP_END)


def test_known_force_is_reconstructed_by_both_observers_with_all_and_decoupled_residuals(runs):
    result = run(runs, "exact", model_error=None)
    metrics = compute_metrics(result)
    window = settled(result)
    true_ee = true_wrench_in_frame(result, "end_effector")[window]
    # At q0 the end-effector y axis points down (the paper's footnote 3): the step is mostly +y in E.
    assert true_ee[:, 1].mean() > 0.95 * F_STEP
    for name in ("bj_all", "bj_decoupled", "cj_all", "cj_decoupled"):
        entry = metrics["estimates"][name]
        # The paper-grade torque sensors (uniform, 0.2 N m at 1 kHz) are the only error source
        # with the exact model; 3% of the step is the requirement.
        assert entry["force_rms_relative"] < 0.03, (name, entry["force_rms_relative"])
        est_ee = result[f"{name}_in_end_effector"][window]
        rms_ee = np.sqrt(np.mean(np.sum((est_ee[:, :3] - true_ee[:, :3]) ** 2, axis=1)))
        assert rms_ee < 0.03 * F_STEP, (name, rms_ee)


def test_the_system_cm_is_held_like_a_critically_damped_mass_spring(runs):
    """m r_c'' = f_ext + f_b is linear, and f_b = kp (r_c0 - r_c) - kd r_c' (ref. 27's CM
    control) makes it a critically damped oscillator at cm_frequency_hz: under the step
    (world -z) the CM's z follows the closed form; the free robot would drift F t^2 / 2m."""
    from diagrams.views.analysis import analysis_plant

    result = run(runs, "exact", model_error=None)
    s = result.scenario
    assert s.base_control.cm_frequency_hz == 0.2 and s.base_control.damping_ratio == 1.0
    plant, robot = analysis_plant(s.model)
    context = plant.CreateDefaultContext()
    z = []
    for state in result["robot_state"]:
        plant.SetPositionsAndVelocities(context, robot.instance, state)
        z.append(plant.CalcCenterOfMassPositionInWorld(context)[2])
    z = np.array(z) - z[0]
    m, w = plant.CalcTotalMass(context), 2 * np.pi * 0.2
    tau = np.clip(result.t - STEP_START, 0.0, None)
    expected = -F_STEP / (m * w * w) * (1 - (1 + w * tau) * np.exp(-w * tau))
    during = result.t <= STEP_END
    # 1% of the displacement: the base force acts on measurements one 1 ms sample old
    # (w h ~ 1e-3) and is held for a sample; the lay-down impact is horizontal.
    np.testing.assert_allclose(z[during], expected[during], atol=0.01 * np.abs(expected[during]).max())
    assert abs(z[during][-1]) < 0.5 * F_STEP * (STEP_END - STEP_START) ** 2 / (2 * m)


def test_matrices_every_5_ms_change_the_estimate_by_less_than_2_percent(runs):
    five = run(runs, "exact", model_error=None)
    one = run(runs, "exact_1ms", model_error=None, dynamics_period=0.001)
    assert five.scenario.dynamics_period == 0.005 and five.scenario.sample_rate == 1000.0
    window = settled(five)
    for name in ("bj_all", "bj_decoupled", "cj_all", "cj_decoupled"):
        # Same seed, same noise: the difference is the 5 ms latching of M(q) alone.
        change = np.linalg.norm(five[name][window, :3] - one[name][window, :3], axis=1).max()
        assert change < 0.02 * F_STEP, (name, change)
        assert change > 0.0  # the latching did change the matrices


def predicted_bias(result, name, torque_error):
    """Force error the unmodelled joint torques cause, from the contact map (eqs. 22-25):
    the least squares of the rows an estimate uses applied to [0; 0; tau_err(q)]."""
    from diagrams.views.analysis import analysis_plant

    plant, robot = analysis_plant(result.scenario.model)
    dynamics = FreeFloatingDynamics(plant, robot)
    e = next(e for e in result.scenario.estimates if e.name == name)
    coordinates = next(o.kind for o in result.scenario.observers if o.name == e.observer)
    window = np.flatnonzero(settled(result))
    state = result["robot_state"][window[len(window) // 2]]
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, robot.instance, state)
    q = np.array([j.get_angle(context) for j in robot.joints])
    R_WB = plant.EvalBodyPoseInWorld(context, robot.base).rotation().matrix()
    A = contact_map(dynamics, q, robot.ee_frame.body(), np.zeros(3), coordinates)
    rows = slice(0, 6 + 7) if e.residuals == "all" else slice(3, 6 + 7)
    delta = np.r_[np.zeros(6), torque_error.joint_torques(q)]
    return R_WB @ (np.linalg.pinv(A[rows]) @ delta[rows])[:3]


def test_joint_torque_model_error_hurts_decoupled_estimates_more_than_all(runs):
    exact = run(runs, "exact", model_error=None)
    wrong = run(runs, "torque_error")
    error = wrong.scenario.model_error.joint_torque_error
    assert error.gravity_fraction == 0.01  # the shipped size: 1% of the arm's gravity torques in 1 g
    plant, robot = make_orbital_plant("lwr_satellite")
    torque_error = JointTorqueError(plant, robot, error.gravity_fraction, error.gravity)
    window = settled(exact)
    metrics = compute_metrics(wrong)
    for observer in ("bj", "cj"):
        growth, predicted = {}, {}
        for residuals in ("all", "decoupled"):
            name = f"{observer}_{residuals}"
            shift = (wrong[name][window, :3] - exact[name][window, :3]).mean(axis=0)
            growth[residuals], predicted[residuals] = shift, predicted_bias(wrong, name, torque_error)
            # The residuals converge to the true generalized force plus tau_err, so the shift is
            # the map's least-squares image of tau_err; 10% covers the arm's deflection under the
            # step (mm) and the noise left in a 0.83 s mean.
            np.testing.assert_allclose(shift, predicted[residuals], atol=0.1 * np.linalg.norm(predicted[residuals]))
        # The paper's finding (Sect. 7.1): the decoupled estimate loses accuracy, the force rows
        # protect the "all" one. Margin: the maps predict a ratio above 10 for this arm and
        # configuration; we ask for 5.
        assert np.linalg.norm(predicted["decoupled"]) > 10 * np.linalg.norm(predicted["all"])
        assert np.linalg.norm(growth["decoupled"]) > 5 * np.linalg.norm(growth["all"])
        ratio = metrics["residual_sets"][{"bj": "base_joints", "cj": "centroid_joints"}[observer]]
        assert ratio["decoupled_over_all"] > 5


def test_model_error_changes_the_observers_model_not_the_plant():
    from diagrams.build import build_diagram

    s = known_force(model_error=dataclasses.replace(
        load_scenario(SCENARIOS / "paper_sect7_known_force.yaml").model_error,
        mass_scale=[1.1] * 7, inertia_scale=[0.9] * 7, com_offset=[0.0, 0.01, 0.0]))
    built = build_diagram(s)
    plant = built.plant
    # The observers' model is the plant's tree with its own inertias, in every context it makes.
    assert built.observer_dynamics.plant is plant
    model_context = built.observer_dynamics.new_plant_context()
    for i in range(1, 8):
        body = plant.GetBodyByName(f"link{i}")
        true, wrong = body.default_spatial_inertia(), body.CalcSpatialInertiaInBodyFrame(model_context)
        assert wrong.get_mass() == pytest.approx(1.1 * true.get_mass())
        np.testing.assert_allclose(wrong.get_com(), true.get_com() + [0, 0.01, 0], atol=1e-12)
        I_true = true.Shift(true.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        I_wrong = wrong.Shift(wrong.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(I_wrong, 0.9 * I_true, atol=1e-12)
    for observer in built.observers.values():
        assert observer.dynamics is built.observer_dynamics


@pytest.mark.parametrize("yaml, message", [
    ("dynamics_period: 0.0025", r"dynamics_period: must be a positive multiple of the sample period"),
    ("dynamics_period: -1", r"dynamics_period: must be >= 0"),
    ("model_error: {mass_scale: [1, 1]}", r"model_error.mass_scale: model 'lwr_satellite' has 7 links"),
    ("model_error: {inertia_scale: [1, 1, 1, 1, 1, 1, 0]}", r"model_error.inertia_scale\[6\]: must be a positive"),
    ("model_error: {joint_torque_error: {gravity_fraction: -0.1}}", r"gravity_fraction: must be >= 0"),
    ("cartesian_impedance: {frequency_hz: 0}", r"cartesian_impedance.frequency_hz: must be a positive"),
])
def test_bad_sect7_fields_name_the_field(yaml, message):
    text = (SCENARIOS / "paper_sect7_known_force.yaml").read_text()
    text = "\n".join(line for line in text.splitlines()
                     if not line.startswith(("dynamics_period", "cartesian_impedance", "model_error", "  joint_torque")))
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data=text + "\n" + yaml + "\n")


def test_contact_and_estimate_frames_are_checked():
    text = (SCENARIOS / "paper_sect7_impacts.yaml").read_text()
    for old, new, field, allowed in [
            ("frame: end_effector, profile", "frame: tool, profile", "contacts[0].frame", CONTACT_FRAMES),
            ("profile: half_sine", "profile: ramp", "contacts[0].profile", CONTACT_PROFILES),
            ("body: ee, frame: end_effector}", "body: ee, frame: ee}", "estimates[0].frame", ESTIMATE_FRAMES)]:
        with pytest.raises(ScenarioError) as refused:
            load_scenario(data=text.replace(old, new, 1))
        assert_names_field(refused.value, field, allowed)


# -- Sect. 7.2: consecutive contacts -------------------------------------------------------

def impacts():
    """The shipped impacts scenario, shortened: its two z impacts 0.5 s apart, then its
    two y impacts (the second 50 ms long, opposite), 3.4 s in all."""
    return with_contacts_moved(load_scenario(SCENARIOS / "paper_sect7_impacts.yaml"),
                               {0: 1.4, 1: 1.9, 3: 2.4, 4: 2.9}, 3.4)


def filtered_peak(gain: float, contact) -> float:
    """Peak of the first-order filtered profile (eq. 21, unit amplitude), exact discretization."""
    dt = 1e-5
    t = np.arange(0.0, contact.end - contact.start + 5 / gain, dt)
    u = np.where(t < contact.end - contact.start, np.sin(np.pi * t / (contact.end - contact.start)), 0.0)
    if contact.profile == "constant":
        u = np.where(t < contact.end - contact.start, 1.0, 0.0)
    a, y, peak = np.exp(-gain * dt), 0.0, 0.0
    for value in u:
        y = a * y + (1 - a) * value
        peak = max(peak, y)
    return peak


@pytest.fixture(scope="module")
def impacts_run():
    return simulate(impacts())


def test_every_impact_is_detected_in_time_and_released_before_the_next(impacts_run):
    result = impacts_run
    detection = compute_metrics(result)["detection"]
    assert detection["false_alarms"] == 0, detection["false_alarm_times"]
    contacts = result.scenario.contacts
    for k, (c, entry) in enumerate(zip(contacts, detection["contacts"])):
        assert entry["detected_at"] is not None, (k, entry)
        assert entry["delay_s"] <= 0.030, (k, entry)  # the 30 ms
        assert entry["released_at"] is not None and entry["released_at"] > c.end
        if k + 1 < len(contacts):  # a separate detection for the next contact
            assert entry["released_at"] < contacts[k + 1].start, (k, entry)


def test_fired_channels_are_the_ones_the_contact_map_predicts(impacts_run):
    from diagrams.views.analysis import analysis_plant

    result = impacts_run
    s = result.scenario
    plant, robot = analysis_plant(s.model)
    dynamics = FreeFloatingDynamics(plant, robot)
    context = plant.CreateDefaultContext()
    gains = s.observers[0].gains.diagonal(7)
    thresholds = result["detector_thresholds"][-1]
    detection = compute_metrics(result)["detection"]["contacts"]
    fired_by_axis = {}
    for c, entry in zip(s.contacts, detection):
        k = np.searchsorted(result.t, c.start)
        plant.SetPositionsAndVelocities(context, robot.instance, result["robot_state"][k])
        q = np.array([j.get_angle(context) for j in robot.joints])
        R_BE = plant.CalcRelativeTransform(context, robot.base.body_frame(), robot.ee_frame).rotation().matrix()
        Q = contact_map(dynamics, q, robot.ee_frame.body(), np.zeros(3), "centroid_joints") @ np.r_[
            R_BE @ np.asarray(c.force), np.zeros(3)]
        peak = np.abs(Q) * np.array([filtered_peak(g, c) for g in gains])
        fired = np.zeros(13, bool)
        fired[entry["fired_channels"]] = True
        # Thresholds are 10 times each channel's noise RMS, so noise moves a channel by
        # well under half a threshold: a channel the map drives past 1.5 thresholds must
        # fire, one it keeps under 0.5 thresholds must not.
        assert np.all(fired[peak > 1.5 * thresholds]), (c.force, peak / thresholds, entry["fired_channels"])
        assert not np.any(fired[peak < 0.5 * thresholds]), (c.force, peak / thresholds, entry["fired_channels"])
        axis = "z" if c.force[2] else "y"
        fired_by_axis.setdefault(axis, set()).update(entry["fired_channels"])
    # Both axes are excited and fire different residual channels.
    assert fired_by_axis["z"] and fired_by_axis["y"] and fired_by_axis["z"] != fired_by_axis["y"]


def test_cartesian_impedance_law_linearizes_to_its_documented_stiffness_and_damping(lwr):
    from diagrams.systems.controllers import CartesianImpedanceController, cartesian_impedance_gains, joint_pd_gains

    plant, robot, _ = lwr
    dynamics = FreeFloatingDynamics(plant, robot)
    q0 = np.radians([0, 40, 0, 60, 0, 110, 90])
    body, p = robot.ee_frame.body(), np.zeros(3)
    K, D = cartesian_impedance_gains(dynamics, q0, body, p, 2.0, 1.0)
    kp, kd = joint_pd_gains(dynamics, q0, 1.5, 1.0)
    controller = CartesianImpedanceController(dynamics, body, p, q0, K, D, kp, kd, period=0.001)
    context = controller.CreateDefaultContext()
    J = dynamics.point_jacobian(q0, body, p)[0:3, 6:]
    # K shaped by the apparent mass: J M*^-1 J^T K has the eigenvalues (2 pi 2 Hz)^2.
    from observers.dynamics import centroidal_terms

    M_star = centroidal_terms(dynamics.mass_matrix(q0)).M_star
    np.testing.assert_allclose(np.linalg.eigvals(J @ np.linalg.solve(M_star, J.T) @ K).real, (4 * np.pi) ** 2,
                               rtol=1e-9)

    def torque(q, qd):
        controller.joint_positions_port.FixValue(context, q)
        controller.joint_velocities_port.FixValue(context, qd)
        return controller.joint_torques_port.Eval(context)

    np.testing.assert_allclose(torque(q0, np.zeros(7)), 0.0, atol=1e-12)
    dq = 1e-6 * np.arange(1, 8)
    # First order in dq: -(J^T K J + Kp) dq; the residual is second order (1e-12 relative).
    np.testing.assert_allclose(torque(q0 + dq, np.zeros(7)), -(J.T @ K @ J + kp) @ dq, rtol=1e-4, atol=1e-10)
    qd = np.linspace(-0.1, 0.1, 7)
    np.testing.assert_allclose(torque(q0, qd), -(J.T @ D @ J + kd) @ qd, rtol=1e-12, atol=1e-12)
    # A NaN measurement: the last good command is held and valid drops.
    torque(q0 + dq, np.zeros(7))
    controller.latch(context)
    held = torque(np.full(7, np.nan), np.zeros(7))
    np.testing.assert_allclose(held, -(J.T @ K @ J + kp) @ dq, rtol=1e-4, atol=1e-10)
    assert controller.GetOutputPort("valid").Eval(context)[0] == 0.0


def test_latched_matrices_give_the_same_run_with_caching_disabled():
    """The latched joint angles and the blocks' kept matrices are cache-safe: a short
    known-force run is identical with Drake's caching off (narrow prerequisites, no stale value)."""
    from diagrams.build import build_diagram, make_simulator

    s = with_contacts_moved(load_scenario(SCENARIOS / "paper_sect7_known_force.yaml"),
                            {0: (0.01, 0.03)}, 0.03)
    logs = []
    for disable in (False, True):
        built = build_diagram(s)
        simulator = make_simulator(built)
        if disable:
            simulator.get_mutable_context().DisableCaching()
        simulator.Initialize()
        simulator.AdvanceTo(s.duration)
        context = simulator.get_context()
        logs.append({name: built.loggers[name].FindLog(context).data().copy()
                     for name in ("cj_all", "bj_decoupled", "centroid_joints_residuals", "base_joints_residuals")})
    for name, data in logs[0].items():
        np.testing.assert_allclose(logs[1][name], data, rtol=1e-9, atol=1e-12, err_msg=name)
