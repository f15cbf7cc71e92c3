"""Base attitude from a gyro and a star tracker: multiplicative EKF (paper Sect. 6.2, ref. 26)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np


import observers.kernels as kernels
from observers.dynamics import skew
from observers.filters.kalman import (
    FILTER_INITIALIZATIONS,
    covariance_factor,
    discretize,
    joseph_update,
    set_groups,
    steady_state_covariance,
)
from observers.health import finite
from observers.leaf_system import WitnessFreeLeafSystem
from observers.quaternions import (
    attitude_error,
    normalized,
    quaternion_multiply,
    rotate_by_increment,
    rotation_quaternion,
)


@dataclasses.dataclass
class AttitudeFilterParameters:
    """Noise levels the MEKF assumes (normally those of the sensors)."""

    star_tracker_sigma: float  # rad, per axis
    gyro_white_noise: float  # rad/s^(1/2), sigma_v of eq. 36
    gyro_bias_random_walk: float  # rad/s^(3/2), sigma_u of eq. 36
    initial_gyro_bias_sigma: float = 1e-5  # rad/s, a priori uncertainty of the bias (cold start)

    def validate(self) -> None:
        for name in ("star_tracker_sigma", "gyro_white_noise", "initial_gyro_bias_sigma"):
            if not getattr(self, name) > 0:
                raise ValueError(f"attitude_filter.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.gyro_bias_random_walk >= 0:
            raise ValueError(f"attitude_filter.gyro_bias_random_walk must be >= 0, got {self.gyro_bias_random_walk!r}")


def _process_noise(params: AttitudeFilterParameters) -> np.ndarray:
    Qc = np.zeros((6, 6))
    Qc[:3, :3] = params.gyro_white_noise**2 * np.eye(3)
    Qc[3:, 3:] = params.gyro_bias_random_walk**2 * np.eye(3)
    return Qc


_F_BIAS = np.zeros((6, 6))
_F_BIAS[:3, 3:] = -np.eye(3)


def _transition(w: np.ndarray) -> np.ndarray:
    """``F`` of the error state ``[delta_theta; delta_b]`` at body rate ``w``."""
    F = _F_BIAS.copy()
    F[:3, :3] = -skew(w)
    return F


def _prediction(w, dt: float, white_variance: float, walk_variance: float) -> tuple[np.ndarray, np.ndarray]:
    """``discretize(_transition(w), Qc, dt)`` in closed form, on Python floats (the MEKF's
    per-sample step: numpy's cost per call on 3 x 3 blocks is far more than the arithmetic).

    With ``F = [[-W, -I], [0, 0]]``, ``W = [w]^``, ``W^2 = w w^T - |w|^2 I`` and
    ``W^3 = -|w|^2 W``, the series of ``discretize`` is, per 3 x 3 block:
    ``Phi_11 = (1 - |w|^2 dt^2/2) I + w w^T dt^2/2 - W (dt - |w|^2 dt^3/6)``,
    ``Phi_12 = (|w|^2 dt^3/6 - dt) I + W dt^2/2 - w w^T dt^3/6``, ``Phi_21 = 0``,
    ``Phi_22 = I``; with ``Qc = diag(sigma_v^2 I, sigma_u^2 I)``:
    ``Q_11 = (sigma_v^2 dt + (sigma_v^2 |w|^2 + sigma_u^2) dt^3/3) I - sigma_v^2 w w^T dt^3/3``,
    ``Q_12 = Q_21 = -sigma_u^2 dt^2/2 I``, ``Q_22 = sigma_u^2 dt I``. The same numbers as
    ``discretize`` to round-off (``tests/test_filters.py``).
    """
    x, y, z = w.tolist() if type(w) is np.ndarray else (float(c) for c in w)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    s = xx + yy + zz
    h2, h3, t3 = dt * dt / 2, dt**3 / 6, dt**3 / 3
    a, c, d = 1.0 - s * h2, dt - s * h3, s * h3 - dt
    k, e = white_variance * t3, white_variance * dt + (white_variance * s + walk_variance) * t3
    g, u = -walk_variance * h2, walk_variance * dt
    Phi = np.array([
        a + h2 * xx, h2 * xy + c * z, h2 * xz - c * y, d - h3 * xx, -h2 * z - h3 * xy, h2 * y - h3 * xz,
        h2 * xy - c * z, a + h2 * yy, h2 * yz + c * x, h2 * z - h3 * xy, d - h3 * yy, -h2 * x - h3 * yz,
        h2 * xz + c * y, h2 * yz - c * x, a + h2 * zz, -h2 * y - h3 * xz, h2 * x - h3 * yz, d - h3 * zz,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0]).reshape(6, 6)
    Q = np.array([
        e - k * xx, -k * xy, -k * xz, g, 0.0, 0.0,
        -k * xy, e - k * yy, -k * yz, 0.0, g, 0.0,
        -k * xz, -k * yz, e - k * zz, 0.0, 0.0, g,
        g, 0.0, 0.0, u, 0.0, 0.0,
        0.0, g, 0.0, 0.0, u, 0.0,
        0.0, 0.0, g, 0.0, 0.0, u]).reshape(6, 6)
    return Phi, Q


def mekf_propagate_numpy(q, b, P, gyro, w_measured, dt: float, white_variance: float, walk_variance: float,
                         finish: bool, attitude_covariance) -> bool:
    """``kernels.mekf_propagate`` in numpy (its reference): the MEKF's prediction over one step,
    in place on ``q`` (4), ``P`` (36), ``gyro`` (3) and, with ``finish``, ``attitude_covariance`` (9)."""
    ok = finite(w_measured)
    if ok:
        gyro[:] = w_measured
    w = gyro - b
    Phi, Q = _prediction(w, dt, white_variance, walk_variance)
    q[:] = rotate_by_increment(q, w * dt, normalize=finish)
    P6 = Phi @ P.reshape(6, 6) @ Phi.T + Q
    if finish:
        P6 = 0.5 * (P6 + P6.T)
        attitude_covariance[:] = _attitude_block(P6)
    P[:] = P6.ravel()
    return ok


H_STAR_TRACKER = np.hstack([np.eye(3), np.zeros((3, 3))])


def _attitude_block(P: np.ndarray) -> np.ndarray:
    """The covariance of the attitude error, P's 3 x 3 block, row-major (9)."""
    return P[:3, :3].ravel()


def cold_covariance(params: AttitudeFilterParameters) -> np.ndarray:
    return np.diag([params.star_tracker_sigma**2] * 3 + [params.initial_gyro_bias_sigma**2] * 3)


@functools.lru_cache(maxsize=32)
def _steady_state(params_key, period: float, star_tracker_period: float) -> np.ndarray:
    params = AttitudeFilterParameters(*params_key)
    Phi, Q = discretize(_transition(np.zeros(3)), _process_noise(params), period)
    P = steady_state_covariance(Phi, Q, lambda lag: H_STAR_TRACKER, params.star_tracker_sigma**2 * np.eye(3),
                                cold_covariance(params), period, star_tracker_period,
                                what="attitude_filter.initialization: converged")
    P.setflags(write=False)
    return P


def converged_covariance(params: AttitudeFilterParameters, period: float, star_tracker_period: float) -> np.ndarray:
    """The MEKF's periodic steady-state covariance just after a star-tracker update, at
    zero base rate."""
    params.validate()
    return np.array(_steady_state(dataclasses.astuple(params), period, star_tracker_period))


class AttitudeMEKF(WitnessFreeLeafSystem):
    """Multiplicative EKF on the base attitude quaternion with gyro-bias states.

    Error state ``[delta_theta (body frame); delta_b]`` (6). Propagation every
    ``period`` with the gyro sample of the previous tick:
    ``q <- q (x) exp((w_m - b) dt / 2)``, covariance by the Crassidis-Markley
    process noise (``sigma_v^2 dt + sigma_u^2 dt^3/3`` on the angle,
    ``sigma_u^2 dt`` on the bias). Star-tracker update whenever a new sample
    appears (mapped to the current time with the estimated rate), Joseph
    form, then the reset ``q <- q (x) exp(delta_theta / 2)``,
    ``b <- b + delta_b``; the quaternion is renormalized every step.

    Start (``initialization``). ``converged``: at ``t = 0`` the covariance is
    ``converged_covariance``, the attitude ``true_attitude (x) exp(e / 2)``
    and the bias ``true_gyro_bias + e_b``, ``[e; e_b] = L z`` with ``L L^T``
    that covariance and ``z`` the standard normals at input ``random_start``
    (a Drake ``RandomSource``), set in a (first-phase, unrestricted)
    initialization event. ``cold``: the first star-tracker sample it sees,
    zero bias and ``cold_covariance``: at ``latch``
    (``diagrams.build.latch_sample_holds``) if that is called, else at its
    first update, with the same numbers from then on (its attitude output
    before that update is the identity).

    Input ports: ``gyro`` (3, rad/s, B), ``star_tracker_attitude`` (4),
    ``star_tracker_sample_time`` (1, s), and with ``converged``
    ``random_start`` (6, standard normal).
    Output ports: ``attitude`` (4, ``R_WB`` as ``[w, x, y, z]``),
    ``angular_velocity`` (3, rad/s, the current gyro sample minus the
    estimated bias; a non-finite sample stays non-finite, for the blocks
    that read it to see and flag), ``gyro_bias`` (3), ``attitude_covariance`` (9, rad^2),
    ``valid`` (1: 0 after a step that met a non-finite input; a non-finite
    gyro sample is replaced by the last finite one, a non-finite star-tracker
    sample is skipped).
    """

    def __init__(self, period: float, params: AttitudeFilterParameters, star_tracker_period: float | None = None,
                 initialization: str = "cold", true_attitude=(1.0, 0.0, 0.0, 0.0), true_gyro_bias=(0.0, 0.0, 0.0)):
        super().__init__()
        self.set_name("attitude_mekf")
        params.validate()
        if initialization not in FILTER_INITIALIZATIONS:
            raise ValueError(f"attitude_filter.initialization: must be one of {', '.join(FILTER_INITIALIZATIONS)}; "
                             f"got {initialization!r}")
        self.period, self.params, self.initialization = period, params, initialization
        self.gyro_port = self.DeclareVectorInputPort("gyro", 3)
        self.star_tracker_attitude_port = self.DeclareVectorInputPort("star_tracker_attitude", 4)
        self.star_tracker_sample_time_port = self.DeclareVectorInputPort("star_tracker_sample_time", 1)
        converged = initialization == "converged"
        q0 = np.array([1.0, 0.0, 0.0, 0.0])
        b0, P0 = np.zeros(3), cold_covariance(params)
        if converged:
            if not star_tracker_period or star_tracker_period <= 0:
                raise ValueError(f"initialization converged needs star_tracker_period > 0 s, got {star_tracker_period!r}")
            q0 = np.asarray(true_attitude, float) / np.linalg.norm(true_attitude)
            b0 = np.asarray(true_gyro_bias, float)
            P0 = converged_covariance(params, period, star_tracker_period)
            self._truth, self._P0, self._factor = (q0, b0), P0, covariance_factor(P0)
            self.random_start_port = self.DeclareVectorInputPort("random_start", 6)
        self._q = self.DeclareDiscreteState(q0)
        self._b = self.DeclareDiscreteState(b0)
        self._P = self.DeclareDiscreteState(P0.ravel())
        # The time of the last star-tracker sample used; -inf: none yet, a cold start is pending.
        self._tracker_time = self.DeclareDiscreteState([0.0 if converged else -math.inf])
        self._gyro = self.DeclareDiscreteState(3)  # the last finite gyro sample
        self._valid = self.DeclareDiscreteState([1.0])
        # A copy of the attitude covariance (P's 3 x 3 block), written with P: as a whole group,
        # Drake outputs it (a state output port) without calling Python, which costs more than
        # the copy (it is read every sample).
        self._attitude_covariance = self.DeclareDiscreteState(_attitude_block(P0))
        if converged:
            self.DeclareInitializationUnrestrictedUpdateEvent(
                lambda c, state: set_groups(state.get_mutable_discrete_state(), self._converged_start(c)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

        # Whole state groups are Drake's state output ports: no Python to read them.
        self.attitude_port = self.DeclareStateOutputPort("attitude", self._q)
        self.angular_velocity_port = self.DeclareVectorOutputPort(
            "angular_velocity", 3,
            lambda c, o: np.subtract(self.gyro_port.Eval(c), c.get_discrete_state(self._b).get_value(),
                                     out=o.get_mutable_value()),
            prerequisites_of_calc={self.discrete_state_ticket(self._b),
                                   self.input_port_ticket(self.gyro_port.get_index())})
        self.gyro_bias_port = self.DeclareStateOutputPort("gyro_bias", self._b)
        self.valid_port = self.DeclareStateOutputPort("valid", self._valid)
        self.attitude_covariance_port = self.DeclareStateOutputPort("attitude_covariance", self._attitude_covariance)
        self._Qc = _process_noise(params)
        self._white_variance, self._walk_variance = params.gyro_white_noise**2, params.gyro_bias_random_walk**2
        self._R = params.star_tracker_sigma**2 * np.eye(3)
        self._propagate = kernels.mekf_propagate if kernels.compiled() else mekf_propagate_numpy

    def _groups(self, q, b, P, t, w):
        return ((self._q, q), (self._b, b), (self._P, P.ravel()), (self._tracker_time, [t]), (self._gyro, w),
                (self._valid, [1.0]), (self._attitude_covariance, _attitude_block(P)))

    def _converged_start(self, context):
        z = self.random_start_port.Eval(context)
        if not np.all(np.isfinite(z)):
            raise RuntimeError("attitude_mekf: random_start is not finite")
        e = self._factor @ z
        q = quaternion_multiply(self._truth[0], rotation_quaternion(e[:3]))
        return self._groups(q / np.linalg.norm(q), self._truth[1] + e[3:], self._P0, 0.0,
                            np.zeros(3))

    def _cold_start(self, context):
        """``(q, b, P, star-tracker time, gyro fallback)`` at the current star-tracker sample."""
        q = self.star_tracker_attitude_port.Eval(context)
        if not np.all(np.isfinite(q)):
            raise RuntimeError("attitude_mekf: the first star-tracker sample is not finite")
        w = self.gyro_port.Eval(context)
        return (q / np.linalg.norm(q), np.zeros(3), cold_covariance(self.params),
                self.star_tracker_sample_time_port.Eval(context)[0], np.where(np.isfinite(w), w, 0.0))

    def latch(self, context) -> None:
        """The start (see the class doc), before the simulator is initialized."""
        groups = (self._converged_start(context) if self.initialization == "converged"
                  else self._groups(*self._cold_start(context)))
        set_groups(context.get_mutable_discrete_state(), groups)

    def _update(self, context, discrete_state) -> None:
        # Once per sample, where every pydrake call and numpy temporary (about 1 us each) costs
        # more than the arithmetic: the groups are read and written in place (discrete_state
        # holds the current state on entry), and the prediction is one call
        # (kernels.mekf_propagate, or its numpy twin).
        group = discrete_state.get_mutable_value
        q, b, P, gyro = group(self._q), group(self._b), group(self._P), group(self._gyro)
        attitude_covariance = group(self._attitude_covariance)
        t_last = discrete_state.get_value(self._tracker_time)[0]
        started = t_last > -math.inf
        if not started:
            q[:], b[:], P_cold, t_last, gyro[:] = self._cold_start(context)
            P[:] = P_cold.ravel()
        t_meas = self.star_tracker_sample_time_port.Eval(context)[0]
        new_sample = t_meas > t_last
        # Normalized and symmetrized at once unless a star-tracker update follows (it uses the
        # propagated q and P as they are).
        ok = self._propagate(q, b, P, gyro, self.gyro_port.Eval(context), self.period, self._white_variance,
                             self._walk_variance, not new_sample, attitude_covariance)
        if new_sample:
            ok = self._star_tracker_update(context, t_meas, q, b, P, gyro, attitude_covariance) and ok
        if new_sample or not started:  # a star-tracker sample used (or the cold start): its time
            discrete_state.set_value(self._tracker_time, [t_meas if new_sample else t_last])
        group(self._valid)[0] = 1.0 if ok else 0.0

    def _star_tracker_update(self, context, t_meas, q, b, P, gyro, attitude_covariance) -> bool:
        """The update with a new star-tracker sample (taken at ``t_meas``), in place on the
        propagated ``q``, ``b``, ``P``; then ``q`` normalized, ``P`` symmetrized. False if the
        sample is not finite (it is skipped)."""
        measured = self.star_tracker_attitude_port.Eval(context)
        P6 = P.reshape(6, 6)
        ok = finite(measured)
        if ok:
            # The attitude the filter predicts for the sample's time.
            w = gyro - b
            q_meas_time = quaternion_multiply(q, rotation_quaternion(-w * (context.get_time() - t_meas)))
            residual = attitude_error(q_meas_time, measured)
            dx, P6 = joseph_update(np.zeros(6), P6, residual, H_STAR_TRACKER, self._R)
            q[:] = rotate_by_increment(q, dx[:3], normalize=True)
            b += dx[3:]
        else:
            q[:] = normalized(q)
        P6 = 0.5 * (P6 + P6.T)
        P[:] = P6.ravel()
        attitude_covariance[:] = _attitude_block(P6)
        return ok
