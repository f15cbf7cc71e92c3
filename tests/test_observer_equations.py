"""The observers' momentum rates against independent derivations.

Oracle for the centroid-joints observer (conventions.md): with
``p_bar = Gamma^-T M nu = [m v_c; I_c^-1 h_c^r; M* qdot]``,
``d/dt p_bar = (d/dt Gamma^-T) M nu + Gamma^-T (C^T nu + Q)``, built from
Pinocchio's mass and Coriolis matrices and central differences of Gamma.
Its angular and joint blocks must equal eq. 20's for any base linear
velocity.
"""

import numpy as np
import pytest

from observers import BaseJointsObserver, CentroidJointsObserver, ObserverGains, centroidal_terms
from observers.momentum.centroid_joints_observer import centroid_joint_rates
from oracle import central_difference


def gamma_oracle(pin_robot, q, nu, Q):
    """(d/dt [m v_c; h_c^r; M* qdot]) from the Gamma^-T derivation, Pinocchio only."""
    n = len(q)
    qdot = nu[6:]
    M = pin_robot.mass_matrix(q)
    C = pin_robot.coriolis_matrix(q, nu)
    terms = lambda x: centroidal_terms(pin_robot.mass_matrix(x))  # noqa: E731
    t = terms(q)
    G_inv_T = np.linalg.inv(t.Gamma).T
    dG_inv_T = sum(central_difference(lambda x: np.linalg.inv(terms(x).Gamma).T, q, k) * qdot[k]
                   for k in range(n))
    p_bar_rate = dG_inv_T @ M @ nu + G_inv_T @ (C.T @ nu + Q)
    p_bar = G_inv_T @ M @ nu
    # Angular block of p_bar is I_c^-1 h: h = I_c p_bar, dh/dt = dI_c/dt p_bar + I_c d(p_bar)/dt.
    dI_c = sum(central_difference(lambda x: terms(x).I_c, q, k) * qdot[k] for k in range(n))
    h_rate = dI_c @ p_bar[3:6] + t.I_c @ p_bar_rate[3:6]
    return p_bar_rate[:3], h_rate, p_bar_rate[6:]


@pytest.mark.parametrize("v_b", [[0.0, 0.0, 0.0], [0.2, -0.1, 0.05], [3.0, -2.0, 1.0]])
def test_centroid_rates_equal_the_gamma_derivation(robot_model, rng, v_b):
    _, _, _, dyn, pin_robot = robot_model
    n = dyn.n
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, n)
        w_b, qdot = rng.normal(size=3) * 0.5, rng.normal(size=n)
        nu = np.concatenate([v_b, w_b, qdot])
        f_b, m_b, tau = rng.normal(size=3) * 5, rng.normal(size=3) * 5, rng.normal(size=n) * 5
        Q = np.concatenate([f_b, m_b, tau])
        terms = centroidal_terms(*dyn.mass_matrix_and_derivatives(q))
        f_c, m_c, tau_bar = terms.transform_forces(f_b, m_b, tau)
        _, h_rate, _, joint_rate = centroid_joint_rates(terms, qdot, w_b, m_c, tau_bar)
        lin_oracle, h_rate_oracle, joint_rate_oracle = gamma_oracle(pin_robot, q, nu, Q)
        np.testing.assert_allclose(joint_rate, joint_rate_oracle, atol=1e-6 * max(1, np.abs(joint_rate_oracle).max()))
        np.testing.assert_allclose(h_rate, h_rate_oracle, atol=1e-6 * max(1, np.abs(h_rate_oracle).max()))
        # Force row: d/dt (m v_c) = f_c - m w x v_c (eq. 19a) also holds in the oracle.
        v_c = np.asarray(v_b) + np.cross(w_b, terms.p_bc) + terms.J_v @ qdot
        np.testing.assert_allclose(f_c - terms.m * np.cross(w_b, v_c), lin_oracle, atol=1e-6 * terms.m)


