"""Common machinery of the generalized-momentum observers (eqs. 5 and 20).

Both observers have the form ``r = K (p - p(0) - integral(beta + r))`` where
``p`` is a generalized momentum and ``beta`` its rate without the external
forces, so that ``dr/dt = K (Q_ext - r)`` (eqs. 6 and 21). We keep the
continuous state ``x = p(0) + integral(beta + r)``, the observer's own
estimate of the momentum: ``dx/dt = beta + r`` and ``r = K (p - x)``. An
initialization event sets ``x = p`` at the start, so the residuals start
at zero.

Sampled measurements. When the inputs come from zero-order holds of
period ``h``, ``p`` and ``beta`` are piecewise constant while ``x`` keeps
integrating, and the naive residual ``K (p_k - x(t))`` saws by about
``K |beta + r| h`` within every sample. Given ``sample_period = h``, the
observer instead latches ``x_k = x(t_k)`` at each sample (a discrete
state, updated by a periodic event of period ``h``) and outputs
``r = K (p_k - x_k)``, constant between samples, while the continuous
state integrates ``dx/dt = beta_k + r`` exactly. At the sample instants
this is the classic discrete momentum observer,
``r_{k+1} = (1 - K h) r_k + K (p_{k+1} - p_k - beta_k h)``: no ripple, and
without contact the residual is bounded by ``max|dbeta/dt| h / 2`` (the
rectangle rule's error on the momentum rate). ``sample_period`` must equal
the period (zero offset) of the holds that feed the observer;
``sample_period = 0`` means continuous inputs, ``r = K (p - x)``.

Before simulating a diagram whose holds feed an observer, latch the holds
to their initial inputs (``diagrams.latch_sample_holds``): a Drake
``ZeroOrderHold`` outputs zero until its first update, and our sensors
take their first sample in an initialization event, which Drake runs on
the same state as the observer's, so the observer's would read the value
from before. A sampled observer (``sample_period > 0``) therefore fails
``Simulator.Initialize`` when ``latch`` was not called.
"""


import dataclasses
import math

import numpy as np
from pydrake.systems.framework import ValueProducer
from pydrake.common.value import AbstractValue

import observers.kernels as kernels
from models import RobotHandles
from observers.dynamics import FreeFloatingDynamics
from observers.health import finite
from observers.leaf_system import WitnessFreeLeafSystem
from observers.sampling import LatchCheck, LatchedInput


@dataclasses.dataclass
class ObserverGains:
    """Diagonal observer gains per residual group, 1/s (paper default 30)."""

    force: float = 30.0
    moment: float = 30.0
    joints: float = 30.0

    def validate(self, where: str = "gains") -> None:
        for name in ("force", "moment", "joints"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"{where}.{name}: must be a positive finite number (1/s), got {value!r}")

    def diagonal(self, n: int) -> np.ndarray:
        return np.concatenate([np.full(3, float(self.force)), np.full(3, float(self.moment)),
                               np.full(n, float(self.joints))])


