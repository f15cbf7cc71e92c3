"""The compiled kernels (``observers.kernels``) against their numpy twins, and a run of each backend.

Every kernel must give its twin's numbers to 1e-12 of their largest
magnitude, on the paper robot, a branched tree (``test_dynamics``) and a
generated 14-joint chain, at random configurations and velocities; the
pseudo-inverse also on rank-deficient and badly scaled matrices. The
diagram test runs the smoke scenario with each backend.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import observers.kernels as kernels
from observers import FreeFloatingDynamics
from observers.dynamics import (_mass_matrix_derivatives_numpy, centroid_contact_map,
                                centroid_contact_map_numpy, centroidal_terms, centroidal_terms_numpy)
from observers.momentum.base_joints_observer import base_joints_momentum, base_joints_momentum_numpy
from observers.momentum.centroid_joints_observer import (centroid_joints_momentum,
                                                         centroid_joints_momentum_numpy)
from observers.momentum.wrench_estimator import ROUND_OFF, pseudo_inverse_numpy

from test_dynamics import BRANCHED_URDF

ROOT = Path(__file__).resolve().parents[1]


def close(actual, expected, rtol=1e-12):
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * max(np.abs(expected).max(), 1e-300))


@pytest.fixture(scope="module", params=["paper_robot", "branched", "chain14"])
def dynamics(request):
    from diagrams.systems.robot import make_orbital_plant, orbital_plant_from_urdf

    if request.param == "paper_robot":
        return FreeFloatingDynamics(*make_orbital_plant("paper_robot"))
    if request.param == "branched":
        return FreeFloatingDynamics(*orbital_plant_from_urdf(BRANCHED_URDF))
    from models.chain import BaseSpec, LinkSpec, chain_urdf

    n = 14  # axes z, y, x, ... with lateral offsets, as the benchmark's chains
    links = [LinkSpec(0.3, 4.0 - 3.0 * k / n, (0.03, 0.03, 0.01), "zyx"[k % 3], 0.04) for k in range(n)]
    offsets = [(0.02 * ((k % 2) * 2 - 1), 0.01, 0.0) for k in range(n - 1)]
    urdf = chain_urdf("chain14", BaseSpec(300.0, (200.0, 150.0, 180.0), (1.0, 1.0, 1.0)), links,
                      (0.0, 0.0, 0.5), offsets)
    return FreeFloatingDynamics(*orbital_plant_from_urdf(urdf, "chain14"))


@pytest.fixture
def compiled(monkeypatch):
    monkeypatch.setattr(kernels, "BACKEND", "numba")


def test_the_backend_is_compiled_by_default():
    assert kernels.BACKEND == "numba" and kernels.compiled()


@pytest.mark.slow
def test_kernels_match_their_numpy_twins(dynamics, compiled, rng):
    n = dynamics.n
    tip = dynamics.robot.links[-1]
    for _ in range(4):
        q = rng.uniform(-np.pi, np.pi, n)
        workspace = dynamics.new_workspace()
        M = dynamics.mass_matrix(q, workspace)
        S, Ic = dynamics._tree.axes_and_composite_inertias(dynamics.plant, dynamics.set_q(q, workspace))
        tree = dynamics._tree
        dM_numpy = _mass_matrix_derivatives_numpy(S, Ic, tree)
        close(kernels.mass_matrix_derivatives(S, Ic, tree.phi_base, *tree.derivative_indices),
              dM_numpy)

        terms, reference = centroidal_terms(M, dM_numpy), centroidal_terms_numpy(M, dM_numpy)
        for field in dataclasses.fields(reference):
            close(np.asarray(getattr(terms, field.name)), np.asarray(getattr(reference, field.name)))

        nu = rng.normal(0, 0.2, 6 + n)
        c = dynamics.bias(q, nu, workspace)
        applied = rng.normal(0, 5, 6 + n)
        # Two forms of C^T nu: from M and dM/dq alone (kernel), and Mdot nu - c with Drake's bias
        for a, b in zip(base_joints_momentum(M, dM_numpy, nu, applied, lambda: 1 / 0),
                        base_joints_momentum_numpy(M, dM_numpy, nu, applied, c)):
            close(a, b)
        v_b, w_b, qdot = nu[:3], nu[3:6], nu[6:]
        f_b, m_b, tau = applied[:3], applied[3:6], applied[6:]
        for a, b in zip(centroid_joints_momentum(reference, v_b, w_b, qdot, f_b, m_b, tau),
                        centroid_joints_momentum_numpy(reference, v_b, w_b, qdot, f_b, m_b, tau)):
            close(a, b)

        A = dynamics.point_jacobian(q, tip, rng.normal(0, 0.05, 3), workspace).T
        close(centroid_contact_map(reference, A), centroid_contact_map_numpy(reference, A))
        for rows, columns in ((slice(0, None), slice(0, 6)), (slice(3, None), slice(0, 6)),
                              (slice(3, None), slice(0, 3))):
            pinv, condition = kernels.pseudo_inverse(A, rows.start, columns.stop, ROUND_OFF)  # the block of A
            pinv_numpy, condition_numpy = pseudo_inverse_numpy(A[rows, columns], ROUND_OFF)
            close(pinv, pinv_numpy)
            assert condition == pytest.approx(condition_numpy, rel=1e-12)


@pytest.mark.parametrize("case", ["zero column", "repeated column", "scaled 1e8", "zero", "wide"])
def test_pseudo_inverse_of_degenerate_matrices(case, rng):
    A = rng.normal(size=(4, 6) if case == "wide" else (10, 6))
    if case == "zero column":
        A[:, 2] = 0.0
    elif case == "repeated column":
        A[:, 4] = A[:, 1]
    elif case == "scaled 1e8":
        A[:, 0] *= 1e8
    else:
        A[:] = 0.0
    pinv, condition = kernels.pseudo_inverse(A, 0, A.shape[1], ROUND_OFF)
    pinv_numpy, condition_numpy = pseudo_inverse_numpy(A, ROUND_OFF)
    if case == "zero":
        assert not pinv.any() and condition == np.inf
        return
    # Round-off decides a repeated column's zero singular value: compare the weighted directions only.
    np.testing.assert_allclose(A @ pinv @ A, A, rtol=0, atol=1e-10 * np.abs(A).max())
    close(pinv, pinv_numpy, rtol=1e-10)
    assert (condition == np.inf) == (condition_numpy == np.inf)
    if case in ("scaled 1e8", "wide"):
        assert condition == pytest.approx(condition_numpy, rel=1e-9)


def test_a_run_gives_the_same_numbers_with_either_backend(monkeypatch):
    from diagrams.build import simulate
    from diagrams.config.loading import load_scenario

    scenario = load_scenario(ROOT / "diagrams" / "scenarios" / "smoke.yaml")
    runs = {}
    for backend in kernels.BACKENDS:
        monkeypatch.setattr(kernels, "BACKEND", backend)
        runs[backend] = simulate(scenario)
    for name in ("base_joints_residuals", "centroid_joints_residuals", "bj_all", "cj_decoupled",
                 "bj_all_condition_number", "cj_decoupled_condition_number"):
        close(runs["numba"][name], runs["numpy"][name])
    assert np.abs(runs["numpy"]["bj_all"]).max() > 1.0  # the contact was seen


@pytest.mark.parametrize("residuals, force_only", [("all", False), ("decoupled", False), ("decoupled", True)])
def test_wrench_estimate_matches_its_numpy_twin(residuals, force_only, rng):
    from diagrams.systems.robot import make_orbital_plant
    from observers import WrenchEstimator

    plant, robot = make_orbital_plant("paper_robot")
    estimator = WrenchEstimator(plant, robot.links[-1], np.zeros(3), residuals=residuals, force_only=force_only,
                                robot=robot)
    solver = rng.normal(size=(3 if force_only else 6, 10 if residuals == "decoupled" else 13))

    def estimate(r, quat):
        """The kernel writing into a dirty buffer longer than the wrench (as the estimate port's)."""
        out = np.full(14, 7.0)
        ok = kernels.wrench_estimate(solver, r, estimator._rows.start, quat, out)
        return out, ok

    for _ in range(5):
        r, quat = rng.normal(0, 3, 13), rng.normal(size=4)
        out, ok = estimate(r, quat)
        reference, ok_reference = estimator._wrenches_numpy(solver, r, quat)
        assert ok and ok_reference
        close(out[:12], reference)
        assert (out[12:] == 7.0).all()  # rows past the wrench are the caller's
    for bad in (0, 5, 12):  # a non-finite residual anywhere, used rows or not
        r = rng.normal(0, 3, 13)
        r[bad] = np.nan
        out, ok = estimate(r, quat)
        assert not ok and (out == 7.0).all()  # refused: nothing written
        assert not estimator._wrenches_numpy(solver, r, quat)[1]
    r = np.full(13, 1e300)  # finite, but its sum of squares overflows
    assert estimate(r, quat)[1]
    for quat in (np.zeros(4), np.array([1.0, np.inf, 0, 0])):
        assert not estimate(rng.normal(size=13), quat)[1]
        assert not estimator._wrenches_numpy(solver, rng.normal(size=13), quat)[1]


@pytest.mark.parametrize("finish", [True, False])
def test_filter_predictions_match_their_numpy_twins(finish, rng):
    """The MEKF's and the velocity filter's per-sample prediction (in place on their state) against
    their numpy twins, from random states and covariances, with a good and a non-finite IMU sample."""
    from observers.filters.attitude_mekf import mekf_propagate_numpy
    from observers.filters.base_velocity_kalman import (KalmanFilterParameters, _model, _rate_generators,
                                                        kalman_propagate_numpy)
    from observers.filters.kalman import RateDiscretization

    dt = 0.005
    for model in ("paper", "bias_estimating"):
        params = KalmanFilterParameters(camera_sigma=0.01, accelerometer_white_noise=1e-4,
                                        accelerometer_bias_random_walk=6e-5, model=model)
        n = params.size
        F, Qc, B = _model(params, 1 / 3)
        table = RateDiscretization(F, _rate_generators(n), Qc, dt, B).table
        for bad in (False, True):
            L = rng.normal(size=(n, n))
            state = [rng.normal(size=n), (L @ L.T).ravel(), rng.normal(size=6)]
            measured = rng.normal(0, 0.3, 6)
            if bad:
                measured[4] = np.nan
            outputs = [np.full(3, 7.0), np.full(9, 7.0)]
            copies = [[a.copy() for a in state + outputs] for _ in range(2)]
            oks = [f(*c[:3], measured, table, finish, *c[3:])
                   for f, c in zip((kernels.kalman_propagate, kalman_propagate_numpy), copies)]
            assert oks[0] == oks[1] == (not bad)
            for a, b in zip(*copies):
                close(a, b)
            if not finish:
                assert (copies[0][3] == 7.0).all() and (copies[0][4] == 7.0).all()
    for bad in (False, True):
        L = rng.normal(0, 1e-3, size=(6, 6))
        q = rng.normal(size=4)
        state = [q / np.linalg.norm(q), rng.normal(0, 1e-4, 3), (L @ L.T).ravel(), rng.normal(0, 0.02, 3)]
        measured = np.array([np.inf, 0.0, 0.0]) if bad else rng.normal(0, 0.05, 3)
        copies = [[a.copy() for a in state + [np.full(9, 7.0)]] for _ in range(2)]
        oks = [f(*c[:4], measured, dt, 1e-12, 1e-19, finish, c[4])
               for f, c in zip((kernels.mekf_propagate, mekf_propagate_numpy), copies)]
        assert oks[0] == oks[1] == (not bad)
        for a, b in zip(*copies):
            close(a, b)
        assert np.isclose(np.linalg.norm(copies[0][0]), 1.0, rtol=0, atol=1e-15 if finish else 1e-6)


@pytest.mark.slow
def test_the_warm_up_compiles_what_a_run_uses():
    """``orbital-contact compile-kernels`` (run by make) leaves nothing for a run to compile.

    In a fresh process, so that no other test's calls count: the kernels' signatures
    after the warm-up must be all that the comparison scenario's run needs, and every kernel,
    the isolation search's too, must have one.
    """
    import subprocess
    import sys

    script = """
import observers.kernels as kernels
from diagrams.build import build_diagram, make_simulator
from diagrams.cli import main
from diagrams.config.loading import load_scenario
from diagrams.systems import controllers, measurements, sensors
from observers.contacts import isolation_kernels
assert main(["compile-kernels", "--quiet"]) == 0
dispatchers = {f"{module.__name__}.{name}": getattr(module, name)
               for module in (kernels, sensors, measurements, controllers, isolation_kernels) for name in dir(module)
               if not name.startswith("_") and hasattr(getattr(module, name), "signatures")}
assert any(name.startswith("diagrams.systems.sensors.") for name in dispatchers), dispatchers
before = {name: len(d.signatures) for name, d in dispatchers.items()}
assert all(before.values()), before
simulator = make_simulator(build_diagram(load_scenario("diagrams/scenarios/paper_fig3_fig4.yaml")))
simulator.Initialize()
simulator.AdvanceTo(2.6)  # into the contact
after = {name: len(d.signatures) for name, d in dispatchers.items()}
assert after == before, (before, after)
"""
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]


