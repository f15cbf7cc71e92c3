"""Paper-coordinate dynamics against Pinocchio (free-flyer, local frame)."""

import numpy as np
import pytest

from observers import centroidal_terms
from oracle import central_difference, centroidal_momentum, random_rotation


def random_state(rng, n, v_scale=1.0):
    q = rng.uniform(-np.pi, np.pi, n)
    nu = rng.normal(size=6 + n) * v_scale
    return q, nu


def test_gravity_must_be_off():
    from pydrake.multibody.plant import MultibodyPlant

    from models import add_robot
    from observers import FreeFloatingDynamics

    plant = MultibodyPlant(0.0)
    add_robot(plant, "three_link_robot")
    plant.Finalize()
    with pytest.raises(ValueError, match="gravity"):
        FreeFloatingDynamics(plant)


def test_mass_matrix_matches_pinocchio(robot_model, rng):
    _, _, _, dyn, pin_robot = robot_model
    for _ in range(10):
        q, _ = random_state(rng, dyn.n)
        M_pin = pin_robot.mass_matrix(q, base_rotation=random_rotation(rng),
                                      base_position=rng.normal(size=3))
        np.testing.assert_allclose(dyn.mass_matrix(q), M_pin, rtol=0, atol=1e-9 * np.abs(M_pin).max())


def test_bias_and_transposed_coriolis_match_pinocchio(robot_model, rng):
    _, _, _, dyn, pin_robot = robot_model
    for _ in range(10):
        q, nu = random_state(rng, dyn.n)
        R = random_rotation(rng)
        c = dyn.bias(q, nu)
        c_pin = pin_robot.nonlinear_effects(q, nu, base_rotation=R)
        np.testing.assert_allclose(c, c_pin, rtol=0, atol=1e-9 * max(1.0, np.abs(c_pin).max()))
        M, dM = dyn.mass_matrix_and_derivatives(q)
        CT_nu = np.einsum("k,kij->ij", nu[6:], dM) @ nu - c
        CT_nu_pin = pin_robot.coriolis_matrix(q, nu, base_rotation=R).T @ nu
        np.testing.assert_allclose(CT_nu, CT_nu_pin, rtol=0, atol=1e-9 * max(1.0, np.abs(CT_nu_pin).max()))


def test_mass_matrix_derivatives_are_exact(robot_model, rng):
    _, _, _, dyn, pin_robot = robot_model
    q, _ = random_state(rng, dyn.n)
    _, dM = dyn.mass_matrix_and_derivatives(q)
    scale = np.abs(dyn.mass_matrix(q)).max()
    for k in range(dyn.n):
        fd = central_difference(lambda x: pin_robot.mass_matrix(x), q, k)
        np.testing.assert_allclose(dM[k], fd, rtol=0, atol=1e-8 * scale)


def test_point_jacobian_matches_pinocchio(robot_model, rng):
    _, plant, robot, dyn, pin_robot = robot_model
    for link in robot.links:
        point = rng.uniform(-0.1, 0.3, 3)
        q, _ = random_state(rng, dyn.n)
        R = random_rotation(rng)
        np.testing.assert_allclose(dyn.point_jacobian(q, link, point),
                                   pin_robot.point_jacobian(q, link.name(), point, R), atol=1e-12)


def test_centroidal_quantities_match_pinocchio(robot_model, rng):
    _, _, _, dyn, pin_robot = robot_model
    for _ in range(5):
        q, _ = random_state(rng, dyn.n)
        t = centroidal_terms(dyn.mass_matrix(q))
        m, p_bc, I_c, J_v, J_w = pin_robot.centroidal(q, random_rotation(rng))
        assert t.m == pytest.approx(m, rel=1e-12)
        np.testing.assert_allclose(t.p_bc, p_bc, atol=1e-12)
        np.testing.assert_allclose(t.I_c, I_c, atol=1e-9 * np.abs(I_c).max())
        np.testing.assert_allclose(t.J_v, J_v, atol=1e-12)
        np.testing.assert_allclose(t.J_w, J_w, atol=1e-10)


def test_gamma_block_diagonalizes_the_mass_matrix(robot_model, rng):
    """Gamma^-T M Gamma^-1 = blockdiag(m E, I_c^-1, M*) (conventions.md)."""
    _, _, _, dyn, _ = robot_model
    q, _ = random_state(rng, dyn.n)
    M = dyn.mass_matrix(q)
    t = centroidal_terms(M)
    G_inv = np.linalg.inv(t.Gamma)
    D = G_inv.T @ M @ G_inv
    expected = np.zeros_like(M)
    expected[:3, :3] = t.m * np.eye(3)
    expected[3:6, 3:6] = t.I_c_inv
    expected[6:, 6:] = t.M_star
    np.testing.assert_allclose(D, expected, rtol=0, atol=1e-10 * np.abs(M).max())
    # Eq. 16 Schur-complement form of M*.
    X = M[:6, 6:]
    np.testing.assert_allclose(t.M_star, M[6:, 6:] - X.T @ np.linalg.solve(M[:6, :6], X), atol=1e-10)


def test_centroidal_derivatives_are_exact(robot_model, rng):
    _, _, _, dyn, pin_robot = robot_model
    q, _ = random_state(rng, dyn.n)
    t = centroidal_terms(*dyn.mass_matrix_and_derivatives(q))
    oracle = lambda x: centroidal_terms(pin_robot.mass_matrix(x))  # noqa: E731
    for k in range(dyn.n):
        np.testing.assert_allclose(t.dM_star[k], central_difference(lambda x: oracle(x).M_star, q, k), atol=1e-7)
        np.testing.assert_allclose(t.dJ_w[k], central_difference(lambda x: oracle(x).J_w, q, k), atol=1e-8)
        np.testing.assert_allclose(t.dI_c_inv[k], central_difference(lambda x: oracle(x).I_c_inv, q, k),
                                   atol=1e-10)


