"""Momentum observer on the base-joints dynamics, eq. 5 (Flacco et al. [15])."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer

from observers.momentum.momentum_observer import MomentumObserver


class BaseJointsObserver(MomentumObserver):
    """Residuals ``[f_ext,b; m_ext,b; tau_ext]`` of eq. 5.

    Momentum ``p = M(q) nu`` with ``nu = [v_b; w_b; qdot]`` (eq. 4 and the
    joint momentum ``h_j``); rate ``beta = [f_b; m_b; tau] + C^T nu`` with
    ``C^T nu = Mdot nu - c`` (conventions.md), so ``dr/dt = K (Q_ext - r)``
    (eq. 6) where ``Q_ext = [f_ext,b; m_ext,b; tau_ext]`` is the external
    generalized force of eq. 3: force in B, moment about the base origin in
    B, joint torques. Every residual depends on the base linear velocity.

    Ports: see ``MomentumObserver``.
    """

    def __init__(self, plant, robot=None, gains=None, sample_period: float = 0.0,
                 dynamics=None, dynamics_period: float = 0.0):
        super().__init__(plant, robot, gains, sample_period, dynamics, dynamics_period)
        self.set_name("base_joints_observer")
        size = 6 + self.n
        self._terms_cache = self.DeclareCacheEntry(
            "mass_matrix_and_transposed_coriolis",
            ValueProducer(allocate=lambda: AbstractValue.Make((np.zeros((size, size)), np.zeros(size))),
                          calc=self._calc_terms),
            prerequisites_of_calc={self._matrix_q.ticket} | {
                self.input_port_ticket(port.get_index()) for port in (
                    self.joint_velocities_port, self.base_angular_velocity_port, self.base_linear_velocity_port)})

    def _nu(self, context) -> tuple[np.ndarray, np.ndarray]:
        q, qdot, w = self._inputs(context)
        v = self.base_linear_velocity_port.Eval(context)
        return q, np.concatenate([v, w, qdot])

    def _calc_terms(self, context, value) -> None:
        _, nu = self._nu(context)
        q = self.matrix_q(context)
        workspace = self._workspace.Eval(context)
        M, dM = self.dynamics.mass_matrix_and_derivatives(q, workspace)
        # Mdot nu = sum_k qdot_k (dM/dq_k) nu
        CT_nu = nu[6:] @ (dM @ nu) - self.dynamics.bias(q, nu, workspace)
        value.set_value((M, CT_nu))

    def _momentum_and_rate(self, context):
        _, nu = self._nu(context)
        M, CT_nu = self._terms_cache.Eval(context)
        applied = np.concatenate([self.base_force_port.Eval(context),
                                  self.base_moment_port.Eval(context),
                                  self.joint_torques_port.Eval(context)])
        return M @ nu, applied + CT_nu