def test_axes_and_inertias_from_poses_match_drake(dynamics, monkeypatch, rng):
    """The kernel's joint axes and subtree inertias against Drake's Jacobian and CalcSpatialInertia."""
    tree = dynamics._tree
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, dynamics.n)
        context = dynamics.set_q(q, dynamics.new_workspace())
        monkeypatch.setattr(kernels, "BACKEND", "numba")
        S, Ic = tree.axes_and_composite_inertias(dynamics.plant, context)
        monkeypatch.setattr(kernels, "BACKEND", "numpy")
        S_drake, Ic_drake = tree.axes_and_composite_inertias(dynamics.plant, context)
        close(S, S_drake)
        close(Ic, Ic_drake)


def test_axes_and_inertias_with_a_model_error(monkeypatch, rng):
    """A model whose link inertia differs from the plant's: both paths use the model's."""
    from pydrake.multibody.tree import SpatialInertia

    from diagrams.systems.robot import make_orbital_plant

    plant, robot = make_orbital_plant("paper_robot")
    link = robot.links[2]
    changed = SpatialInertia.SolidBoxWithMass(9.0, 0.3, 0.2, 0.5)
    dynamics = FreeFloatingDynamics(plant, robot, inertias={link.index(): changed})
    q = rng.uniform(-np.pi, np.pi, dynamics.n)
    context = dynamics.set_q(q, dynamics.new_workspace())
    monkeypatch.setattr(kernels, "BACKEND", "numba")
    S, Ic = dynamics._tree.axes_and_composite_inertias(plant, context, dynamics._body_inertias)
    monkeypatch.setattr(kernels, "BACKEND", "numpy")
    S_drake, Ic_drake = dynamics._tree.axes_and_composite_inertias(plant, context)
    close(S, S_drake)
    close(Ic, Ic_drake)
    plain = FreeFloatingDynamics(plant, robot)
    assert not np.allclose(Ic, plain._tree.axes_and_composite_inertias(plant, plain.set_q(q))[1])


