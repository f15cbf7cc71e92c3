"""Momentum observer on the centroid-joints dynamics, eq. 20 (the paper's)."""

from __future__ import annotations

import numpy as np

import observers.kernels as kernels
from observers.dynamics import CentroidalTerms, cross
from observers.momentum.momentum_observer import MomentumObserver


def centroid_joint_rates(terms: CentroidalTerms, qdot: np.ndarray, w_b: np.ndarray,
                         m_c: np.ndarray, tau_bar: np.ndarray):
    """Angular and joint momenta and their rates, eqs. 7, 19b-c / 20b-c.

    Returns ``(h_c^r, dh_c^r/dt, M* qdot, d(M* qdot)/dt)`` without the
    external forces. Uses joint rates, base angular velocity and the
    transformed actuation only: no base linear velocity.
    """
    h = terms.I_c @ (w_b + terms.J_w @ qdot)
    h_rate = m_c - cross(w_b, h)
    # Rows of eq. 18 applied to a vector: (M*_{m/q} qdot)_k = qdot^T dM*_k qdot,
    # (I_{c/q}^{-T} h)_k = h^T dI_c^-1_k h, (J_w_{/q}^T h)_k = h^T dJ_w_k qdot.
    n = len(qdot)
    Mq = (terms.dM_star @ qdot) @ qdot
    Iq = (terms.dI_c_inv @ h) @ h
    dJ_w_qdot = terms.dJ_w @ qdot  # (n, 3): row k is (dJ_w / dq_k) qdot
    Jq = dJ_w_qdot @ h
    J_w_dot = (qdot @ terms.dJ_w.reshape(n, -1)).reshape(3, n)
    joint_rate = (tau_bar + 0.5 * Mq
                  - (J_w_dot.T @ h - terms.J_w.T @ cross(w_b, h) + 0.5 * Iq - Jq))
    return h, h_rate, terms.M_star @ qdot, joint_rate


def centroid_joints_momentum(terms: CentroidalTerms, v_b, w_b, qdot, f_b, m_b, tau):
    """The centroid-joints momentum ``p = [m v_c; h_c^r; M* qdot]`` and its rate ``beta`` (eqs. 19-20).

    Without the external forces; the actuation transformed by ``W``
    (``CentroidalTerms.transform_forces``, eqs. 13-14). Only the force row
    reads ``v_b``. Computed by ``kernels.centroid_joints_momentum``
    (``kernels.BACKEND``).
    """
    if kernels.compiled():
        return kernels.centroid_joints_momentum(
            terms.m, terms.p_bc, terms.I_c, terms.J_v, terms.J_w, terms.M_star, terms.dI_c_inv, terms.dJ_w,
            terms.dM_star, v_b, w_b, qdot, f_b, m_b, tau)
    return centroid_joints_momentum_numpy(terms, v_b, w_b, qdot, f_b, m_b, tau)


def centroid_joints_momentum_numpy(terms: CentroidalTerms, v_b, w_b, qdot, f_b, m_b, tau):
    """``centroid_joints_momentum`` in numpy (the reference of the kernel)."""
    f_c, m_c, tau_bar = terms.transform_forces(f_b, m_b, tau)
    h, h_rate, hj, hj_rate = centroid_joint_rates(terms, qdot, w_b, m_c, tau_bar)
    # Force row (eqs. 19a/20a): the only place the base linear velocity enters.
    v_c = v_b + cross(w_b, terms.p_bc) + terms.J_v @ qdot
    return (np.concatenate([terms.m * v_c, h, hj]),
            np.concatenate([f_c - terms.m * cross(w_b, v_c), h_rate, hj_rate]))


class CentroidJointsObserver(MomentumObserver):
    """Residuals ``[f_ext,c; m_ext,c; tau_bar_ext]`` of eq. 20.

    Generalized velocities ``[v_c; h_c^r; qdot] = Gamma nu`` (eq. 12): the
    system-CM velocity, the angular momentum about the system CM, the joint
    rates, all in B. Momenta ``[m v_c; h_c^r; M* qdot]``; rates from eqs.
    19a-c. ``dr/dt = K (Q_ext,c - r)`` (eq. 21) where ``Q_ext,c = W Q_ext``
    (``CentroidalTerms.force_map``): external force in B, external moment
    about the system CM in B, and the transformed joint torques.

    The moment and joint residuals do not read ``base_linear_velocity`` at
    all; only the force residual does.

    Ports: see ``MomentumObserver``.
    """

    def __init__(self, plant, robot=None, gains=None, sample_period: float = 0.0,
                 dynamics=None, dynamics_period: float = 0.0):
        super().__init__(plant, robot, gains, sample_period, dynamics, dynamics_period)
        self.set_name("centroid_joints_observer")

    def _momentum_and_rate(self, context, q, qdot, w_b, v_b, tau, f_b, m_b):
        # Kept in the workspace (its Context) with the configuration.
        terms = self.dynamics.centroidal(q, derivatives=True,
                                         workspace=self._workspace.Eval(context))
        return centroid_joints_momentum(terms, v_b, w_b, qdot, f_b, m_b, tau)
