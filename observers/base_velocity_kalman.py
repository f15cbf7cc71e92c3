"""Base linear velocity from an IMU and a camera (paper Sect. 6.2, eqs. 37-38)."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import LeafSystem

from observers.dynamics import skew


@dataclasses.dataclass
class KalmanFilterParameters:
    """Noise levels the filter assumes (normally those of the sensors)."""

    camera_sigma: float  # m, per axis
    accelerometer_white_noise: float  # m/s^(3/2), sigma_v of eq. 36
    accelerometer_bias_random_walk: float  # m/s^(5/2), sigma_u of eq. 36
    initial_velocity_sigma: float = 0.05  # m/s, a priori uncertainty of v_b
    initial_accelerometer_bias_sigma: float = 0.005  # m/s^2, a priori uncertainty of the bias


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


def joseph_update(x, P, residual, H, R):
    """Kalman measurement update with the Joseph-form covariance."""
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    A = np.eye(len(x)) - K @ H
    return x + K @ residual, A @ P @ A.T + K @ R @ K.T


class BaseVelocityKalmanFilter(LeafSystem):
    """Kalman filter for the target position ``p_bt`` and base velocity ``v_b``.

    Kinematics of eq. 37 in the rotating base frame B:
    ``dp_bt/dt = -w_b x p_bt - v_b``, ``dv_b/dt = -w_b x v_b + a_b``, with the
    accelerometer giving ``a_b + b_a + noise``. The state also carries the
    accelerometer bias ``b_a`` (a random walk): the paper's 2-vector state
    ``[p_bt; v_b]`` ignores it, and a 3 mm/s^2 initial bias (Table 2) would
    then bias the velocity by millimetres per second while the covariance
    claims less, so we estimate it. Measurement: the camera's ``p_bt``
    (eq. 38), taken at ``sample_time`` up to one filter period earlier; the
    filter maps it back with ``p(t_m) = p(t) - (t - t_m) dp/dt``.

    Prediction every ``period`` with the gyro and accelerometer samples of
    the previous tick (the sample at the start of the interval); camera
    update whenever a new camera sample appears. Covariances: accelerometer
    white noise ``sigma_v^2`` (velocity random walk), bias random walk
    ``sigma_u^2``, camera ``sigma^2`` per axis; the gyro noise enters only
    through ``w x p`` and is negligible (1e-6 m/s for 3 m).

    Input ports: ``angular_velocity`` (3, rad/s, gyro, B), ``acceleration``
    (3, m/s^2, accelerometer, B), ``camera_position`` (3, m, B),
    ``camera_sample_time`` (1, s).
    Output ports: ``base_linear_velocity`` (3, m/s, B), ``target_position``
    (3, m, B), ``accelerometer_bias`` (3, m/s^2), ``velocity_covariance``
    (9, row-major 3x3, (m/s)^2), ``valid`` (1: 0 after a step that met a
    non-finite input; such IMU samples are replaced by the last finite ones
    and such camera samples skipped, so the filter only predicts through
    them and its covariance says so).
    """

    def __init__(self, period: float, params: KalmanFilterParameters, initial_velocity=(0.0, 0.0, 0.0)):
        super().__init__()
        self.set_name("base_velocity_kalman_filter")
        for name in ("camera_sigma", "accelerometer_white_noise", "initial_velocity_sigma",
                     "initial_accelerometer_bias_sigma"):
            if not getattr(params, name) > 0:
                raise ValueError(f"kalman_filter.{name} must be > 0, got {getattr(params, name)!r}")
        if params.accelerometer_bias_random_walk < 0:
            raise ValueError("kalman_filter.accelerometer_bias_random_walk must be >= 0")
        self.period, self.params = period, params
        self._v0 = np.asarray(initial_velocity, float)
        self.angular_velocity_port = self.DeclareVectorInputPort("angular_velocity", 3)
        self.acceleration_port = self.DeclareVectorInputPort("acceleration", 3)
        self.camera_position_port = self.DeclareVectorInputPort("camera_position", 3)
        self.camera_sample_time_port = self.DeclareVectorInputPort("camera_sample_time", 1)
        # [x = (p, v, b) (9); P (81); time of the last camera sample used (1);
        #  last finite gyro and accelerometer samples (6); inputs finite? (1)]
        self._state = self.DeclareDiscreteState(9 + 81 + 1 + 6 + 1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("target_position", 3, lambda c, o: o.SetFromVector(self._x(c)[0:3]),
                                     prerequisites_of_calc=ticket)
        self.base_linear_velocity_port = self.DeclareVectorOutputPort(
            "base_linear_velocity", 3, lambda c, o: o.SetFromVector(self._x(c)[3:6]), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("accelerometer_bias", 3, lambda c, o: o.SetFromVector(self._x(c)[6:9]),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "velocity_covariance", 9, lambda c, o: o.SetFromVector(self._P(c)[3:6, 3:6].ravel()),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "valid", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._state).get_value()[97]),
            prerequisites_of_calc=ticket)
        E = np.eye(3)
        self._Qc = np.zeros((9, 9))
        self._Qc[3:6, 3:6] = params.accelerometer_white_noise**2 * E
        self._Qc[6:9, 6:9] = params.accelerometer_bias_random_walk**2 * E
        self._R = params.camera_sigma**2 * E

    def _x(self, context):
        return context.get_discrete_state(self._state).get_value()[:9]

    def _P(self, context):
        return context.get_discrete_state(self._state).get_value()[9:90].reshape(9, 9)

    def _pack(self, x, P, t_last, imu, ok):
        return np.concatenate([x, P.ravel(), [t_last], imu, [float(ok)]])

    def latch(self, context) -> None:
        """Start at the current camera sample, ``v_b = initial_velocity``, zero bias."""
        p = self.params
        P0 = np.diag([p.camera_sigma**2] * 3 + [p.initial_velocity_sigma**2] * 3
                     + [p.initial_accelerometer_bias_sigma**2] * 3)
        camera = self.camera_position_port.Eval(context)
        if not np.all(np.isfinite(camera)):
            raise RuntimeError("base_velocity_kalman_filter: the first camera sample is not finite")
        x0 = np.concatenate([camera, self._v0, np.zeros(3)])
        imu = np.concatenate([self.angular_velocity_port.Eval(context), self.acceleration_port.Eval(context)])
        imu = np.where(np.isfinite(imu), imu, 0.0)
        context.SetDiscreteState(self._state, self._pack(x0, P0, self.camera_sample_time_port.Eval(context)[0], imu, True))

    def _update(self, context, discrete_state) -> None:
        value = context.get_discrete_state(self._state).get_value()
        x, P, t_last = value[:9].copy(), value[9:90].reshape(9, 9), value[90]
        # A non-finite IMU sample is not used: the last finite one stands in for it.
        imu = np.concatenate([self.angular_velocity_port.Eval(context), self.acceleration_port.Eval(context)])
        ok = bool(np.all(np.isfinite(imu)))
        imu = imu if ok else value[91:97]
        w, a = imu[:3], imu[3:]
        W = skew(w)
        E, Z = np.eye(3), np.zeros((3, 3))
        # F = [[-W, -1, 0], [0, -W, -1], [0, 0, 0]]
        F = np.zeros((9, 9))
        F[0:3, 0:3] = F[3:6, 3:6] = -W
        F[0:3, 3:6] = F[3:6, 6:9] = -E
        Phi, Q = discretize(F, self._Qc, self.period)
        B = np.zeros((9, 3))
        B[3:6] = E
        G = (np.eye(9) * self.period + F * self.period**2 / 2 + F @ F * self.period**3 / 6) @ B
        x = Phi @ x + G @ a
        P = Phi @ P @ Phi.T + Q
        t_meas = self.camera_sample_time_port.Eval(context)[0]
        if t_meas > t_last:
            camera = self.camera_position_port.Eval(context)
            if np.all(np.isfinite(camera)):  # a non-finite sample is skipped
                lag = context.get_time() - t_meas
                H = np.hstack([E + lag * W, lag * E, Z])
                x, P = joseph_update(x, P, camera - H @ x, H, self._R)
            else:
                ok = False
            t_last = t_meas
        discrete_state.get_mutable_vector(self._state).SetFromVector(self._pack(x, 0.5 * (P + P.T), t_last, imu, ok))
