"""Sensor noise models and the sensors of the paper's Sect. 6.2.

Ideal signals come from Drake (``Gyroscope``, ``Accelerometer`` on the base,
the plant's joint state); each noisy sensor is a discrete system with its
own rate that samples its ideal input and adds noise drawn from a Drake
``RandomSource`` (seeded by ``diagram.SetRandomContext``, so a scenario's
seed fixes every number). Models:

- gyro and accelerometer, eq. 36, white noise ``sigma_v`` plus a bias
  random walk ``sigma_u``, discretized as Crassidis and Markley:
  ``b[k+1] = b[k] + sigma_u sqrt(dt) N``,
  ``y[k+1] = x[k+1] + (b[k+1] + b[k]) / 2 + sqrt(sigma_v^2/dt + sigma_u^2 dt/12) N``;
- joint encoders and joint rates: white Gaussian;
- joint torque sensors: uniform noise of standard deviation ``sigma``
  (``[-sigma sqrt 3, sigma sqrt 3]``), added to the commanded torque, which
  is already piecewise constant;
- camera (position of the target frame T from the base, in B) and star
  tracker (base attitude): exponentially correlated error, eq. 39,
  ``e[k+1] = K e[k] + sqrt(1 - K^2) N(0, sigma)``, ``K = exp(-1/(f T))``.
  The star tracker's error is a small rotation in its own frame S, which is
  B turned by the tracker's fixed ``misalignment_rad`` ``m`` (a rotation
  vector, default zero): ``q_meas = q (x) exp(m / 2) (x) exp(e / 2)``.

Presets: ``ideal`` (no noise) and ``paper`` (Table 2). The paper gives no
correlation times; we use 0.1 s for both the camera and the star tracker
(``K`` = 0.036 at 3 Hz: nearly white at the sensor rate, which is what the
filters assume), settable per scenario.

Every sampled system here takes its first sample (the one of ``t = 0``) in
an initialization event, so sensors and filters wired by hand are right
without any helper. Drake runs the unrestricted initialization events of
all systems first, then the discrete ones, each phase on the state before
it: the samplers of the plant's state (encoders, rates, camera, star
tracker, gyro) take theirs in the first phase; the accelerometer in the
second, since it reads the plant's accelerations, so the torques of the
controllers that read the other sensors. ``latch(context)`` sets the same state before the simulator is
initialized, for blocks whose own initialization reads these samples
(the observers; ``diagrams.build.latch_sample_holds``).
"""


import dataclasses
import math
import typing

import numpy as np
from pydrake.common import RandomDistribution

from pydrake.systems.primitives import RandomSource

from diagrams.systems.checks import ScenarioError, non_negative, positive, vector3
from observers.kernels import compiled, jit
from observers.leaf_system import WitnessFreeLeafSystem
from observers.quaternions import quaternion_multiply, rotation_matrix, rotation_quaternion

# -- parameters --------------------------------------------------------------------


@dataclasses.dataclass
class ImuNoiseParameters:
    """Eq. 36 noise: ``white_noise`` sigma_v (unit/s^1/2), ``bias_random_walk``
    sigma_u (unit/s^3/2), ``initial_bias`` (unit) per axis of the sensor frame."""

    white_noise: float = 0.0
    bias_random_walk: float = 0.0
    initial_bias: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    def check(self, path: str) -> None:
        non_negative(self.white_noise, f"{path}.white_noise")
        non_negative(self.bias_random_walk, f"{path}.bias_random_walk")
        vector3(self.initial_bias, f"{path}.initial_bias")


@dataclasses.dataclass
class WhiteNoiseParameters:
    sigma: float = 0.0  # standard deviation per sample

    def check(self, path: str) -> None:
        non_negative(self.sigma, f"{path}.sigma")