def fixed_inputs(observer, rng, v_b=None):
    n = observer.n
    context = observer.CreateDefaultContext()
    values = {
        "joint_positions": rng.uniform(-2, 2, n), "joint_velocities": rng.normal(size=n),
        "base_angular_velocity": rng.normal(size=3) * 0.3,
        "base_linear_velocity": rng.normal(size=3) if v_b is None else v_b,
        "joint_torques": rng.normal(size=n) * 3, "base_force": rng.normal(size=3),
        "base_moment": rng.normal(size=3),
    }
    for name, value in values.items():
        observer.GetInputPort(name).FixValue(context, value)
    context.SetContinuousState(rng.normal(size=6 + n))
    return context, values


def residual_and_derivative(observer, context):
    r = observer.residuals_port.Eval(context).copy()
    xdot = observer.EvalTimeDerivatives(context).CopyToVector()
    return r, xdot


def test_centroid_moment_and_joint_rows_ignore_base_linear_velocity(robot_model):
    _, plant, robot, dyn, _ = robot_model
    observer = CentroidJointsObserver(plant, robot, dynamics=dyn)
    rng = np.random.default_rng(7)
    context, _ = fixed_inputs(observer, rng)
    r0, xdot0 = residual_and_derivative(observer, context)
    for v_b in ([0.0, 0.0, 0.0], [5.0, -3.0, 2.0], [1e3, 1e3, -1e3]):
        observer.GetInputPort("base_linear_velocity").FixValue(context, v_b)
        r, xdot = residual_and_derivative(observer, context)
        np.testing.assert_array_equal(r[3:], r0[3:])
        np.testing.assert_array_equal(xdot[3:], xdot0[3:])
        assert not np.array_equal(r[:3], r0[:3])  # the force row does use it


def test_base_joints_rate_is_applied_plus_transposed_coriolis(robot_model):
    _, plant, robot, dyn, pin_robot = robot_model
    gains = ObserverGains(force=11.0, moment=23.0, joints=37.0)
    observer = BaseJointsObserver(plant, robot, gains=gains, dynamics=dyn)
    context, u = fixed_inputs(observer, np.random.default_rng(3))
    q = u["joint_positions"]
    nu = np.concatenate([u["base_linear_velocity"], u["base_angular_velocity"], u["joint_velocities"]])
    p = pin_robot.mass_matrix(q) @ nu
    beta = (np.concatenate([u["base_force"], u["base_moment"], u["joint_torques"]])
            + pin_robot.coriolis_matrix(q, nu).T @ nu)
    x = context.get_continuous_state_vector().CopyToVector()
    r_expected = gains.diagonal(dyn.n) * (p - x)
    r, xdot = residual_and_derivative(observer, context)
    np.testing.assert_allclose(r, r_expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(xdot, beta + r_expected, rtol=1e-9, atol=1e-9)


def test_bad_gains_and_sample_period_are_rejected(robot_model):
    _, plant, robot, dyn, _ = robot_model
    with pytest.raises(ValueError, match=r"gains\.moment"):
        CentroidJointsObserver(plant, robot, gains=ObserverGains(moment=-1.0), dynamics=dyn)
    with pytest.raises(ValueError, match=r"gains\.joints"):
        BaseJointsObserver(plant, robot, gains=ObserverGains(joints=float("nan")), dynamics=dyn)
    with pytest.raises(ValueError, match="sample_period"):
        BaseJointsObserver(plant, robot, sample_period=-0.01, dynamics=dyn)


def test_non_finite_input_is_flagged_not_integrated(robot_model):
    _, plant, robot, dyn, _ = robot_model
    observer = CentroidJointsObserver(plant, robot, dynamics=dyn)
    context, _ = fixed_inputs(observer, np.random.default_rng(1))
    assert observer.valid_port.Eval(context)[0] == 1.0
    observer.GetInputPort("joint_torques").FixValue(context, np.full(dyn.n, np.nan))
    assert observer.valid_port.Eval(context)[0] == 0.0
    np.testing.assert_array_equal(observer.input_health_port.Eval(context), [1, 1, 1, 1, 0, 1, 1])
    assert np.all(np.isfinite(observer.residuals_port.Eval(context)))
    np.testing.assert_array_equal(observer.EvalTimeDerivatives(context).CopyToVector(), 0.0)
