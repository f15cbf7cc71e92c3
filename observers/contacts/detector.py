"""Contact detection on momentum residuals (paper Sects. 5-6)."""

from __future__ import annotations

import numpy as np

from observers.leaf_system import WitnessFreeLeafSystem


DEFAULT_THRESHOLD_MULTIPLE = 10.0


def residual_channels(n: int, channels: str = "decoupled") -> np.ndarray:
    """Indices of the residual channels to monitor: ``decoupled`` (moment and
    joints, no base linear velocity in the centroid-joints observer) or ``all``."""
    if channels == "decoupled":
        return np.arange(3, 6 + n)
    if channels == "all":
        return np.arange(0, 6 + n)
    raise ValueError(f"channels must be 'decoupled' or 'all', got {channels!r}")


class ContactDetector(WitnessFreeLeafSystem):
    """Raises a contact flag when monitored residuals exceed their thresholds.

    Thresholds per channel, either given (``thresholds``, units of the
    channel) or calibrated: ``threshold_multiple`` (default 10) times each
    channel's RMS over the contact-free ``calibration_window`` (s), with a
    floor of ``threshold_floor``. The default multiple is set from the
    paper-noise runs: over 30 s of trapezoidal motion the centroid-joints
    decoupled residuals stay within about 5.5 times their calibration RMS
    (the motion, not only the sensor noise, shapes them). The flag rises
    once some channel has been above its threshold for ``min_duration``
    and falls once every channel has stayed below ``release_fraction`` of
    its threshold for ``min_duration`` (hysteresis), so isolated spikes do
    not toggle it. Updated every ``period`` from the residuals of the
    previous sample.

    Input port: ``residuals`` (6+n), an observer's output.
    Output ports: ``contact`` (1: 1 or 0), ``detection_time`` (1, s: when
    the flag last rose; -1 before any detection), ``fired_channels`` (6+n:
    1 for every channel above its threshold since the flag rose),
    ``thresholds`` (6+n; 0 for unmonitored channels and before calibration).
    """

    def __init__(self, n: int, period: float, channels: str = "decoupled", thresholds=None,
                 threshold_multiple: float = DEFAULT_THRESHOLD_MULTIPLE, calibration_window=(0.5, 2.0),
                 min_duration: float = 0.01, release_fraction: float = 0.5, threshold_floor: float = 1e-3):
        super().__init__()
        self.set_name("contact_detector")
        size = 6 + n
        self._channels = residual_channels(n, channels)
        self._mask = np.zeros(size)
        self._mask[self._channels] = 1.0
        if thresholds is not None:
            thresholds = np.asarray(thresholds, float)
            if thresholds.shape != (size,) or np.any(thresholds[self._channels] <= 0):
                raise ValueError(f"thresholds must be {size} values, positive on the monitored channels")
        if not threshold_multiple > 0 or not min_duration >= 0 or not 0 < release_fraction < 1:
            raise ValueError("threshold_multiple > 0, min_duration >= 0 and 0 < release_fraction < 1 are required")
        start, end = calibration_window
        if thresholds is None and not 0 <= start < end:
            raise ValueError(f"calibration_window must be [start, end) with 0 <= start < end, got {calibration_window}")
        self.period, self._multiple, self._floor = period, threshold_multiple, threshold_floor
        self._window = (start, end)
        self._min_duration, self._release = min_duration, release_fraction
        self._size = size
        self.residuals_port = self.DeclareVectorInputPort("residuals", size)
        # [flag, detection time, time above, time below, calibration count, calibrated?,
        #  sum of squares (size), thresholds (size), fired (size)]
        initial = np.zeros(6 + 3 * size)
        initial[1] = -1.0
        if thresholds is not None:
            initial[5] = 1.0
            initial[6 + size:6 + 2 * size] = thresholds * self._mask
        self._state = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.contact_port = self.DeclareVectorOutputPort(
            "contact", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[0]), prerequisites_of_calc=ticket)
        self.detection_time_port = self.DeclareVectorOutputPort(
            "detection_time", 1, lambda c, o: o.SetAtIndex(0, self._x(c)[1]), prerequisites_of_calc=ticket)
        self.fired_channels_port = self.DeclareVectorOutputPort(
            "fired_channels", size, lambda c, o: o.SetFromVector(self._x(c)[6 + 2 * size:]), prerequisites_of_calc=ticket)
        self.thresholds_port = self.DeclareVectorOutputPort(
            "thresholds", size, lambda c, o: o.SetFromVector(self._x(c)[6 + size:6 + 2 * size]),
            prerequisites_of_calc=ticket)

    def _x(self, context):
        return context.get_discrete_state(self._state).get_value()

    def _update(self, context, discrete_state) -> None:
        x = self._x(context).copy()
        size, h, t = self._size, self.period, context.get_time()
        r = np.abs(self.residuals_port.Eval(context))
        if not np.all(np.isfinite(r)):
            return  # nothing to judge: hold the state
        squares, thresholds, fired = x[6:6 + size], x[6 + size:6 + 2 * size], x[6 + 2 * size:]
        if x[5] == 0.0:  # calibrating
            start, end = self._window
            if start <= t < end:
                squares += r * r
                x[4] += 1
            elif t >= end:
                if x[4] == 0:
                    raise RuntimeError("contact_detector: no sample fell in the calibration window")
                rms = np.sqrt(squares / x[4])
                thresholds[:] = np.maximum(self._multiple * rms, self._floor) * self._mask
                x[5] = 1.0
        if x[5] == 1.0:
            above = (r > thresholds) & (self._mask > 0)
            if x[0] == 0.0:
                x[2] = x[2] + h if above.any() else 0.0
                if above.any() and x[2] >= self._min_duration - 1e-12:
                    x[0], x[1], x[3] = 1.0, t, 0.0
                    fired[:] = above
            else:
                fired[:] = np.maximum(fired, above)
                below = np.all(r[self._channels] < self._release * thresholds[self._channels])
                x[3] = x[3] + h if below else 0.0
                if below and x[3] >= self._min_duration - 1e-12:
                    x[0], x[2] = 0.0, 0.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)