@dataclasses.dataclass
class CorrelatedNoiseParameters:
    rate: float = 3.0  # Hz
    sigma: float = 0.0  # stationary standard deviation
    correlation_time: float = 0.1  # s, T of eq. 39

    def check(self, path: str, sample_rate: float) -> None:
        """``sample_rate`` (Hz, 0: continuous): the filters that read the sensor."""
        positive(self.rate, f"{path}.rate", "Hz")
        if sample_rate > 0 and self.rate > sample_rate:
            raise ScenarioError(f"{path}.rate: {self.rate} Hz is above the sample rate "
                                f"({sample_rate} Hz) of the filters that read it")
        non_negative(self.sigma, f"{path}.sigma")
        positive(self.correlation_time, f"{path}.correlation_time", "s")


@dataclasses.dataclass
class CameraParameters(CorrelatedNoiseParameters):
    target_position: typing.List[float] = dataclasses.field(
        default_factory=lambda: [3.0, 0.0, 0.0])  # p_WT: the target frame T in the world, m


@dataclasses.dataclass
class StarTrackerParameters(CorrelatedNoiseParameters):
    # rad, in B: the tracker's fixed small rotation from the base (a rotation vector; its
    # mounting error), in every measured attitude and unknown to the MEKF
    misalignment_rad: typing.List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    def check(self, path: str, sample_rate: float) -> None:
        super().check(path, sample_rate)
        vector3(self.misalignment_rad, f"{path}.misalignment_rad")


@dataclasses.dataclass
class SensorParameters:
    gyro: ImuNoiseParameters = dataclasses.field(default_factory=ImuNoiseParameters)  # rad/s
    accelerometer: ImuNoiseParameters = dataclasses.field(default_factory=ImuNoiseParameters)  # m/s^2
    joint_encoders: WhiteNoiseParameters = dataclasses.field(default_factory=WhiteNoiseParameters)  # rad
    joint_rates: WhiteNoiseParameters = dataclasses.field(default_factory=WhiteNoiseParameters)  # rad/s
    joint_torques: WhiteNoiseParameters = dataclasses.field(default_factory=WhiteNoiseParameters)  # N m, uniform
    camera: CameraParameters = dataclasses.field(default_factory=CameraParameters)  # m
    star_tracker: StarTrackerParameters = dataclasses.field(default_factory=StarTrackerParameters)  # rad

    def check(self, path: str, sample_rate: float) -> None:
        """Every field, named ``<path>.<sensor>.<field>``; ``sample_rate`` (Hz, 0: continuous)
        bounds the camera's and star tracker's rates."""
        for name in ("gyro", "accelerometer", "joint_encoders", "joint_rates", "joint_torques"):
            getattr(self, name).check(f"{path}.{name}")
        for name in ("camera", "star_tracker"):
            getattr(self, name).check(f"{path}.{name}", sample_rate)
        vector3(self.camera.target_position, f"{path}.camera.target_position")


def ideal_sensors() -> SensorParameters:
    return SensorParameters()


def paper_sensors() -> SensorParameters:
    """Table 2 of the paper (standard deviations and initial biases)."""
    b_w0 = 0.0017 / 3600.0  # 0.0017 rad/hr in rad/s
    return SensorParameters(
        gyro=ImuNoiseParameters(white_noise=0.316e-6, bias_random_walk=3.162e-10, initial_bias=[b_w0] * 3),
        accelerometer=ImuNoiseParameters(white_noise=9.81e-5, bias_random_walk=6.0e-5, initial_bias=[0.003] * 3),
        joint_encoders=WhiteNoiseParameters(sigma=5e-5),
        joint_rates=WhiteNoiseParameters(sigma=1e-4),
        joint_torques=WhiteNoiseParameters(sigma=0.2),
        camera=CameraParameters(rate=3.0, sigma=0.01, correlation_time=0.1),
        star_tracker=StarTrackerParameters(rate=3.0, sigma=1.04e-4, correlation_time=0.1),
    )


