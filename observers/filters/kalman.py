"""Kalman-filter pieces shared by the base-velocity filter and the attitude MEKF.

- ``discretize``: ``(Phi, Q)`` of a linear(ized) model over one step;
- ``joseph_update``: a measurement update with the Joseph-form covariance;
- ``steady_state_covariance``: the covariance a filter with a fast
  prediction and a slow measurement settles to (the recursion does not
  depend on the measurements, so it is iterated without them);
- ``covariance_factor``: to draw an estimate error from a covariance.
"""

from __future__ import annotations

import math

import numpy as np

FILTER_INITIALIZATIONS = ("converged", "cold")


def discretize(F: np.ndarray, Qc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Q)`` of ``dx/dt = F x + w``, ``E[w w^T] = Qc delta``.

    ``Phi`` to third order in dt; ``Q`` without its ``(F^2 Qc + Qc F^2T) dt^3 / 6``
    term (so not fully third order): on the paper's filter at 200 Hz, Table-2
    noise and 0.02 rad/s of base rate, that term's largest entry is 1.6e-6 of
    ``Q``'s largest.
    """
    I = np.eye(len(F))
    F2 = F @ F
    Phi = I + F * dt + F2 * dt**2 / 2 + F2 @ F * dt**3 / 6
    Q = Qc * dt + (F @ Qc + Qc @ F.T) * dt**2 / 2 + F @ Qc @ F.T * dt**3 / 3
    return Phi, 0.5 * (Q + Q.T)


def rate_monomials(x: float, y: float, z: float) -> list:
    """The monomials ``w~_a w~_b w~_c`` (``a <= b <= c``, ``w~ = [1, x, y, z]``) in
    ``RateDiscretization``'s order, written out: the filter's per-sample step, where a loop over
    index triples costs more than the products. Each is the same product, in the same order, as
    the loop's (``tests/test_filters.py``)."""
    xx, xy, xz, yy, yz, zz = x * x, x * y, x * z, y * y, y * z, z * z
    return [1.0, x, y, z, xx, xy, xz, yy, yz, zz,
            xx * x, xx * y, xx * z, xy * y, xy * z, xz * z, yy * y, yy * z, yz * z, zz * z]


class RateDiscretization:
    """``discretize`` of ``F(w) = F0 + w_x F_x + w_y F_y + w_z F_z`` (``w`` the body rate),
    for a fixed ``Qc`` and ``dt``, and the input matrix ``G = (I dt + F dt^2/2 + F^2 dt^3/6) B``.

    ``Phi`` (a cubic in ``w``), ``Q`` and ``G`` (quadratics) are the same series as
    ``discretize``'s, expanded once into coefficient matrices of the monomials
    ``1, w_i, w_i w_j, w_i w_j w_k`` (``i <= j <= k``: 20 of them); per step they cost one
    product of the 20 monomials with that table instead of some twenty small matrix
    operations. Equal to ``discretize`` to round-off (``tests/test_filters.py``).
    """

    def __init__(self, F0, generators, Qc, dt: float, B):
        A = [np.asarray(F0, float)] + [np.asarray(g, float) for g in generators]  # A[0] goes with 1
        if len(A) != 4:
            raise ValueError("RateDiscretization: three generators, one per rate component")
        Qc, B = np.asarray(Qc, float), np.asarray(B, float)
        n, m = len(Qc), B.shape[1]
        I = np.eye(n)
        # Monomials of w~ = [1, w]: index tuples a <= b <= c over 0..3 (0: the constant 1).
        self._monomials = [(a, b, c) for a in range(4) for b in range(a, 4) for c in range(b, 4)]
        index = {key: k for k, key in enumerate(self._monomials)}
        table = np.zeros((len(self._monomials), 2 * n * n + n * m))
        Phi, Q, G = (table[:, :n * n].reshape(-1, n, n), table[:, n * n:2 * n * n].reshape(-1, n, n),
                     table[:, 2 * n * n:].reshape(-1, n, m))

        def at(*indices):  # the row of the monomial w~_a w~_b (w~_c), padded with the constant 1
            return index[tuple(sorted(indices + (0,) * (3 - len(indices))))]

        Phi[at()] += I
        Q[at()] += Qc * dt
        G[at()] += I @ B * dt
        for a in range(4):
            Phi[at(a)] += A[a] * dt
            Q[at(a)] += (A[a] @ Qc + Qc @ A[a].T) * dt**2 / 2
            G[at(a)] += A[a] @ B * dt**2 / 2
            for b in range(4):
                Phi[at(a, b)] += A[a] @ A[b] * dt**2 / 2
                Q[at(a, b)] += A[a] @ Qc @ A[b].T * dt**3 / 3
                G[at(a, b)] += A[a] @ A[b] @ B * dt**3 / 6
                for c in range(4):
                    Phi[at(a, b, c)] += A[a] @ A[b] @ A[c] * dt**3 / 6
        # Q symmetrized once here, coefficient by coefficient, rather than at every step.
        Q[:] = 0.5 * (Q + Q.transpose(0, 2, 1))
        # (20, 2 n^2 + n m): row r holds the coefficients of monomial r, Phi's then Q's then G's, row-major
        self.table, self._n = table, n
        self.table.flags.writeable = False

    def __call__(self, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Phi, Q, G)`` at body rate ``w``."""
        return self.at(self.table, self._n, w)

    @staticmethod
    def at(table: np.ndarray, n: int, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Phi, Q, G)`` at body rate ``w`` from a ``table`` of a state of size ``n``."""
        rate = w.tolist() if type(w) is np.ndarray else [float(c) for c in w]
        coefficients = np.array(rate_monomials(*rate)) @ table
        nn = n * n
        return (coefficients[:nn].reshape(n, n), coefficients[nn:2 * nn].reshape(n, n),
                coefficients[2 * nn:].reshape(n, -1))