def test_point_jacobian_from_axes_matches_drake(dynamics, monkeypatch, rng):
    """Every body (the base, links, welded bodies), random points: the kernel against Drake's Jacobian."""
    plant = dynamics.plant
    from pydrake.multibody.tree import BodyIndex

    bodies = [plant.get_body(BodyIndex(index)) for index in dynamics._tree.body_row]
    for _ in range(2):
        q = rng.uniform(-np.pi, np.pi, dynamics.n)
        workspace = dynamics.new_workspace()
        for body in bodies:
            point = rng.normal(0, 0.3, 3)
            monkeypatch.setattr(kernels, "BACKEND", "numba")
            J = dynamics.point_jacobian(q, body, point, workspace)
            monkeypatch.setattr(kernels, "BACKEND", "numpy")
            close(J, dynamics.point_jacobian(q, body, point, workspace))


def test_forward_kinematics_and_mass_matrix_match_drake(dynamics, monkeypatch, rng):
    """Body poses from the joint angles and M by composite rigid bodies against Drake's."""
    tree = dynamics._tree
    assert tree.kinematics.supported
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, dynamics.n)
        workspace = dynamics.new_workspace()
        monkeypatch.setattr(kernels, "BACKEND", "numba")
        context = dynamics.set_q(q, workspace)
        close(tree.body_poses(dynamics.plant, None, q), tree.body_poses(dynamics.plant, context))
        M = dynamics.mass_matrix(q, workspace)
        monkeypatch.setattr(kernels, "BACKEND", "numpy")
        close(M, dynamics.mass_matrix(q, dynamics.new_workspace()))