SENSOR_PRESETS = {"ideal": ideal_sensors, "paper": paper_sensors}


def scenario_sensors(preset: str, parameters: "SensorParameters | None", noise_scale: float) -> SensorParameters:
    """A scenario's sensors: ``parameters`` (the preset's with the file's overrides; ``None``: the
    preset's), every noise standard deviation times ``noise_scale`` (``scaled_noise``)."""
    if preset not in SENSOR_PRESETS:
        raise ScenarioError(f"sensors: must be one of {', '.join(SENSOR_PRESETS)}; got {preset!r}")
    return scaled_noise(parameters if parameters is not None else SENSOR_PRESETS[preset](), noise_scale)


def scaled_noise(p: SensorParameters, factor: float) -> SensorParameters:
    """``p`` with every noise standard deviation times ``factor``: the gyro's and the
    accelerometer's white noise, bias random walk and initial bias, and the ``sigma`` of the
    joint encoders, joint rates, joint torques, camera and star tracker. Rates, correlation
    times and the camera's target stay as they are. ``factor`` 1 returns ``p`` itself."""
    if factor == 1.0:
        return p

    def imu(n: ImuNoiseParameters) -> ImuNoiseParameters:
        return dataclasses.replace(n, white_noise=factor * n.white_noise, bias_random_walk=factor * n.bias_random_walk,
                                   initial_bias=[factor * b for b in n.initial_bias])

    return dataclasses.replace(
        p, gyro=imu(p.gyro), accelerometer=imu(p.accelerometer),
        **{name: dataclasses.replace(getattr(p, name), sigma=factor * getattr(p, name).sigma)
           for name in ("joint_encoders", "joint_rates", "joint_torques", "camera", "star_tracker")})


# -- the noise steps, shared by the systems and their statistical tests -----------

def imu_noise_gains(p: ImuNoiseParameters, dt: float) -> tuple[float, float]:
    """The gains of eq. 36's discretization: ``(sigma_u sqrt(dt), sqrt(sigma_v^2/dt + sigma_u^2 dt/12))``
    on the bias walk's and the white noise's standard normals."""
    return p.bias_random_walk * math.sqrt(dt), math.sqrt(p.white_noise**2 / dt + p.bias_random_walk**2 * dt / 12.0)


def imu_noise_step(x, b, w_bias, w_white, p: ImuNoiseParameters, dt: float, gains=None):
    """One sample of eq. 36: returns ``(y[k+1], b[k+1])``. ``gains``: ``imu_noise_gains(p, dt)``,
    if already computed."""
    bias_gain, white_gain = imu_noise_gains(p, dt) if gains is None else gains
    b_next = b + bias_gain * w_bias
    return x + 0.5 * (b_next + b) + white_gain * w_white, b_next


def correlation_factor(rate: float, correlation_time: float) -> float:
    """``K = exp(-1 / (f T))`` of eq. 39."""
    return math.exp(-1.0 / (rate * correlation_time))


def correlated_noise_step(e, w, sigma: float, K: float):
    """One sample of eq. 39 (``w`` standard normal)."""
    return K * e + math.sqrt(1.0 - K * K) * sigma * w


def uniform_noise(u, sigma: float):
    """Zero-mean uniform noise of standard deviation ``sigma`` from ``u`` in [0, 1)."""
    return sigma * math.sqrt(3.0) * (2.0 * u - 1.0)


# -- faults -------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Fault:
    """A sensor fault during ``[start, end)`` (s), on one channel or all (``channel=-1``).

    Kinds: ``outage`` (no sample is taken: camera, star tracker), ``freeze``
    (the sensor repeats its last sample), ``spike`` (adds ``magnitude``),
    ``nan`` (NaN samples), ``failure`` (reads zero).
    """

    kind: str
    start: float
    end: float
    channel: int = -1
    magnitude: float = 0.0

    def active(self, t: float) -> bool:
        return self.start <= t < self.end