class MomentumObserver(WitnessFreeLeafSystem):
    """Base class: ports, state and residual of a momentum observer.

    Input ports (all vectors, paper conventions):

    - ``joint_positions`` (n, rad), ``joint_velocities`` (n, rad/s)
    - ``base_angular_velocity`` (3, rad/s, base frame B)
    - ``base_linear_velocity`` (3, m/s, velocity of the B origin, in B)
    - ``joint_torques`` (n, N m, measured applied joint torques)
    - ``base_force`` (3, N, in B), ``base_moment`` (3, N m, about B, in B):
      the commanded base actuation ``f_b``, ``m_b`` of eq. 2

    Output ports:

    - ``residuals`` (6+n): ``[force (N); moment (N m); joints (N m)]``
    - ``valid`` (1): 1 while the observer integrates good inputs; 0 while
      an input is not finite and in the sample after (the residual is then
      held at its last good value and the integral frozen)
    - ``input_health`` (7): 1 per finite input, in the input port order
    - ``momentum`` (6+n): the measured generalized momentum ``p`` (NaN
      while an input is not finite)
    - ``momentum_rate`` (6+n): its rate without external forces, ``beta``

    Subclasses implement ``_momentum_and_rate(context, q, qdot, w_b, v_b, tau, f_b, m_b) -> (p, beta)``
    (the finite inputs after the joint angles, in port order) and
    evaluate their configuration-dependent matrices at ``q = matrix_q(context)``:
    the measured joint angles or, with ``dynamics_period`` longer than
    ``sample_period`` (a multiple of it), the angles latched every
    ``dynamics_period`` (the paper's facility: matrices every 5 ms, 1 ms
    loop; Sect. 7). Momenta and rates still use every sample's rates and
    torques.

    ``dynamics`` (``FreeFloatingDynamics``) is the immutable model; the
    scratch plant context and the matrices kept by configuration
    (a ``DynamicsWorkspace``) live in this block's Context, in the cache
    entry ``dynamics_workspace``, so Contexts of one diagram can be simulated
    interleaved or in threads. They are kept by configuration, not by Drake's
    cache alone, because any discrete update of the block (every sample)
    invalidates its caches while latched joint angles change only every
    ``dynamics_period`` (``observers.scratch``).
    """

    def __init__(self, plant, robot: RobotHandles | None = None,
                 gains: ObserverGains | None = None, sample_period: float = 0.0,
                 dynamics: FreeFloatingDynamics | None = None, dynamics_period: float = 0.0):
        super().__init__()
        gains = ObserverGains() if gains is None else gains
        gains.validate()
        if not math.isfinite(sample_period) or sample_period < 0:
            raise ValueError(f"sample_period must be >= 0 s, got {sample_period!r}")
        self.dynamics = dynamics if dynamics is not None else FreeFloatingDynamics(plant, robot)
        self.robot = self.dynamics.robot
        n = self.n = self.dynamics.n
        self.gains = gains
        self.sample_period = float(sample_period)
        self._K = gains.diagonal(n)
        # Scratch plant context and the matrices kept per configuration: in the Context (one per
        # Context, never shared with another block or Context; observers.scratch).
        self._workspace = self.dynamics.declare_workspace(self)

        self.joint_positions_port = self.DeclareVectorInputPort("joint_positions", n)
        self.joint_velocities_port = self.DeclareVectorInputPort("joint_velocities", n)
        self.base_angular_velocity_port = self.DeclareVectorInputPort("base_angular_velocity", 3)
        self.base_linear_velocity_port = self.DeclareVectorInputPort("base_linear_velocity", 3)
        self.joint_torques_port = self.DeclareVectorInputPort("joint_torques", n)
        self.base_force_port = self.DeclareVectorInputPort("base_force", 3)
        self.base_moment_port = self.DeclareVectorInputPort("base_moment", 3)

        self._input_ports = [self.joint_positions_port, self.joint_velocities_port, self.base_angular_velocity_port,
                             self.base_linear_velocity_port, self.joint_torques_port, self.base_force_port,
                             self.base_moment_port]
        self._all_healthy = np.ones(len(self._input_ports), bool)
        self._all_healthy.flags.writeable = False
        self._matrix_q = LatchedInput(self, self.joint_positions_port, dynamics_period, self.sample_period)
        self._x_index = self.DeclareContinuousState(6 + n)
        if self.sample_period > 0:
            # [x_k (6+n); residual held while inputs are bad (6+n); offset of x (6+n); recovering (1)]
            self._xk_index = self.DeclareDiscreteState(3 * (6 + n) + 1)
            self.DeclarePeriodicDiscreteUpdateEvent(self.sample_period, 0.0, self._on_sample)
            # The inputs and x_k change together at every sample, so one cache entry holds all
            # that a sample implies: Drake calls into Python once for it, and the integrator's
            # stages, the outputs and the next sample's update read it.
            sample_tickets = {self.all_input_ports_ticket(), self._matrix_q.ticket, self.xd_ticket()}
            output_tickets = set()
        else:
            # Continuous inputs: the residual follows x at every stage, computed where it is read.
            sample_tickets = {self.all_input_ports_ticket(), self._matrix_q.ticket}
            output_tickets = {self.xc_ticket()}
        # (p, beta, health, residual, dx/dt, integrating): health has one flag per input port;
        # p and beta are None when an input is not finite; residual and dx/dt are None with
        # continuous inputs (see _residual_and_rate).
        self._sample_cache = self.DeclareCacheEntry(
            "sample", ValueProducer(allocate=lambda: AbstractValue.Make((None,) * 6), calc=self._calc_sample),
            prerequisites_of_calc=sample_tickets)
        output_tickets.add(self._sample_cache.ticket())
        # Bound once: the stages, the outputs and the update call these every sample, and a pybind
        # attribute lookup costs about as much as a small read.
        self._sample = self._sample_cache.Eval
        self._input_evals = tuple(port.Eval for port in self._input_ports)
        self.residuals_port = self.DeclareVectorOutputPort(
            "residuals", 6 + n, lambda c, o: o.SetFromVector(self._residual_and_rate(c)[0]),
            prerequisites_of_calc=output_tickets)
        self.valid_port = self.DeclareVectorOutputPort(
            "valid", 1, lambda c, o: o.SetAtIndex(0, float(self._sample(c)[5])),
            prerequisites_of_calc={self._sample_cache.ticket()})
        self.input_health_port = self.DeclareVectorOutputPort(
            "input_health", 7, lambda c, o: o.SetFromVector(self._sample(c)[2].astype(float)),
            prerequisites_of_calc={self._sample_cache.ticket()})
        nan = np.full(6 + n, np.nan)
        self.momentum_port = self.DeclareVectorOutputPort(
            "momentum", 6 + n, lambda c, o: o.SetFromVector(self._momentum_or(c, 0, nan)),
            prerequisites_of_calc={self._sample_cache.ticket()})
        self.momentum_rate_port = self.DeclareVectorOutputPort(
            "momentum_rate", 6 + n, lambda c, o: o.SetFromVector(self._momentum_or(c, 1, nan)),
            prerequisites_of_calc={self._sample_cache.ticket()})
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize_momentum)
        self._latch_check = (LatchCheck(self, "its initial momentum is read from sampled inputs")
                             if self.sample_period > 0 else None)
        self._zeros = np.zeros(6 + n)
        self._zeros.flags.writeable = False

    # -- subclass hook ---------------------------------------------------------
    def _momentum_and_rate(self, context, q, qdot, w_b, v_b, tau, f_b, m_b) -> tuple[np.ndarray, np.ndarray]:
        """``(p, beta)`` with the matrices at joint angles ``q`` (``matrix_q``) from the finite inputs
        after ``joint_positions`` (in the port order)."""
        raise NotImplementedError

    # -- common inputs --------------------------------------------------------
    def matrix_q(self, context) -> np.ndarray:
        """Joint angles for the configuration-dependent matrices (see the class doc)."""
        return self._matrix_q.value(context)

    def latch(self, context) -> None:
        """Initial latched joint angles (``diagrams.build.latch_sample_holds``)."""
        self._matrix_q.latch(context)
        if self._latch_check is not None:
            self._latch_check.latched(context)

    def _calc_sample(self, context, value) -> None:
        inputs = [evaluate(context) for evaluate in self._input_evals]
        if kernels.observer_inputs_finite(*inputs) if kernels.compiled() else finite(np.concatenate(inputs)):
            # The matrices' joint angles (matrix_q): these, or those latched every dynamics_period.
            q = self._matrix_q.value(context) if self._matrix_q.latching else inputs[0]
            p, beta = self._momentum_and_rate(context, q, *inputs[1:])
            health = self._all_healthy
        else:
            p = beta = None
            health = np.array([finite(u) for u in inputs])
        if self.sample_period == 0:
            self._check_finite(context, p, beta)
            value.set_value((p, beta, health, None, None, p is not None))
            return
        # Sampled: r = K (p_k - x_k), and dx/dt = beta_k + r, both constant over the sample;
        # while an input is bad or in the sample after (recovering), the held residual and no
        # integration (see _on_sample).
        m = 6 + self.n
        xd = context.get_discrete_state(self._xk_index).get_value()
        if p is not None and xd[-1] == 0.0:
            if kernels.compiled():  # the finiteness check, r and dx/dt in one call
                r, rate = np.empty(m), np.empty(m)
                if not kernels.sampled_residual(p, beta, self._K, xd, r, rate):
                    self._check_finite(context, p, beta)
            else:
                self._check_finite(context, p, beta)
                r = self._K * (p - xd[:m])
                rate = beta + r
            value.set_value((p, beta, health, r, rate, True))
        else:
            self._check_finite(context, p, beta)
            value.set_value((p, beta, health, xd[m:2 * m].copy(), self._zeros, False))

    def _check_finite(self, context, p, beta) -> None:
        """Raise if the momentum or its rate (from finite inputs; None when an input was not) is not finite."""
        if p is not None and not finite(p, beta):
            raise RuntimeError(f"{self.get_name()}: non-finite momentum or rate from finite inputs at "
                               f"t={context.get_time()}")

    def _residual_and_rate(self, context):
        """``(r, dx/dt)`` now: the sample's, or with continuous inputs ``K (p - x)`` and ``beta + r``."""
        p, beta, _, r, rate, _ = self._sample(context)
        if r is not None:
            return r, rate
        if p is None:  # continuous inputs keep no residual to hold
            return self._zeros, self._zeros
        r = self._K * (p - context.get_continuous_state_vector().CopyToVector())
        return r, beta + r

    def _momentum_or(self, context, index, fallback):
        value = self._sample(context)[index]
        return fallback if value is None else value

    # -- Drake callbacks -----------------------------------------------------------
    def _initialize_momentum(self, context, state) -> None:
        p, _, health = self._sample(context)[:3]
        if p is None:
            names = [port.get_name() for port, ok in zip(self._input_ports, health) if not ok]
            raise RuntimeError(f"{self.get_name()}: non-finite inputs at the start: {', '.join(names)}")
        state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(p)
        if self.sample_period > 0:
            state.get_mutable_discrete_state(self._xk_index).SetFromVector(
                np.concatenate([p, np.zeros(2 * (6 + self.n)), [0.0]]))

    def _on_sample(self, context, discrete_state) -> None:
        """At ``t_k``, with the inputs of the sample that ends: latch ``x``, or deal with a fault.

        While an input is not finite the observer does not integrate and holds
        its last residual. In the first good sample after a fault it still
        holds ("recovering"); at the end of it the momentum estimate restarts
        from that sample's momentum predicted to ``t_k``, so the residual
        starts again from zero instead of carrying the momentum the fault hid.
        The restart is an offset on ``x`` kept in the discrete state, so this
        stays a discrete update, simultaneous with the other samplers.
        """
        m = 6 + self.n
        xd = discrete_state.get_mutable_value(self._xk_index)  # holds the current value: updated in place
        p, beta, _, r, _, _ = self._sample(context)
        x = context.get_continuous_state_vector().CopyToVector()
        if p is None:
            xd[-1] = 1.0  # a fault: hold, and recover later
        elif xd[-1] == 1.0:
            restart = p + beta * self.sample_period
            xd[2 * m:3 * m] = restart - x
            xd[:m], xd[-1] = restart, 0.0
        elif kernels.compiled():
            kernels.latch_sample(xd, r, x)
        else:
            xd[m:2 * m] = r  # the residual of the sample that ends
            xd[:m] = x + xd[2 * m:3 * m]

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        # At every integrator stage: the sample's dx/dt straight from the cache when it has one.
        rate = self._sample(context)[4]
        derivatives.SetFromVector(rate if rate is not None else self._residual_and_rate(context)[1])