def test_sensor_and_controller_kernels_match_their_numpy_twins(rng):
    """The blocks around the observers (state sensor, joint PD, attitude PD, IMU noise, white
    and uniform noise, freeze monitor): their kernels against their numpy lines, on random inputs and on bad ones (a zero
    or non-finite quaternion, a NaN measurement), where both must refuse alike."""
    from diagrams.systems.controllers import BaseAttitudeController, JointPdController, attitude_pd_moment, joint_pd_torques
    from diagrams.systems.measurements import FreeFloatingStateSensor, normalized_quaternion, vector_in_base
    from diagrams.systems.robot import make_orbital_plant
    from diagrams.systems.sensors import (ImuNoiseParameters, imu_noise_gains, imu_noise_step, imu_noise_update,
                                          no_repeats_step, uniform_noise, uniform_noise_into, white_noise_sample)
    from observers.quaternions import normalized

    plant, robot = make_orbital_plant("paper_robot")
    sensor = FreeFloatingStateSensor(plant, robot)
    x = rng.normal(size=sensor.robot_state_port.size())
    for quat in (rng.normal(size=4), np.array([0.0, 0.0, 0.0, 1e-3]), np.zeros(4)):
        x[sensor._quat] = quat
        for rows in (sensor._w, sensor._v):
            out = np.full(3, 7.0)
            vector_in_base(x, sensor._quat.start, rows.start, out)
            sensor._x = lambda context: x
            expected = sensor._in_base_numpy(None, rows)
            if not quat.any():
                assert np.isnan(out).all() and np.isnan(expected).all()
            else:
                close(out, expected)

    n = 7
    L = rng.normal(size=(n, n))
    pd = JointPdController(L @ L.T, rng.uniform(1, 2, n))
    for bad in (None, 3, n + 2):
        reference, q, qdot = rng.normal(size=2 * n), rng.normal(size=n), rng.normal(size=n)
        if bad is not None:
            (q if bad < n else reference)[bad % n] = np.nan
        out = np.full(n, 7.0)
        ok = joint_pd_torques(reference, q, qdot, pd._kp, pd._kd, out)
        expected = pd._command_numpy(reference, q, qdot)
        assert ok == (expected is not None) == (bad is None)
        if ok:
            close(out, expected)
        else:
            assert (out == 7.0).all()

    target = rng.normal(size=4)
    attitude = BaseAttitudeController(target, rng.uniform(1, 5, 3), rng.uniform(1, 5, 3))
    near = attitude._q_target.copy()  # the target itself: theta below 1e-15, no moment but the damping
    for quat, w in ((rng.normal(size=4), rng.normal(size=3)), (-attitude._q_target, rng.normal(size=3)),
                    (near, rng.normal(size=3)), (np.zeros(4), np.ones(3)),
                    (np.array([1.0, np.inf, 0, 0]), np.ones(3)), (np.array([1.0, 0, 0, 0]), np.array([0, np.nan, 0]))):
        out = np.full(3, 7.0)
        ok = attitude_pd_moment(attitude._q_target, quat, w, attitude._minus_kp, attitude._kd, out)
        expected = attitude._moment_numpy(quat, w)
        assert ok == (expected is not None)
        if ok:
            np.testing.assert_array_equal(out, expected)  # the same floats in the same order
        else:
            assert (out == 7.0).all()

    p = ImuNoiseParameters(white_noise=1e-4, bias_random_walk=6e-5, initial_bias=[0.003] * 3)
    gains = imu_noise_gains(p, 0.005)
    ideal, bias, random = rng.normal(size=3), rng.normal(0, 1e-3, 3), rng.normal(size=6)
    y, b_next = imu_noise_step(ideal, bias, random[:3], random[3:], p, 0.005, gains)
    measurement, b = np.empty(3), bias.copy()
    imu_noise_update(ideal, b, random, *gains, measurement)
    np.testing.assert_array_equal(measurement, y)
    np.testing.assert_array_equal(b, b_next)

    ideal, random, out = rng.normal(size=27), rng.normal(size=7), np.empty(7)
    for rows in (np.arange(7), np.arange(7, 14), np.array([20, 3, 9, 4, 26, 0, 1])):  # rows of a longer input
        white_noise_sample(ideal, rows, random, 1e-4, out)
        np.testing.assert_array_equal(out, ideal[rows] + 1e-4 * random)
    u, latched = rng.uniform(size=7), np.full(8, 7.0)
    uniform_noise_into(u, 0.2, latched)
    np.testing.assert_array_equal(latched, np.r_[uniform_noise(u, 0.2), 7.0])  # the time's entry untouched
    for quat in (rng.normal(size=4), np.zeros(4)):
        x, out = np.r_[rng.normal(size=3), quat], np.empty(4)
        normalized_quaternion(x, 3, out)
        np.testing.assert_array_equal(out, normalized(quat))  # (NaN == NaN here)

    last = rng.normal(size=5)
    for y, counts, usual in ((rng.normal(size=5), np.zeros(5), True), (last.copy(), np.zeros(5), False),
                             (np.r_[last[:1], rng.normal(size=4)], np.zeros(5), False),
                             (rng.normal(size=5), np.r_[0, 0, 1.0, 0, 0], False),
                             (np.full(5, np.nan), np.zeros(5), True)):
        history = np.r_[last, counts]
        before = history.copy()
        assert no_repeats_step(y, history) == usual
        assert usual == (not np.count_nonzero(y == before[:5]) and not np.count_nonzero(before[5:]))
        np.testing.assert_array_equal(history, np.r_[y, counts] if usual else before)


