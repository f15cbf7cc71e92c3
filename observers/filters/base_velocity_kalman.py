"""Base linear velocity from an IMU and a camera (paper Sect. 6.2, eqs. 37-38)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np


import observers.kernels as kernels
from observers.dynamics import skew
from observers.filters.kalman import (
    FILTER_INITIALIZATIONS,
    RateDiscretization,
    covariance_factor,
    declare_group_output,
    discretize,
    joseph_update,
    set_groups,
    steady_state_covariance,
)
from observers.health import finite
from observers.leaf_system import WitnessFreeLeafSystem

KALMAN_FILTER_MODELS = ("paper", "bias_estimating")


@dataclasses.dataclass
class KalmanFilterParameters:
    """The filter's model and the noise levels it assumes (normally those of the sensors).

    ``model``: ``paper`` is eqs. 37-38 as written, state ``[p_bt; v_b]``;
    ``bias_estimating`` adds the accelerometer bias ``b_a`` (a random walk)
    to the state. The paper's filter does not model the bias, so its velocity
    process noise must cover it: see ``velocity_process_noise``.
    """

    camera_sigma: float  # m, per axis
    accelerometer_white_noise: float  # m/s^(3/2), sigma_v of eq. 36
    accelerometer_bias_random_walk: float  # m/s^(5/2), sigma_u of eq. 36 (bias_estimating)
    initial_velocity_sigma: float = 0.05  # m/s, a priori uncertainty of v_b (cold start)
    initial_accelerometer_bias_sigma: float = 0.005  # m/s^2, a priori uncertainty of the bias (cold start)
    model: str = "bias_estimating"  # paper | bias_estimating
    unmodelled_accelerometer_bias: float = 0.0  # m/s^2 per axis: the bias the paper model must absorb
    process_noise_scale: float = 1.0  # multiplies the velocity process noise sigma

    def validate(self) -> None:
        if self.model not in KALMAN_FILTER_MODELS:
            raise ValueError(f"kalman_filter.model: must be one of {', '.join(KALMAN_FILTER_MODELS)}; "
                             f"got {self.model!r}")
        for name in ("camera_sigma", "accelerometer_white_noise", "initial_velocity_sigma",
                     "initial_accelerometer_bias_sigma", "process_noise_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"kalman_filter.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("accelerometer_bias_random_walk", "unmodelled_accelerometer_bias"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"kalman_filter.{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def size(self) -> int:
        return 9 if self.model == "bias_estimating" else 6


def velocity_process_noise(params: KalmanFilterParameters, camera_period: float) -> float:
    """Velocity random-walk intensity sigma (m/s^(3/2)) the filter's model assumes.

    ``bias_estimating``: the accelerometer white noise. ``paper``: the bias
    ``b`` it does not model moves the velocity by ``b T`` between two camera
    updates ``T`` apart, so its velocity random walk is widened until its
    variance over ``T`` matches that square: ``sigma^2 = sigma_v^2 + b^2 T``
    (for Table 2, 3 mm/s^2 at 3 Hz: 1.7e-3 m/s^(3/2), 18 times the white
    noise). Both times ``process_noise_scale``.
    """
    return float(np.sqrt(_velocity_process_variance(params, camera_period)))


def _velocity_process_variance(params: KalmanFilterParameters, camera_period: float) -> float:
    variance = params.accelerometer_white_noise**2
    if params.model == "paper":
        variance += params.unmodelled_accelerometer_bias**2 * camera_period
    return params.process_noise_scale**2 * variance


def _model(params: KalmanFilterParameters, camera_period: float):
    """``F`` at zero base rate, its input ``B`` and process noise ``Qc``."""
    n = params.size
    F, Qc, B = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, 3))
    E = np.eye(3)
    F[0:3, 3:6] = -E
    Qc[3:6, 3:6] = _velocity_process_variance(params, camera_period) * E
    if n == 9:
        F[3:6, 6:9] = -E
        Qc[6:9, 6:9] = params.accelerometer_bias_random_walk**2 * E
    B[3:6] = E
    return F, Qc, B


def _rate_generators(n: int) -> list[np.ndarray]:
    """``dF/dw_i``: ``F = F0 + sum_i w_i dF/dw_i`` has ``-[w]^`` on the ``p_bt`` and ``v_b`` blocks
    (eq. 37's ``-w_b x``)."""
    out = []
    for axis in np.eye(3):
        G = np.zeros((n, n))
        G[0:3, 0:3] = G[3:6, 3:6] = -skew(axis)
        out.append(G)
    return out


def _measurement_matrix(n: int, lag: float, W: np.ndarray) -> np.ndarray:
    """``H`` of a camera sample ``lag`` old: ``p(t_m) = p(t) - lag dp/dt``."""
    E = np.eye(3)
    H = np.zeros((3, n))
    H[:, 0:3], H[:, 3:6] = E + lag * W, lag * E
    return H


def _velocity_block(P: np.ndarray) -> np.ndarray:
    """The covariance of ``v_b``, P's 3 x 3 block, row-major (9)."""
    return P[3:6, 3:6].ravel()


def cold_covariance(params: KalmanFilterParameters) -> np.ndarray:
    """The a priori covariance of a cold start (at the first camera sample)."""
    sigmas = [params.camera_sigma] * 3 + [params.initial_velocity_sigma] * 3
    if params.size == 9:
        sigmas += [params.initial_accelerometer_bias_sigma] * 3
    return np.diag(np.square(sigmas))


@functools.lru_cache(maxsize=32)
def _steady_state(params_key, period: float, camera_period: float) -> np.ndarray:
    params = KalmanFilterParameters(*params_key)
    F, Qc, _ = _model(params, camera_period)
    Phi, Q = discretize(F, Qc, period)
    n = params.size
    P = steady_state_covariance(Phi, Q, lambda lag: _measurement_matrix(n, lag, np.zeros((3, 3))),
                                params.camera_sigma**2 * np.eye(3), cold_covariance(params), period, camera_period,
                                what="kalman_filter.initialization: converged")
    P.setflags(write=False)
    return P


def converged_covariance(params: KalmanFilterParameters, period: float, camera_period: float) -> np.ndarray:
    """The filter's periodic steady-state covariance just after a camera update, at zero
    base rate: where it settles after running long enough (about a minute for
    ``bias_estimating`` with Table-2 noise)."""
    params.validate()
    return np.array(_steady_state(dataclasses.astuple(params), period, camera_period))


def kalman_propagate_numpy(x, P, imu, imu_measured, table, finish: bool, velocity, velocity_covariance) -> bool:
    """``kernels.kalman_propagate`` in numpy (its reference): the filter's prediction over one step,
    in place on ``x`` (n), ``P`` (n n), ``imu`` (6) and, with ``finish``, ``velocity`` (3) and
    ``velocity_covariance`` (9); ``table`` is ``RateDiscretization.table``."""
    ok = finite(imu_measured)
    if ok:
        imu[:] = imu_measured
    n = len(x)
    Phi, Q, G = RateDiscretization.at(table, n, imu[:3])
    x[:] = Phi @ x + G @ imu[3:]
    Pn = Phi @ P.reshape(n, n) @ Phi.T + Q
    if finish:
        Pn = 0.5 * (Pn + Pn.T)
        velocity[:] = x[3:6]
        velocity_covariance[:] = _velocity_block(Pn)
    P[:] = Pn.ravel()
    return ok


class BaseVelocityKalmanFilter(WitnessFreeLeafSystem):
    """Kalman filter for the target position ``p_bt`` and base velocity ``v_b``.

    Kinematics of eq. 37 in the rotating base frame B:
    ``dp_bt/dt = -w_b x p_bt - v_b``, ``dv_b/dt = -w_b x v_b + a_b``, with the
    accelerometer giving ``a_b + b_a + noise``. With ``model:
    bias_estimating`` the state also carries the accelerometer bias ``b_a``
    (a random walk, ``db_a/dt = w_u``; the velocity rate reads ``a_m - b_a``);
    with ``model: paper`` it does not, and the velocity process noise covers
    it (``velocity_process_noise``). Measurement: the camera's ``p_bt``
    (eq. 38), taken at ``sample_time`` up to one filter period earlier; the
    filter maps it back with ``p(t_m) = p(t) - (t - t_m) dp/dt``.

    Prediction every ``period`` with the gyro and accelerometer samples of
    the previous tick (the sample at the start of the interval); camera
    update whenever a new camera sample appears. Covariances: velocity random
    walk ``velocity_process_noise^2``, bias random walk ``sigma_u^2``,
    camera ``sigma^2`` per axis; the gyro noise enters only through ``w x p``
    and is negligible (1e-6 m/s for 3 m).

    Start (``initialization``). ``converged``: at ``t = 0`` the filter has
    run long enough and has just used the camera sample of ``t = 0``: its
    covariance is ``converged_covariance`` and its estimate
    ``true_initial_state + L z``, ``L L^T`` that covariance and ``z`` the
    standard normals at input ``random_start`` (a Drake ``RandomSource``:
    the diagram's random context, i.e. the scenario's seed, draws them). Set
    in an initialization event (the first phase, unrestricted), so no helper
    is needed. ``cold``: it starts at the first camera sample it sees,
    ``v_b = initial_velocity``, zero bias and ``cold_covariance``: at
    ``latch`` (``diagrams.build.latch_sample_holds``) if that is called, else
    at its first update, with the same numbers from then on (its outputs
    before that update are ``[0; initial_velocity; 0]``).

    Input ports: ``angular_velocity`` (3, rad/s, gyro, B), ``acceleration``
    (3, m/s^2, accelerometer, B), ``camera_position`` (3, m, B),
    ``camera_sample_time`` (1, s), and with ``converged``
    ``random_start`` (6 or 9, standard normal).
    Output ports: ``base_linear_velocity`` (3, m/s, B), ``target_position``
    (3, m, B), ``accelerometer_bias`` (3, m/s^2; ``bias_estimating`` only),
    ``velocity_covariance`` (9, row-major 3x3, (m/s)^2),
    ``velocity_correction`` (3, m/s, B: the change of ``v_b`` at the last
    camera update), ``correction_time`` (1, s: the time of that update; 0,
    with a zero correction, before the first), ``valid`` (1: 0 after a step that met a
    non-finite input; such IMU samples are replaced by the last finite ones
    and such camera samples skipped, so the filter only predicts through
    them and its covariance says so).
    """

    def __init__(self, period: float, params: KalmanFilterParameters, camera_period: float,
                 initialization: str = "cold", initial_velocity=(0.0, 0.0, 0.0), true_initial_state=None):
        super().__init__()
        self.set_name("base_velocity_kalman_filter")
        params.validate()
        if not camera_period > 0:
            raise ValueError(f"camera_period must be > 0, got {camera_period!r}")
        if initialization not in FILTER_INITIALIZATIONS:
            raise ValueError(f"kalman_filter.initialization: must be one of {', '.join(FILTER_INITIALIZATIONS)}; "
                             f"got {initialization!r}")
        self.period, self.params, self.camera_period = period, params, camera_period
        self.initialization = initialization
        n = self._n = params.size
        self._v0 = np.asarray(initial_velocity, float)
        self.angular_velocity_port = self.DeclareVectorInputPort("angular_velocity", 3)
        self.acceleration_port = self.DeclareVectorInputPort("acceleration", 3)
        self.camera_position_port = self.DeclareVectorInputPort("camera_position", 3)
        self.camera_sample_time_port = self.DeclareVectorInputPort("camera_sample_time", 1)

        converged = initialization == "converged"
        if converged:
            if true_initial_state is None or np.shape(true_initial_state) != (n,):
                raise ValueError(f"initialization converged needs true_initial_state, {n} numbers for model "
                                 f"{params.model} ([p_bt; v_b{'; b_a' if n == 9 else ''}]), got {true_initial_state!r}")
            self._truth = np.asarray(true_initial_state, float)
            P0 = converged_covariance(params, period, camera_period)
            self._P0, self._factor = P0, covariance_factor(P0)
            self.random_start_port = self.DeclareVectorInputPort("random_start", n)
            x0 = self._truth
        else:
            x0, P0 = np.concatenate([np.zeros(3), self._v0, np.zeros(n - 6)]), cold_covariance(params)
        self._x = self.DeclareDiscreteState(x0)  # [p_bt; v_b (; b_a)]
        self._P = self.DeclareDiscreteState(P0.ravel())
        # The time of the last camera sample used; -inf: none yet, a cold start is pending.
        self._camera_time = self.DeclareDiscreteState([0.0 if converged else -math.inf])
        self._imu = self.DeclareDiscreteState(6)  # the last finite gyro and accelerometer samples
        self._valid = self.DeclareDiscreteState([1.0])
        self._correction_time = self.DeclareDiscreteState(1)  # of the last camera update
        self._correction = self.DeclareDiscreteState(3)  # dv at that update
        # Copies of v_b (x[3:6]) and of its covariance (P's 3 x 3 block), written with x and P:
        # as whole groups, Drake outputs them (state output ports) without calling Python, which
        # costs more than the copy (they are read every sample).
        self._velocity = self.DeclareDiscreteState(x0[3:6])
        self._velocity_covariance = self.DeclareDiscreteState(_velocity_block(P0))
        if converged:
            self.DeclareInitializationUnrestrictedUpdateEvent(
                lambda c, state: set_groups(state.get_mutable_discrete_state(), self._converged_start(c)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

        def output(name, size, group, value):
            return declare_group_output(self, name, size, group, value)

        self.target_position_port = output("target_position", 3, self._x, lambda x: x[0:3])
        # Whole state groups are Drake's state output ports: no Python to read them.
        self.base_linear_velocity_port = self.DeclareStateOutputPort("base_linear_velocity", self._velocity)
        if n == 9:
            self.accelerometer_bias_port = output("accelerometer_bias", 3, self._x, lambda x: x[6:9])
        self.velocity_covariance_port = self.DeclareStateOutputPort("velocity_covariance", self._velocity_covariance)
        self.velocity_correction_port = self.DeclareStateOutputPort("velocity_correction", self._correction)
        self.correction_time_port = self.DeclareStateOutputPort("correction_time", self._correction_time)
        self.valid_port = self.DeclareStateOutputPort("valid", self._valid)

        F, Qc, B = _model(params, camera_period)
        self._F0, self._Qc, self._B = F, Qc, B
        self._discretization = RateDiscretization(F, _rate_generators(n), Qc, period, B)
        self._R = params.camera_sigma**2 * np.eye(3)
        self._propagate = kernels.kalman_propagate if kernels.compiled() else kalman_propagate_numpy

    def _imu_sample(self, context):
        return np.concatenate([self.angular_velocity_port.Eval(context), self.acceleration_port.Eval(context)])

    def _groups(self, x, P, t_camera, imu):
        return ((self._x, x), (self._P, P.ravel()), (self._camera_time, [t_camera]), (self._imu, imu),
                (self._valid, [1.0]), (self._correction_time, [0.0]), (self._correction, np.zeros(3)),
                (self._velocity, x[3:6]), (self._velocity_covariance, _velocity_block(P)))

    def _converged_start(self, context):
        z = self.random_start_port.Eval(context)
        if not np.all(np.isfinite(z)):
            raise RuntimeError("base_velocity_kalman_filter: random_start is not finite")
        return self._groups(self._truth + self._factor @ z, self._P0, 0.0, np.zeros(6))

    def _cold_start(self, context):
        """``(x, P, camera time, IMU fallback)`` at the current camera sample."""
        camera = self.camera_position_port.Eval(context)
        if not np.all(np.isfinite(camera)):
            raise RuntimeError("base_velocity_kalman_filter: the first camera sample is not finite")
        x = np.concatenate([camera, self._v0, np.zeros(self._n - 6)])
        imu = self._imu_sample(context)
        return x, cold_covariance(self.params), self.camera_sample_time_port.Eval(context)[0], \
            np.where(np.isfinite(imu), imu, 0.0)

    def latch(self, context) -> None:
        """The start (see the class doc), before the simulator is initialized."""
        groups = (self._converged_start(context) if self.initialization == "converged"
                  else self._groups(*self._cold_start(context)))
        set_groups(context.get_mutable_discrete_state(), groups)

    def _update(self, context, discrete_state) -> None:
        # Once per sample, where every pydrake call and numpy temporary (about 1 us each) costs
        # more than the arithmetic: the groups are read and written in place (discrete_state
        # holds the current state on entry), and the prediction is one call
        # (kernels.kalman_propagate, or its numpy twin).
        group = discrete_state.get_mutable_value
        x, P, imu = group(self._x), group(self._P), group(self._imu)
        velocity, velocity_covariance = group(self._velocity), group(self._velocity_covariance)
        t_last = discrete_state.get_value(self._camera_time)[0]
        started = t_last > -math.inf
        if not started:
            x[:], P_cold, t_last, imu[:] = self._cold_start(context)
            P[:] = P_cold.ravel()
        t_meas = self.camera_sample_time_port.Eval(context)[0]
        new_sample = t_meas > t_last
        # Symmetrized at once unless a camera update follows.
        ok = self._propagate(x, P, imu, self._imu_sample(context), self._discretization.table, not new_sample,
                             velocity, velocity_covariance)
        if new_sample:
            ok = self._camera_update(context, discrete_state, t_meas, x, P, imu[:3], velocity,
                                     velocity_covariance) and ok
        if new_sample or not started:  # a camera sample used (or the cold start): its time
            discrete_state.set_value(self._camera_time, [t_meas if new_sample else t_last])
        group(self._valid)[0] = 1.0 if ok else 0.0

    def _camera_update(self, context, discrete_state, t_meas, x, P, w, velocity, velocity_covariance) -> bool:
        """The update with a new camera sample (taken at ``t_meas``), in place on the propagated
        ``x`` and ``P``; then ``P`` symmetrized. False if the sample is not finite (it is skipped)."""
        n = self._n
        camera = self.camera_position_port.Eval(context)
        Pn = P.reshape(n, n)
        ok = finite(camera)
        if ok:
            H = _measurement_matrix(n, context.get_time() - t_meas, skew(w))
            v_before = x[3:6].copy()
            x[:], Pn = joseph_update(x, Pn, camera - H @ x, H, self._R)
            discrete_state.set_value(self._correction_time, [context.get_time()])
            discrete_state.set_value(self._correction, x[3:6] - v_before)
        Pn = 0.5 * (Pn + Pn.T)
        P[:] = Pn.ravel()
        velocity[:] = x[3:6]
        velocity_covariance[:] = _velocity_block(Pn)
        return ok