def test_force_map_is_gamma_inverse_transpose_with_the_moment_about_the_cm(robot_model, rng):
    """W Q = [f_c; I_c a_c; tau_bar] with [f_c; a_c; tau_bar] = Gamma^-T Q (eqs. 13-14)."""
    _, _, _, dyn, _ = robot_model
    q, _ = random_state(rng, dyn.n)
    t = centroidal_terms(dyn.mass_matrix(q))
    Q = rng.normal(size=6 + dyn.n)
    transformed = np.linalg.solve(t.Gamma.T, Q)
    transformed[3:6] = t.I_c @ transformed[3:6]
    np.testing.assert_allclose(t.force_map() @ Q, transformed, atol=1e-10)
    np.testing.assert_allclose(np.concatenate(t.transform_forces(Q[:3], Q[3:6], Q[6:])), transformed, atol=1e-10)


def test_base_momentum_matches_pinocchio_centroidal_momentum(robot_model, rng):
    """h_b (eq. 4) shifted to the system CM is Pinocchio's centroidal momentum (eq. 7)."""
    _, _, _, dyn, pin_robot = robot_model
    q, nu = random_state(rng, dyn.n)
    h_b = dyn.base_momentum(q, nu)
    t = centroidal_terms(dyn.mass_matrix(q))
    h_c = centroidal_momentum(pin_robot, q, nu, random_rotation(rng))
    np.testing.assert_allclose(h_b[:3], h_c[:3], atol=1e-9)
    np.testing.assert_allclose(h_b[3:] - np.cross(t.p_bc, h_b[:3]), h_c[3:], atol=1e-9)
    # and the Gamma rows of eq. 7/12: [m v_c; h_c^r]
    np.testing.assert_allclose((t.Gamma @ nu)[3:6], h_c[3:], atol=1e-9)
    np.testing.assert_allclose(t.m * (t.Gamma @ nu)[:3], h_c[:3], atol=1e-9)


BRANCHED_URDF = """<?xml version="1.0"?>
<robot name="branched">
  <link name="base"><inertial><mass value="40"/><inertia ixx="3" iyy="4" izz="5" ixy="0.1" ixz="0" iyz="0"/></inertial></link>
  <link name="a1"><inertial><origin xyz="0.02 0 0.2" rpy="0.1 0 0"/><mass value="4"/>
    <inertia ixx="0.1" iyy="0.12" izz="0.02" ixy="0.01" ixz="0" iyz="0.003"/></inertial></link>
  <link name="a2"><inertial><origin xyz="0 0.03 0.15"/><mass value="3"/>
    <inertia ixx="0.05" iyy="0.06" izz="0.01" ixy="0" ixz="0.002" iyz="0"/></inertial></link>
  <link name="a_tip"><inertial><origin xyz="0 0 0.05"/><mass value="1.5"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="ee"/>
  <link name="b1"><inertial><origin xyz="0.1 0 0"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="ja1" type="revolute"><parent link="base"/><child link="a1"/>
    <origin xyz="0.1 0.2 0.5" rpy="0.2 -0.1 0.3"/><axis xyz="0 0 1"/><limit effort="100" velocity="10" lower="-3" upper="3"/></joint>
  <joint name="ja2" type="revolute"><parent link="a1"/><child link="a2"/>
    <origin xyz="0 0.05 0.4" rpy="0 0.4 0"/><axis xyz="0.6 0.8 0"/><limit effort="100" velocity="10" lower="-3" upper="3"/></joint>
  <joint name="tip_weld" type="fixed"><parent link="a2"/><child link="a_tip"/><origin xyz="0 0 0.3" rpy="0.5 0 0"/></joint>
  <joint name="ee_weld" type="fixed"><parent link="a2"/><child link="ee"/><origin xyz="0 0 0.35"/></joint>
  <joint name="jb1" type="revolute"><parent link="base"/><child link="b1"/>
    <origin xyz="-0.3 0 0.1" rpy="0 0 1.0"/><axis xyz="1 0 0"/><limit effort="100" velocity="10" lower="-3" upper="3"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def branched_dynamics():
    from diagrams.systems.robot import orbital_plant_from_urdf
    from observers import FreeFloatingDynamics

    return FreeFloatingDynamics(*orbital_plant_from_urdf(BRANCHED_URDF))


def check_closed_form_derivatives(dyn, rng):
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, dyn.n)
        M, dM = dyn.mass_matrix_and_derivatives(q)
        M_ad, dM_ad = dyn.mass_matrix_and_derivatives_autodiff(q)
        np.testing.assert_allclose(M, M_ad, rtol=0, atol=1e-13 * np.abs(M_ad).max())
        np.testing.assert_allclose(dM, dM_ad, rtol=0, atol=1e-12 * np.abs(dM_ad).max())
        assert np.abs(dM_ad).max() > 0


def test_closed_form_mass_matrix_derivatives_match_autodiff(robot_model, rng):
    """The closed form (subtree rotations) against Drake AutoDiff of its own CRBA."""
    check_closed_form_derivatives(robot_model[3], rng)


def test_closed_form_derivatives_on_a_branched_tree(branched_dynamics, rng):
    """Two branches off the base, a welded tip mass and a massless frame."""
    assert branched_dynamics.n == 3
    check_closed_form_derivatives(branched_dynamics, rng)
