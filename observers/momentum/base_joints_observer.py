"""Momentum observer on the base-joints dynamics, eq. 5 (Flacco et al. [15])."""

from __future__ import annotations

import numpy as np

import observers.kernels as kernels
from observers.momentum.momentum_observer import MomentumObserver


def base_joints_momentum(M: np.ndarray, dM: np.ndarray, nu: np.ndarray, applied: np.ndarray,
                         bias=None) -> tuple[np.ndarray, np.ndarray]:
    """``(p, beta) = (M nu, applied + C^T nu)``.

    Compiled (``kernels.base_joints_momentum``): ``C^T nu`` from ``M`` and
    ``dM/dq`` alone (Euler-Poincare rows for the base, Lagrange rows for the
    joints). numpy (``kernels.BACKEND``): ``C^T nu = Mdot nu - c``, with
    ``bias()`` giving ``c``, the bias of eq. 2 (conventions.md). Both are
    the same to round-off (``tests/test_kernels.py``).
    """
    if kernels.compiled():
        return kernels.base_joints_momentum(M, dM, nu[:3], nu[3:6], nu[6:], applied[:3], applied[3:6], applied[6:])
    return base_joints_momentum_numpy(M, dM, nu, applied, bias())


def base_joints_momentum_numpy(M, dM, nu, applied, c):
    """``(M nu, applied + Mdot nu - c)``, ``Mdot nu = sum_k qdot_k (dM/dq_k) nu``: the twin of the kernel."""
    return M @ nu, applied + nu[6:] @ (dM @ nu) - c


class BaseJointsObserver(MomentumObserver):
    """Residuals ``[f_ext,b; m_ext,b; tau_ext]`` of eq. 5.

    Momentum ``p = M(q) nu`` with ``nu = [v_b; w_b; qdot]`` (eq. 4 and the
    joint momentum ``h_j``); rate ``beta = [f_b; m_b; tau] + C^T nu`` with
    ``C^T nu = Mdot nu - c`` (conventions.md; ``base_joints_momentum``), so ``dr/dt = K (Q_ext - r)``
    (eq. 6) where ``Q_ext = [f_ext,b; m_ext,b; tau_ext]`` is the external
    generalized force of eq. 3: force in B, moment about the base origin in
    B, joint torques. Every residual depends on the base linear velocity.

    Ports: see ``MomentumObserver``.
    """

    def __init__(self, plant, robot=None, gains=None, sample_period: float = 0.0,
                 dynamics=None, dynamics_period: float = 0.0):
        super().__init__(plant, robot, gains, sample_period, dynamics, dynamics_period)
        self.set_name("base_joints_observer")

    def _momentum_and_rate(self, context, q, qdot, w_b, v_b, tau, f_b, m_b):
        workspace = self._workspace.Eval(context)
        M, dM = self.dynamics.mass_matrix_and_derivatives(q, workspace)
        if kernels.compiled():  # the inputs as they come: the kernel stacks them
            return kernels.base_joints_momentum(M, dM, v_b, w_b, qdot, f_b, m_b, tau)
        nu = np.concatenate([v_b, w_b, qdot])
        return base_joints_momentum(M, dM, nu, np.concatenate([f_b, m_b, tau]),
                                    lambda: self.dynamics.bias(q, nu, workspace))
