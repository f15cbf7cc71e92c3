"""Base attitude from a gyro and a star tracker: multiplicative EKF (paper Sect. 6.2, ref. 26)."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import LeafSystem

from observers.base_velocity_kalman import discretize, joseph_update
from observers.dynamics import skew
from observers.quaternions import attitude_error, quaternion_multiply, rotation_quaternion  # noqa: F401


@dataclasses.dataclass
class AttitudeFilterParameters:
    """Noise levels the MEKF assumes (normally those of the sensors)."""

    star_tracker_sigma: float  # rad, per axis
    gyro_white_noise: float  # rad/s^(1/2), sigma_v of eq. 36
    gyro_bias_random_walk: float  # rad/s^(3/2), sigma_u of eq. 36
    initial_gyro_bias_sigma: float = 1e-5  # rad/s, a priori uncertainty of the bias


class AttitudeMEKF(LeafSystem):
    """Multiplicative EKF on the base attitude quaternion with gyro-bias states.

    Error state ``[delta_theta (body frame); delta_b]`` (6). Propagation every
    ``period`` with the gyro sample of the previous tick:
    ``q <- q (x) exp((w_m - b) dt / 2)``, covariance by the Crassidis-Markley
    process noise (``sigma_v^2 dt + sigma_u^2 dt^3/3`` on the angle,
    ``sigma_u^2 dt`` on the bias). Star-tracker update whenever a new sample
    appears (mapped to the current time with the estimated rate), Joseph
    form, then the reset ``q <- q (x) exp(delta_theta / 2)``,
    ``b <- b + delta_b``; the quaternion is renormalized every step.

    Input ports: ``gyro`` (3, rad/s, B), ``star_tracker_attitude`` (4),
    ``star_tracker_sample_time`` (1, s).
    Output ports: ``attitude`` (4, ``R_WB`` as ``[w, x, y, z]``),
    ``angular_velocity`` (3, rad/s, the current gyro sample minus the
    estimated bias; a non-finite sample stays non-finite, for the blocks
    that read it to see and flag), ``gyro_bias`` (3), ``attitude_covariance`` (9, rad^2),
    ``valid`` (1: 0 after a step that met a non-finite input; a non-finite
    gyro sample is replaced by the last finite one, a non-finite star-tracker
    sample is skipped).
    """

    def __init__(self, period: float, params: AttitudeFilterParameters):
        super().__init__()
        self.set_name("attitude_mekf")
        for name in ("star_tracker_sigma", "gyro_white_noise", "initial_gyro_bias_sigma"):
            if not getattr(params, name) > 0:
                raise ValueError(f"attitude_filter.{name} must be > 0, got {getattr(params, name)!r}")
        if params.gyro_bias_random_walk < 0:
            raise ValueError("attitude_filter.gyro_bias_random_walk must be >= 0")
        self.period, self.params = period, params
        self.gyro_port = self.DeclareVectorInputPort("gyro", 3)
        self.star_tracker_attitude_port = self.DeclareVectorInputPort("star_tracker_attitude", 4)
        self.star_tracker_sample_time_port = self.DeclareVectorInputPort("star_tracker_sample_time", 1)
        # [q (4); b (3); P (36); time of the last star-tracker sample used (1);
        #  last finite gyro sample (3); inputs finite? (1)]
        self._state = self.DeclareDiscreteState(np.concatenate([[1.0], np.zeros(3 + 3 + 36 + 1 + 3), [1.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.attitude_port = self.DeclareVectorOutputPort(
            "attitude", 4, lambda c, o: o.SetFromVector(self._value(c)[0:4]), prerequisites_of_calc=ticket)
        self.angular_velocity_port = self.DeclareVectorOutputPort(
            "angular_velocity", 3, lambda c, o: o.SetFromVector(self.gyro_port.Eval(c) - self._value(c)[4:7]),
            prerequisites_of_calc={self.xd_ticket(), self.input_port_ticket(self.gyro_port.get_index())})
        self.DeclareVectorOutputPort("gyro_bias", 3, lambda c, o: o.SetFromVector(self._value(c)[4:7]),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("valid", 1, lambda c, o: o.SetAtIndex(0, self._value(c)[47]),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "attitude_covariance", 9, lambda c, o: o.SetFromVector(self._value(c)[7:43].reshape(6, 6)[:3, :3].ravel()),
            prerequisites_of_calc=ticket)
        Qc = np.zeros((6, 6))
        Qc[:3, :3] = params.gyro_white_noise**2 * np.eye(3)
        Qc[3:, 3:] = params.gyro_bias_random_walk**2 * np.eye(3)
        self._Qc = Qc
        self._R = params.star_tracker_sigma**2 * np.eye(3)

    def _value(self, context):
        return context.get_discrete_state(self._state).get_value()


    def latch(self, context) -> None:
        """Start at the current star-tracker sample with zero bias."""
        p = self.params
        P0 = np.diag([p.star_tracker_sigma**2] * 3 + [p.initial_gyro_bias_sigma**2] * 3)
        q = self.star_tracker_attitude_port.Eval(context)
        if not np.all(np.isfinite(q)):
            raise RuntimeError("attitude_mekf: the first star-tracker sample is not finite")
        w = self.gyro_port.Eval(context)
        context.SetDiscreteState(self._state, np.concatenate([
            q / np.linalg.norm(q), np.zeros(3), P0.ravel(), self.star_tracker_sample_time_port.Eval(context),
            np.where(np.isfinite(w), w, 0.0), [1.0]]))

    def _update(self, context, discrete_state) -> None:
        value = self._value(context)
        q, b, P, t_last = value[0:4], value[4:7].copy(), value[7:43].reshape(6, 6), value[43]
        w_measured = self.gyro_port.Eval(context)
        ok = bool(np.all(np.isfinite(w_measured)))
        w_measured = w_measured if ok else value[44:47]  # the last finite sample stands in
        w = w_measured - b
        dt = self.period
        F = np.zeros((6, 6))
        F[:3, :3] = -skew(w)
        F[:3, 3:] = -np.eye(3)
        Phi, Q = discretize(F, self._Qc, dt)
        q = quaternion_multiply(q, rotation_quaternion(w * dt))
        P = Phi @ P @ Phi.T + Q
        t_meas = self.star_tracker_sample_time_port.Eval(context)[0]
        if t_meas > t_last:
            measured = self.star_tracker_attitude_port.Eval(context)
            if np.all(np.isfinite(measured)):  # a non-finite sample is skipped
                # The attitude the filter predicts for the sample's time.
                q_meas_time = quaternion_multiply(q, rotation_quaternion(-w * (context.get_time() - t_meas)))
                residual = attitude_error(q_meas_time, measured)
                H = np.hstack([np.eye(3), np.zeros((3, 3))])
                dx, P = joseph_update(np.zeros(6), P, residual, H, self._R)
                q = quaternion_multiply(q, rotation_quaternion(dx[:3]))
                b = b + dx[3:]
            else:
                ok = False
            t_last = t_meas
        q = q / np.linalg.norm(q)
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            np.concatenate([q, b, (0.5 * (P + P.T)).ravel(), [t_last], w_measured, [float(ok)]]))