def apply_faults(faults, t: float, value: np.ndarray, last: np.ndarray):
    """``(value, frozen)``: the sample after the faults active at ``t``."""
    value = np.array(value, dtype=float)
    frozen = False
    for f in faults:
        if not f.active(t):
            continue
        idx = slice(None) if f.channel < 0 else f.channel
        if f.kind in ("freeze", "outage"):
            value[idx] = np.asarray(last, float)[idx]
            frozen = True
        elif f.kind == "spike":
            value[idx] += f.magnitude
        elif f.kind == "nan":
            value[idx] = np.nan
        elif f.kind == "failure":
            value[idx] = 0.0
    return value, frozen


# -- compiled kernels ---------------------------------------------------------------
# The sensors' noise and the freeze monitor's usual sample: one call per sample
# (``observers.kernels.jit``; ``compiled()`` picks them or the numpy twins named in each docstring).
# Inside a whole diagram each numpy call costs 2-4 us, several times its cost alone (the diagram's
# code and data do not stay in the caches between two calls). Same operations in the same order as
# the twins.


@jit
def imu_noise_update(ideal, bias, random, bias_gain, white_gain, measurement):
    """One sample of eq. 36 in place: ``bias`` becomes ``b[k+1]``, ``measurement`` ``y[k+1]``
    (``random``: 3 standard normals for the walk, then 3 for the white noise). Twin of
    ``sensors.imu_noise_step``, element by element the same operations."""
    for i in range(3):
        b_next = bias[i] + bias_gain * random[i]
        measurement[i] = ideal[i] + 0.5 * (b_next + bias[i]) + white_gain * random[3 + i]
        bias[i] = b_next


@jit
def white_noise_sample(ideal, rows, random, sigma, out):
    """``out = ideal[rows] + sigma random``, element by element: ``WhiteNoiseSampler``'s sample
    of its rows of the ideal input (its numpy line is the twin)."""
    for i in range(out.shape[0]):
        out[i] = ideal[rows[i]] + sigma * random[i]


@jit
def uniform_noise_into(u, sigma, out):
    """``out = sensors.uniform_noise(u, sigma)`` (its twin): ``sigma sqrt(3) (2 u - 1)``."""
    gain = sigma * math.sqrt(3.0)
    for i in range(u.shape[0]):
        out[i] = gain * (2.0 * u[i] - 1.0)


@jit
def no_repeats_step(y, history):
    """The sensor-freeze monitor's usual sample: when no entry of ``y`` equals the last sample
    (``history[:n]``) and no repeat count (``history[n:]``) is nonzero, ``history[:n] = y`` and
    True; else False, with ``history`` untouched. Part of ``FrozenSensorMonitor._update``, whose
    numpy lines are its twin."""
    n = y.shape[0]
    for i in range(n):
        if y[i] == history[i] or history[n + i] != 0.0:
            return False
    for i in range(n):
        history[i] = y[i]
    return True


# -- systems -------------------------------------------------------------------------

def add_random_source(builder, size: int, period: float, distribution=RandomDistribution.kGaussian):
    """A ``RandomSource`` drawing ``size`` numbers every ``period``."""
    return builder.AddSystem(RandomSource(distribution, size, period))