def joseph_update(x, P, residual, H, R):
    """Kalman measurement update with the Joseph-form covariance."""
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    A = np.eye(len(x)) - K @ H
    return x + K @ residual, A @ P @ A.T + K @ R @ K.T


def measurement_cycle(measurement_period: float, period: float, max_length: int = 10000):
    """The timing of a filter of ``period`` that uses a measurement taken every
    ``measurement_period``: ``(ticks, updates)``, the cycle's length in filter ticks
    and ``(tick, lag)`` for each measurement in it.

    The cycle runs from ``t = -ticks period`` to 0 and holds the measurements taken
    at ``t = -k measurement_period``, ``k = length .. 1``: the smallest ``length``
    that makes ``length measurement_period`` a whole number of ticks. The filter's
    update at ``t_j = j period`` reads the sensor before the simultaneous updates
    of ``t_j``, so it uses a sample at the first tick strictly after it,
    ``lag = t_j - t_m`` old (see ``diagrams.systems.measurement_chain``).
    """
    ratio = measurement_period / period
    for length in range(1, max_length + 1):
        ticks = round(length * ratio)
        if ticks > 0 and abs(length * ratio - ticks) <= 1e-9 * length * ratio:
            break
    else:
        raise ValueError(f"a measurement every {measurement_period} s and a filter step of {period} s never "
                         f"line up again (within {max_length} measurements): no periodic steady state")
    updates = []
    for k in range(length, 0, -1):
        t_m = -k * measurement_period
        j = math.floor(t_m / period + 1e-9) + 1
        updates.append((j, j * period - t_m))
    return ticks, updates


class _Prediction:
    """``n`` prediction steps of ``P <- Phi P Phi^T + Q`` at once, cached by ``n``."""

    def __init__(self, Phi, Q):
        self._Phi, self._Q, self._steps = Phi, Q, {}

    def __call__(self, P, n):
        if n not in self._steps:
            A, S = np.eye(len(self._Phi)), np.zeros_like(self._Q)
            for _ in range(n):
                A, S = self._Phi @ A, self._Phi @ S @ self._Phi.T + self._Q
            self._steps[n] = A, S
        A, S = self._steps[n]
        return A @ P @ A.T + S


def _covariance_update(P, H, R):
    PHt = P @ H.T
    P = P - PHt @ np.linalg.solve(H @ PHt + R, PHt.T)
    return 0.5 * (P + P.T)


def steady_state_covariance(Phi, Q, H_of_lag, R, prior, period: float, measurement_period: float, *,
                            tolerance: float = 1e-6, max_time: float = 24 * 3600.0, what: str = "filter"):
    """The covariance at ``t = 0``, just after using a measurement taken at ``t = 0``,
    of a filter that has run since long before (its periodic steady state).

    Prediction ``(Phi, Q)`` every ``period``; a measurement every
    ``measurement_period``, used at the tick after it is taken
    (``measurement_cycle``) with ``H_of_lag(lag)`` and noise ``R``; the one of
    ``t = 0`` at once, with lag 0. The covariance recursion does not depend on
    the measurements: it is iterated from ``prior``, one measurement cycle at
    a time, until the distance to its fixed point (the last change over the
    contraction, ``d_k / (1 - d_k / d_{k-1})``) is below ``tolerance`` of
    every entry's geometric mean of standard deviations. ``ValueError`` if
    that takes more than ``max_time`` of filter time (a state no measurement
    ever pins down, e.g. a bias without a random walk, has none).
    """
    predict = _Prediction(Phi, Q)
    ticks, updates = measurement_cycle(measurement_period, period)
    P, last_change, elapsed = np.array(prior, float), None, 0.0
    while True:
        start, tick = P, -ticks
        for j, lag in updates:
            P = _covariance_update(predict(P, j - tick), H_of_lag(lag), R)
            tick = j
        P = predict(P, -tick)  # the prior at t = 0
        elapsed += ticks * period
        sigma = np.sqrt(np.diag(P))
        change = (np.abs(P - start) / np.outer(sigma, sigma)).max()
        if last_change is not None and change < last_change:
            if change / (1.0 - change / last_change) <= tolerance:
                return _covariance_update(P, H_of_lag(0.0), R)
        if elapsed > max_time:
            raise ValueError(f"{what}: no steady-state covariance after {elapsed:.0f} s of filter time (the last "
                             f"cycle still changed it by {change:.1e} of its sigmas); a state the measurements do "
                             f"not pin down has none: use initialization: cold")
        last_change = change


def set_groups(discrete_state, groups) -> None:
    """Write ``(state group index, value)`` pairs into a ``DiscreteValues``."""
    for group, value in groups:
        discrete_state.get_mutable_vector(group).SetFromVector(value)


def declare_group_output(system, name: str, size: int, group, value):
    """An output port ``value(x)`` of one discrete state group ``x``, which is its only prerequisite."""
    return system.DeclareVectorOutputPort(
        name, size, lambda c, o: o.SetFromVector(value(c.get_discrete_state(group).get_value())),
        prerequisites_of_calc={system.discrete_state_ticket(group)})


def covariance_factor(P: np.ndarray) -> np.ndarray:
    """``L`` with ``L L^T = P`` (``P`` symmetric positive semidefinite): ``L z`` with
    ``z`` standard normal is a sample of ``N(0, P)``."""
    values, vectors = np.linalg.eigh(0.5 * (P + P.T))
    return vectors * np.sqrt(np.clip(values, 0.0, None))
