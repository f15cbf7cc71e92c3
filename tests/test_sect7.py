"""Paper Sect. 7 (OOS-Sim experiments) as simulated scenarios: the satellite-arm model."""

import numpy as np
import pytest

from diagrams.robot import make_orbital_plant
from models import chain
from observers import FreeFloatingDynamics

from oracle import PinocchioRobot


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