class ImuNoise(WitnessFreeLeafSystem):
    """Gyro or accelerometer noise of eq. 36, sampled every ``period``.

    Input ports: ``ideal`` (3, the ideal sensor output), ``random`` (6,
    standard normal: 3 for the bias walk, 3 for the white noise).
    Output ports: ``measurement`` (3), ``bias`` (3, the true current bias,
    for analysis). ``acceleration=True`` for an accelerometer: its first
    sample is taken in the second initialization phase (see the module doc).
    """

    def __init__(self, period: float, params: ImuNoiseParameters, name: str, faults=(), acceleration: bool = False):
        super().__init__()
        self.set_name(name)
        self.period, self.params, self.faults = period, params, list(faults)
        self.ideal_port = self.DeclareVectorInputPort("ideal", 3)
        self.random_port = self.DeclareVectorInputPort("random", 6)
        self._gains = imu_noise_gains(params, period)
        self._initial_bias = np.asarray(params.initial_bias, float)
        # Two groups, so that both outputs are Drake's state output ports (no Python to read them).
        self._measurement = self.DeclareDiscreteState(3)
        self._bias = self.DeclareDiscreteState(self._initial_bias)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        if acceleration:
            # Second phase: an accelerometer reads the plant's accelerations, so the torques
            # of controllers that read the first-phase samples of the other sensors.
            self.DeclareInitializationDiscreteUpdateEvent(lambda c, xd: self._first_sample(c, xd))
        else:
            self.DeclareInitializationUnrestrictedUpdateEvent(
                lambda c, x: self._first_sample(c, x.get_mutable_discrete_state()))
        self.measurement_port = self.DeclareStateOutputPort("measurement", self._measurement)
        self.bias_port = self.DeclareStateOutputPort("bias", self._bias)

    def _update(self, context, discrete_state) -> None:
        # Both groups hold their current values on entry: written in place.
        b = discrete_state.get_mutable_value(self._bias)
        y = discrete_state.get_mutable_value(self._measurement)
        last = y.copy() if self.faults else None
        x, w = self.ideal_port.Eval(context), self.random_port.Eval(context)
        if compiled():
            imu_noise_update(x, b, w, *self._gains, y)
        else:
            y[:], b[:] = imu_noise_step(x, b, w[:3], w[3:], self.params, self.period, self._gains)
        if self.faults:
            y[:], _ = apply_faults(self.faults, context.get_time(), y, last)

    def _first_sample(self, context, discrete_state) -> None:
        """The sample of ``t = 0``: the ideal signal plus the initial bias."""
        discrete_state.set_value(self._measurement, self.ideal_port.Eval(context) + self._initial_bias)
        discrete_state.set_value(self._bias, self._initial_bias)

    def latch(self, context) -> None:
        self._first_sample(context, context.get_mutable_discrete_state())


class WhiteNoiseSampler(WitnessFreeLeafSystem):
    """Samples a vector every ``period`` and adds white Gaussian noise ``sigma``.

    Input ports: ``ideal`` (size, or ``ideal_size`` with ``rows``), ``random`` (size,
    standard normal). Output port: ``measurement`` (size).

    ``rows`` (``size`` row indices of a longer ``ideal`` input of ``ideal_size``): the
    sensor samples those rows, e.g. the joint encoders the joint angles of the plant's
    state, with no block in between to select them (one call into Python less per sample).
    """

    def __init__(self, size: int, period: float, sigma: float, name: str, faults=(),
                 rows=None, ideal_size: int | None = None):
        super().__init__()
        self.set_name(name)
        self.period, self.sigma, self.faults = period, sigma, list(faults)
        if rows is None:
            rows, ideal_size = np.arange(size), size
        rows = np.asarray(rows)
        if not (rows.shape == (size,) and rows.dtype.kind == "i" and ideal_size is not None
                and (size == 0 or (rows.min() >= 0 and rows.max() < ideal_size))):
            raise ValueError(f"{name}: rows must be {size} row indices of the ideal input (of ideal_size "
                             f"{ideal_size!r}), got {rows!r}")
        self._rows = np.ascontiguousarray(rows, dtype=np.int64)
        self.ideal_port = self.DeclareVectorInputPort("ideal", ideal_size)
        self.random_port = self.DeclareVectorInputPort("random", size)
        self._state = self.DeclareDiscreteState(size)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(  # first phase: the input is the plant's state
            lambda c, x: x.get_mutable_discrete_state(self._state).SetFromVector(self._ideal(c)))
        self.measurement_port = self.DeclareStateOutputPort("measurement", self._state)

    def _ideal(self, context) -> np.ndarray:
        return self.ideal_port.Eval(context)[self._rows]

    def _update(self, context, discrete_state) -> None:
        y = discrete_state.get_mutable_value(self._state)  # the last sample on entry: written in place
        last = y.copy() if self.faults else None
        ideal, random = self.ideal_port.Eval(context), self.random_port.Eval(context)
        if compiled():
            white_noise_sample(ideal, self._rows, random, self.sigma, y)
        else:
            y[:] = ideal[self._rows] + self.sigma * random
        if self.faults:
            y[:], _ = apply_faults(self.faults, context.get_time(), y, last)

    def latch(self, context) -> None:
        context.SetDiscreteState(self._state, self._ideal(context))