def test_configuration_terms_are_the_four_kernels_in_turn(dynamics, compiled, rng):
    """``kernels.configuration_terms`` (one call per sample) gives exactly the numbers of the kernels it
    fuses, called one after another as ``FreeFloatingDynamics`` calls them, and fills the same memo."""
    tree, k = dynamics._tree, dynamics._tree.kinematics
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, dynamics.n)
        fused = kernels.configuration_terms(q, *dynamics._configuration_args)
        poses = kernels.body_poses(q, k.order, k.parent, k.q_index, k.X_PF, k.X_FM, k.X_MB, k.axis)
        S, Ic, attached = tree.compiled_axes_and_inertias(poses, dynamics._body_inertias)
        total = dynamics._base_inertia + attached
        M = kernels.mass_matrix(S, Ic, total, tree.phi_base, tree.subtree_below)
        dM = kernels.mass_matrix_derivatives(S, Ic, tree.phi_base, *tree.derivative_indices)
        for a, b in zip(fused, (poses, S, Ic, total, M, dM)):
            np.testing.assert_array_equal(a, b)
        one_call, in_turn = dynamics.new_workspace(), dynamics.new_workspace()
        dynamics.mass_matrix_and_derivatives(q, one_call)
        dynamics._mass_matrix(q, in_turn, in_turn.memo(q))  # M first: the kernels one by one
        dynamics.mass_matrix_and_derivatives(q, in_turn)
        memos = one_call.memo(q), in_turn.memo(q)
        assert memos[0].keys() == memos[1].keys()
        for key in memos[0]:
            for a, b in zip(*(m[key] if isinstance(m[key], tuple) else (m[key],) for m in memos)):
                np.testing.assert_array_equal(a, b)


