"""Momentum observer on the centroid-joints dynamics, eq. 20 (the paper's)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer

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
        self._terms_cache = self.DeclareCacheEntry(
            "centroidal_terms",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_terms),
            prerequisites_of_calc={self._matrix_q.ticket})

    def _calc_terms(self, context, value) -> None:
        # Kept in the block's workspace (its Context) for the last latched configuration.
        value.set_value(self.dynamics.centroidal(self.matrix_q(context), derivatives=True,
                                                 workspace=self._workspace.Eval(context)))

    def _momentum_and_rate(self, context):
        _, qdot, w = self._inputs(context)
        terms: CentroidalTerms = self._terms_cache.Eval(context)
        f_c, m_c, tau_bar = terms.transform_forces(
            self.base_force_port.Eval(context), self.base_moment_port.Eval(context),
            self.joint_torques_port.Eval(context))
        h, h_rate, hj, hj_rate = centroid_joint_rates(terms, qdot, w, m_c, tau_bar)
        # Force row (eqs. 19a/20a): the only place the base linear velocity enters.
        v_c = self.base_linear_velocity_port.Eval(context) + cross(w, terms.p_bc) + terms.J_v @ qdot
        p = np.concatenate([terms.m * v_c, h, hj])
        beta = np.concatenate([f_c - terms.m * cross(w, v_c), h_rate, hj_rate])
        return p, beta