class UniformNoiseAdder(WitnessFreeLeafSystem):
    """``signal + uniform noise`` of standard deviation ``sigma``.

    For a signal that is already sampled (the commanded joint torques), fed
    by a ``RandomSource`` of the same period (uniform on [0, 1)). With
    ``period > 0`` the noise sample is latched by a discrete update at each
    sample instant: a ``RandomSource`` draws in the unrestricted-update
    phase, before the discrete updates that change the signal, and without
    the latch the output would briefly mix a new noise sample with the old
    signal (and downstream blocks would compute twice per sample).
    Input ports: ``signal``, ``random``. Output port: ``measurement``.
    """

    def __init__(self, size: int, sigma: float, name: str, faults=(), period: float = 0.0):
        super().__init__()
        self.set_name(name)
        self.sigma, self.faults, self.period = sigma, list(faults), period
        if self.faults and not period > 0:
            raise ValueError("faults on a sampled signal need its sample period")
        self.signal_port = self.DeclareVectorInputPort("signal", size)
        self.random_port = self.DeclareVectorInputPort("random", size)
        tickets = {self.input_port_ticket(self.signal_port.get_index())}
        if period > 0:
            # [noise sample; its time t_k]: faults switch with the sample, so the
            # measurement stays constant over each sample, to its very end.
            self._noise_index = self.DeclareDiscreteState(size + 1)
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._latch_noise)
            tickets.add(self.xd_ticket())
        else:
            self._noise_index = None
            tickets.add(self.input_port_ticket(self.random_port.get_index()))
        self.measurement_port = self.DeclareVectorOutputPort("measurement", size, self._calc,
                                                             prerequisites_of_calc=tickets)

    def _latch_noise(self, context, discrete_state) -> None:
        latched = discrete_state.get_mutable_value(self._noise_index)  # written in place: no new array
        if compiled():
            uniform_noise_into(self.random_port.Eval(context), self.sigma, latched)  # all but the last
        else:
            latched[:-1] = uniform_noise(self.random_port.Eval(context), self.sigma)
        latched[-1] = context.get_time()

    def _calc(self, context, output) -> None:
        if self._noise_index is None:
            output.SetFromVector(self.signal_port.Eval(context)
                                 + uniform_noise(self.random_port.Eval(context), self.sigma))
            return
        latched = context.get_discrete_state(self._noise_index).get_value()
        if not self.faults:  # into the output's own storage
            np.add(self.signal_port.Eval(context), latched[:-1], out=output.get_mutable_value())
            return
        if any(f.kind == "freeze" for f in self.faults):
            raise ValueError("joint torque sensors: a freeze fault needs a sampled sensor; use failure or nan")
        y = self.signal_port.Eval(context) + latched[:-1]
        y, _ = apply_faults(self.faults, latched[-1], y, y)  # faults switch with the sample, at t_k
        output.SetFromVector(y)


