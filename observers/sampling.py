"""Inputs latched at a slower rate than the block's own (the dynamics-matrix update period)."""

from __future__ import annotations

import math

import numpy as np


def check_dynamics_period(dynamics_period: float, sample_period: float) -> bool:
    """True when ``dynamics_period`` asks for latching (longer than the sample period).

    ``0`` or the sample period itself mean: every sample. Otherwise it must be
    a positive multiple of ``sample_period``; raises ``ValueError`` if not.
    """
    if not math.isfinite(dynamics_period) or dynamics_period < 0:
        raise ValueError(f"must be >= 0 s (0 = every sample), got {dynamics_period!r}")
    if dynamics_period == 0:
        return False
    if sample_period <= 0:
        raise ValueError("needs sampled inputs (sample_rate > 0)")
    ratio = dynamics_period / sample_period
    if not math.isfinite(ratio) or ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise ValueError(f"must be a positive multiple of the sample period ({sample_period} s), "
                         f"got {dynamics_period!r}")
    return round(ratio) > 1


class LatchCheck:
    """A block that needs ``latch`` before the simulator starts, and says so when it was not.

    Drake runs the initialization events of every system on the state before
    any of them, so a block whose initial value reads another sampled block's
    first sample cannot get it in its own initialization event; it gets it in
    ``latch`` (``diagrams.build.latch_sample_holds``). This keeps a flag in
    the Context, set by ``latched(context)``, and fails
    ``Simulator.Initialize`` with a message naming the block and the helper
    when the flag is not set.
    """

    def __init__(self, system, why: str):
        self._system, self._why = system, why
        self._index = system.DeclareDiscreteState([0.0])
        system.DeclareInitializationPublishEvent(self._check)

    def latched(self, context) -> None:
        context.SetDiscreteState(self._index, [1.0])

    def _check(self, context) -> None:
        if context.get_discrete_state(self._index).get_value()[0] == 0.0:
            raise RuntimeError(
                f"{self._system.get_name()}: {self._why}, and latch() was not called: call "
                f"diagrams.build.latch_sample_holds(diagram, context) after setting the initial state and "
                f"before Simulator.Initialize()")


class LatchedInput:
    """An input port's value, latched every ``dynamics_period`` when that is slower.

    The paper's facility computed the observers' dynamics matrices every 5 ms
    with a 1 ms controller (Sect. 7). A block that keeps its own rate but
    evaluates its configuration-dependent matrices at joint angles latched
    every ``dynamics_period`` reads them from here: a discrete state updated
    by a periodic event (which, like every simultaneous sampler, sees the
    input of the sample that ends) and ``latch`` for the initial value (called
    by ``diagrams.build.latch_sample_holds``). A non-finite input is not
    latched: the last good value stays. With ``dynamics_period`` 0 or equal
    to the sample period it is the live input. ``ticket`` is the narrow cache
    prerequisite of ``value``. A cache entry on ``ticket`` is still recomputed at
    every discrete update of the block (Drake invalidates all of a system's
    discrete-state dependents at any of its discrete updates), so blocks keep
    their matrices per configuration in their Context's ``DynamicsWorkspace``
    (``observers.scratch``).
    """

    def __init__(self, system, port, dynamics_period: float, sample_period: float):
        self._port = port
        self.latching = check_dynamics_period(dynamics_period, sample_period)
        if self.latching:
            self._index = system.DeclareDiscreteState(np.zeros(port.size()))
            system.DeclarePeriodicDiscreteUpdateEvent(dynamics_period, 0.0, self._update)
            self.ticket = system.discrete_state_ticket(self._index)
            self._check = LatchCheck(system, f"its {port.get_name()} are latched every {dynamics_period} s "
                                             f"from an initial value")
        else:
            self._index, self.ticket = None, system.input_port_ticket(port.get_index())
        # value(context): the port's Eval itself when nothing is latched (one call less at every sample)
        self.value = self._latched_value if self.latching else port.Eval

    def _update(self, context, discrete_state) -> None:
        value = self._port.Eval(context)
        if np.all(np.isfinite(value)):
            discrete_state.get_mutable_vector(self._index).SetFromVector(value)

    def latch(self, context) -> None:
        if self.latching:
            value = self._port.Eval(context)
            if np.all(np.isfinite(value)):
                context.SetDiscreteState(self._index, value)
            self._check.latched(context)

    def _latched_value(self, context) -> np.ndarray:
        return context.get_discrete_state(self._index).get_value()