def test_stack_terms_are_the_kernels_in_turn(dynamics, compiled, rng):
    """``kernels.stack_terms`` (a shared workspace's one call per sample, ``StackPlan``) gives the
    numbers of the kernels it fuses called one by one as the blocks call them: ``M``, ``dM/dq``, the
    centroidal terms, the contact maps and the pseudo-inverses bit for bit (the condition numbers
    to an ulp: the fused loops may round ``s_max / s_min`` once differently); and the workspace's
    results are those of the one-by-one queries, under the same keys."""
    from observers.dynamics import ContactMapKeys, DynamicsWorkspace, SolverSpec, StackPlan, contact_map

    tree = dynamics._tree
    bodies = [dynamics.robot.base, dynamics.robot.joints[-1].child_body(),
              dynamics.robot.joints[dynamics.n // 2].child_body()]
    specs = []
    for b, body in enumerate(bodies):
        point = rng.uniform(-0.2, 0.2, 3)
        for coordinates in ("base_joints", "centroid_joints"):
            for rows, cols in ((0, 6), (3, 6), (3, 3)):
                specs.append(SolverSpec(ContactMapKeys(body, point, coordinates), rows, cols,
                                        (b, coordinates, rows, cols), ROUND_OFF))
    plan = StackPlan(dynamics, specs)
    assert plan.supported and len(plan.map_keys) == len(bodies)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, dynamics.n)
        fused = kernels.stack_terms(q, *dynamics._configuration_args, *plan.args)
        M, dM = kernels.configuration_terms(q, *dynamics._configuration_args)[4:]
        terms = kernels.centroidal_terms_arrays(M, dM)
        for a, b in zip(fused[:12], (M, dM, *terms)):
            np.testing.assert_array_equal(a, b)
        one_by_one = dynamics.new_workspace()
        with_plan = DynamicsWorkspace(dynamics, plan)
        dynamics.mass_matrix_and_derivatives(q, one_by_one)
        dynamics.centroidal(q, True, one_by_one)
        solvers = [dynamics.stack_solver(q, with_plan, with_plan.memo(q), spec.key) for spec in specs]
        for spec, (pinv, condition) in zip(specs, solvers):
            A = contact_map(dynamics, q, spec.keys.body, spec.keys.point, spec.keys.coordinates, one_by_one)
            np.testing.assert_array_equal(A, with_plan.memo(q)[spec.keys.key])
            want, want_condition = kernels.pseudo_inverse(A, spec.rows, spec.cols, ROUND_OFF)
            np.testing.assert_array_equal(pinv, want)
            assert condition == pytest.approx(want_condition, rel=4e-16, abs=0)
        for key in ("M", "dM"):
            np.testing.assert_array_equal(with_plan.memo(q)[key], one_by_one.memo(q)[key])
        for field in dataclasses.fields(one_by_one.memo(q)["terms_d"]):
            np.testing.assert_array_equal(getattr(with_plan.memo(q)["terms_d"], field.name),
                                          getattr(one_by_one.memo(q)["terms_d"], field.name))
        assert not with_plan.memo(q)["M"].flags.writeable and not pinv.flags.writeable
    assert tree is dynamics._tree


def test_sampled_residual_matches_the_observers_numpy_lines(rng):
    """``kernels.sampled_residual`` against ``r = K (p - x_k)``, ``dx/dt = beta + r``; a non-finite
    momentum or rate leaves its outputs untouched, and the observer then refuses (either backend)."""
    m = 13
    p, beta, K, x_k = rng.normal(size=m), rng.normal(size=m), rng.uniform(1, 50, m), rng.normal(size=3 * m + 1)
    r, rate = np.empty(m), np.empty(m)
    assert kernels.sampled_residual(p, beta, K, x_k, r, rate)
    np.testing.assert_array_equal(r, K * (p - x_k[:m]))
    np.testing.assert_array_equal(rate, beta + K * (p - x_k[:m]))
    for bad in (p, beta):
        bad[4] = np.inf
        r, rate = np.full(m, 7.0), np.full(m, 7.0)
        assert not kernels.sampled_residual(p, beta, K, x_k, r, rate)
        assert (r == 7.0).all() and (rate == 7.0).all()
        bad[4] = 0.0


def test_latch_sample_matches_the_observers_numpy_lines(rng):
    """``kernels.latch_sample`` against ``_on_sample``'s usual lines: the residual held, ``x_k = x +
    offset``; the offset and the recovering flag untouched."""
    m = 13
    xd, r, x = rng.normal(size=3 * m + 1), rng.normal(size=m), rng.normal(size=m)
    expected = xd.copy()
    expected[m:2 * m] = r
    expected[:m] = x + expected[2 * m:3 * m]
    kernels.latch_sample(xd, r, x)
    np.testing.assert_array_equal(xd, expected)


def test_observer_inputs_finite_matches_the_finiteness_of_the_stacked_inputs(rng):
    """``kernels.observer_inputs_finite`` against ``finite(np.concatenate(inputs))``, its twin, and
    ``kernels.finite_vector`` against ``finite``: a NaN or an infinity in any entry of any of the
    seven inputs is seen."""
    from observers.health import finite

    sizes = (7, 7, 3, 3, 7, 3, 3)
    inputs = [rng.normal(size=k) for k in sizes]
    assert kernels.observer_inputs_finite(*inputs) and finite(np.concatenate(inputs))
    assert all(kernels.finite_vector(u) for u in inputs)
    for k, size in enumerate(sizes):
        for i in (0, size - 1):
            for bad in (np.nan, np.inf, -np.inf):
                inputs[k][i], keep = bad, inputs[k][i]
                assert not kernels.observer_inputs_finite(*inputs) and not finite(np.concatenate(inputs))
                assert not kernels.finite_vector(inputs[k]) and not finite(inputs[k])
                inputs[k][i] = keep


@pytest.mark.parametrize("backend", kernels.BACKENDS)
def test_a_sampled_observer_refuses_a_non_finite_momentum_from_finite_inputs(backend, monkeypatch):
    from diagrams.systems.robot import make_orbital_plant
    from observers import BaseJointsObserver

    monkeypatch.setattr(kernels, "BACKEND", backend)
    plant, robot = make_orbital_plant("paper_robot")
    observer = BaseJointsObserver(plant, robot, sample_period=0.005)
    context = observer.CreateDefaultContext()
    for port in observer._input_ports:
        port.FixValue(context, np.zeros(port.size()))
    observer.latch(context)
    n = observer.n
    monkeypatch.setattr(observer, "_momentum_and_rate",
                        lambda *args: (np.zeros(6 + n), np.r_[np.zeros(5 + n), np.nan]))
    with pytest.raises(RuntimeError, match="non-finite momentum or rate from finite inputs"):
        observer.residuals_port.Eval(context)


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["torus", "capsule", "box"])
def test_closest_faces_match_their_numpy_twin(shape, rng, tmp_path):
    """``kernels.closest_faces`` (branch and bound over the nodes and leaves) picks the faces of the
    vectorized reference: the same distances to 1e-12, and the same face wherever the best two
    candidates are not within round-off of each other; on a mesh of many leaves, for points near
    the surface, inside and far away."""
    import trimesh

    from observers.contacts import geometry

    mesh = {"torus": lambda: trimesh.creation.torus(0.1, 0.03, major_sections=64, minor_sections=24),
            "capsule": lambda: trimesh.creation.capsule(height=0.3, radius=0.05, count=[40, 40]),
            "box": lambda: trimesh.creation.box((0.3, 0.2, 0.5))}[shape]()
    m = geometry.TriangleMesh(mesh.vertices, mesh.faces, shape)
    assert shape == "box" or len(m.leaf_centres) > 16 and len(m.node_centres) > 4
    near = m.a[rng.integers(len(m.a), size=300)] + rng.normal(0, 0.01, (300, 3))
    p = np.vstack([near, rng.uniform(-0.5, 0.5, (300, 3)), rng.normal(0, 3.0, (50, 3))])
    slack = 1e-7 + 1e-9 * m.extent
    compiled = kernels.closest_faces(p, m.a, m.e1, m.e2, m.normals, m.d00, m.d01, m.d11, m.d33, m.inv_den,
                                     m.centroids, m.face_radius, m.leaf_faces, m.leaf_centres, m.leaf_radius,
                                     m.node_leaves, m.node_centres, m.node_radius, slack)
    reference = geometry._closest_faces_numpy(p, m, slack)
    d_compiled, d_reference = geometry._on_face(p, m, compiled)[1], geometry._on_face(p, m, reference)[1]
    close(d_compiled, d_reference)
    # Against every face by brute force: the distance is the least of all.
    every = np.array([geometry._on_face(p, m, np.full(len(p), f))[1] for f in range(len(m.faces))])
    close(d_compiled, every.min(axis=0))
    separated = np.sort(every, axis=0)[1] - every.min(axis=0) > 1e-12
    np.testing.assert_array_equal(compiled[separated], reference[separated])