class _CorrelatedSampler(WitnessFreeLeafSystem):
    """Common part of the camera and the star tracker: eq. 39 error state,
    a measurement, and the time it was taken.

    ``faults`` (``Fault``): an ``outage`` takes no sample (the last one and
    its time are kept, so the filters see nothing new and only predict); a
    ``freeze`` repeats the last measurement as if new; ``spike``, ``nan`` and
    ``failure`` change the measurement.
    """

    def __init__(self, params: CorrelatedNoiseParameters, measurement_size: int, name: str, faults=()):
        super().__init__()
        self.set_name(name)
        self.params = params
        self.faults = list(faults)
        self.period = 1.0 / params.rate
        self._K = correlation_factor(params.rate, params.correlation_time)
        self.random_port = self.DeclareVectorInputPort("random", 3)
        m = self._m = measurement_size
        # [measurement (m); error e (3); sample time (1)]
        self._state = self.DeclareDiscreteState(m + 4)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)
        # The first sample, its error in the stationary distribution.
        self.DeclareInitializationUnrestrictedUpdateEvent(  # first phase: the input is the plant's state
            lambda c, x: self._store(c, x.get_mutable_discrete_state(), self.params.sigma * self.random_port.Eval(c)))
        self.sample_time_port = self.DeclareVectorOutputPort(
            "sample_time", 1, lambda c, o: o.SetAtIndex(0, c.get_discrete_state(self._state).get_value()[-1]),
            prerequisites_of_calc={self.xd_ticket()})

    def _measure(self, context, e) -> np.ndarray:
        raise NotImplementedError

    def _store(self, context, discrete_state, e) -> None:
        last = context.get_discrete_state(self._state).get_value()[:self._m]
        measured, _ = apply_faults(self.faults, context.get_time(), self._measure(context, e), last)
        value = np.concatenate([measured, e, [context.get_time()]])
        discrete_state.get_mutable_vector(self._state).SetFromVector(value)

    def _update(self, context, discrete_state) -> None:
        t = context.get_time()
        if any(f.kind == "outage" and f.active(t) for f in self.faults):
            return
        e = context.get_discrete_state(self._state).get_value()[self._m:self._m + 3]
        e_next = correlated_noise_step(e, self.random_port.Eval(context), self.params.sigma, self._K)
        self._store(context, discrete_state, e_next)

    def latch(self, context) -> None:
        self._store(context, context.get_mutable_discrete_state(), self.params.sigma * self.random_port.Eval(context))

    def _measurement(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()[:self._m]


class TargetCamera(_CorrelatedSampler):
    """Camera: position ``p_bt`` of the target frame T from the base, in B.

    Input ports: ``base_attitude`` (4, ``R_WB``), ``base_position`` (3, m,
    in W), ``random`` (3, standard normal).
    Output ports: ``position`` (3, m, in B), ``sample_time`` (1, s).
    """

    def __init__(self, params: CameraParameters, faults=()):
        super().__init__(params, 3, "camera", faults)
        self._p_WT = np.asarray(params.target_position, float)
        self.base_attitude_port = self.DeclareVectorInputPort("base_attitude", 4)
        self.base_position_port = self.DeclareVectorInputPort("base_position", 3)
        self.position_port = self.DeclareVectorOutputPort(
            "position", 3, lambda c, o: o.SetFromVector(self._measurement(c)),
            prerequisites_of_calc={self.xd_ticket()})

    def _measure(self, context, e):
        quat = self.base_attitude_port.Eval(context)
        R = rotation_matrix(quat)
        return R.T @ (self._p_WT - self.base_position_port.Eval(context)) + e


class StarTracker(_CorrelatedSampler):
    """Star tracker: base attitude turned by the tracker's misalignment, with a small
    correlated rotation error (``q (x) exp(m / 2) (x) exp(e / 2)``, module doc).

    Input ports: ``base_attitude`` (4, true ``R_WB`` quaternion),
    ``random`` (3). Output ports: ``attitude`` (4, measured quaternion
    ``[w, x, y, z]``), ``sample_time`` (1, s).
    """

    def __init__(self, params: StarTrackerParameters, faults=()):
        super().__init__(params, 4, "star_tracker", faults)
        m = params.misalignment_rad
        self._misalignment = rotation_quaternion(np.asarray(m, float)) if any(m) else None
        self.base_attitude_port = self.DeclareVectorInputPort("base_attitude", 4)
        self.attitude_port = self.DeclareVectorOutputPort(
            "attitude", 4, lambda c, o: o.SetFromVector(self._measurement(c)),
            prerequisites_of_calc={self.xd_ticket()})

    def _measure(self, context, e):
        quat = self.base_attitude_port.Eval(context)
        quat = quat / np.linalg.norm(quat)
        if self._misalignment is not None:  # none: the same floats as a tracker without the field
            quat = quaternion_multiply(quat, self._misalignment)
        measured = quaternion_multiply(quat, rotation_quaternion(e))
        return measured / np.linalg.norm(measured)


class FrozenSensorMonitor(WitnessFreeLeafSystem):
    """Flags sensors whose samples repeat exactly: a noisy sensor never does.

    Every ``period`` it compares each sensor's sample with the previous one,
    channel by channel; ``repeats`` identical samples in a row (default 3)
    flag the channel. Meant for sensors with noise (an ideal sensor on a
    still robot repeats legitimately). ``sensors``: ``{name: size}``, all
    watched by this one block (one periodic update for all of them: a Python
    block costs about 12 us per sample before it computes anything,
    ``benchmarks/RESULTS.md``), their samples and repeat counts in one state
    group, so that the usual sample (nothing repeats, now or before) is one
    comparison and one write.

    Input ports: ``<name>`` (size) per sensor, its measurement.
    Output ports per sensor: ``<name>_frozen`` (1: any channel flagged),
    ``<name>_frozen_channels`` (size: 1 per flagged channel).
    """

    def __init__(self, sensors: dict, period: float, repeats: int = 3):
        super().__init__()
        self.set_name("sensor_freeze_monitor")
        self._repeats = repeats
        self._ports, self._groups = [], []  # per sensor: input port; (rows, flags group, frozen group)
        start = 0
        for name, size in sensors.items():
            self._ports.append(self.DeclareVectorInputPort(name, size))
            # The flags the counts give, kept as state so that the outputs are Drake's state output ports.
            flags = self._flags_of(np.zeros(size))
            groups = (self.DeclareDiscreteState(flags), self.DeclareDiscreteState([float(flags.any())]))
            self.DeclareStateOutputPort(f"{name}_frozen_channels", groups[0])
            self.DeclareStateOutputPort(f"{name}_frozen", groups[1])
            self._groups.append((slice(start, start + size), *groups))
            start += size
        self._n = start
        # [last samples of all the sensors (n); identical repeats per channel (n)]
        self._history = self.DeclareDiscreteState(np.concatenate([np.full(start, np.nan), np.zeros(start)]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _flags_of(self, counts: np.ndarray) -> np.ndarray:
        return (counts >= self._repeats - 1).astype(float)

    def _update(self, context, discrete_state) -> None:
        n = self._n
        y = np.concatenate([port.Eval(context) for port in self._ports])
        x = discrete_state.get_mutable_value(self._history)  # holds the current value on entry
        # The usual sample: nothing repeats now or before; counts and flags stay as they are.
        if compiled():
            if no_repeats_step(y, x):
                return
        elif not np.count_nonzero(y == x[:n]) and not np.count_nonzero(x[n:]):
            x[:n] = y
            return
        same = y == x[:n]
        counts = np.where(same, x[n:] + 1, 0.0)
        discrete_state.set_value(self._history, np.concatenate([y, counts]))
        for rows, flags_group, frozen_group in self._groups:
            flags = self._flags_of(counts[rows])
            discrete_state.set_value(flags_group, flags)
            discrete_state.set_value(frozen_group, [float(flags.any())])