@pytest.mark.parametrize("shape", ["capsule", "open"])
def test_on_faces_is_its_numpy_twin_bit_for_bit(shape, rng):
    """``kernels.on_faces`` (the closest point of a given face, its distance and, on a closed mesh,
    the pseudonormal of its feature) equals ``geometry._on_face_numpy`` bit for bit: for points near
    faces, edges and vertices (where the pseudonormal switches to an edge's or a vertex's), and far."""
    import trimesh

    from observers.contacts import geometry

    mesh = trimesh.creation.capsule(height=0.3, radius=0.05, count=[12, 12])
    if shape == "open":
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[6:])
    m = geometry.TriangleMesh(mesh.vertices, mesh.faces, shape)
    assert m.closed == (shape == "capsule")
    p = np.vstack([m.a[rng.integers(len(m.a), size=200)] + rng.normal(0, 0.01, (200, 3)),
                   mesh.vertices + rng.normal(0, 1e-3, mesh.vertices.shape), rng.normal(0, 1.0, (50, 3))])
    face = geometry._closest_faces_numpy(p, m, 1e-7 + 1e-9 * m.extent)
    compiled, reference = geometry._on_face(p, m, face), geometry._on_face_numpy(p, m, face)
    for got, want in zip(compiled[:2], reference[:2]):
        np.testing.assert_array_equal(got, want)
    if shape == "open":
        assert compiled[2] is None and reference[2] is None
    else:
        np.testing.assert_array_equal(compiled[2], reference[2])
        # the pseudonormal is an edge's or a vertex's somewhere, not always the face's
        assert np.any(np.abs(compiled[2] - m.normals[face]).sum(axis=1) > 1e-6)
