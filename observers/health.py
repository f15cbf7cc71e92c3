"""Holding the last good value of a block's output when its inputs are not finite."""

from __future__ import annotations

import math

import numpy as np


def finite(*vectors) -> bool:
    """True if every entry of every vector is finite."""
    # Fast path: one sum of squares over all vectors is finite only if every entry
    # is (the terms are >= 0, so an inf or a NaN cannot cancel); a non-finite (or
    # overflowing) sum falls back to the exact test.
    total = 0.0
    for v in vectors:
        total += np.vdot(v, v)  # vdot flattens: any shape, any array-like
    return math.isfinite(total) or all(np.isfinite(v).all() for v in vectors)


class LastGoodValue:
    """A stateless block's output, or its last good value while the block's inputs are bad.

    The block's output port computes the fresh value, or, when the inputs are
    not finite, ``held(context)``: with ``period > 0`` the port's last good
    value, stored by a periodic update (``hold``) that sees the port's value
    of the sample that ends (the fresh one, or the held one again); with
    ``period == 0``, ``initial``. ``declare_output`` declares such a port for
    a ``compute(context)`` that returns the fresh value or None; a block whose
    port stacks more than the held vector calls ``hold(port, rows)`` itself.
    Either way Drake calls into Python twice per sample: for the port, and for
    the update. Blocks report a ``valid`` output besides, so a held number is
    never mistaken for a new one. ``ticket``: the held value's cache
    prerequisite, for the port.
    """

    def __init__(self, system, size: int, period: float, initial=None):
        self._system, self._period = system, period
        self._initial = np.zeros(size) if initial is None else np.asarray(initial, float).reshape(size)
        if period > 0:
            self._index = system.DeclareDiscreteState(self._initial)
            self.ticket = system.discrete_state_ticket(self._index)
        else:
            self._index, self.ticket = None, system.nothing_ticket()
        self._port = self._rows = None

    def declare_output(self, name: str, size: int, compute, prerequisites=None):
        """Output port ``name``: ``compute(context)``, or ``held(context)`` when that returns None.
        ``prerequisites`` of ``compute`` (default: all input ports)."""
        def calc(context, output):
            value = compute(context)
            output.SetFromVector(value if value is not None else self.held(context))

        port = self._system.DeclareVectorOutputPort(
            name, size, calc, prerequisites_of_calc=set(prerequisites or {self._system.all_input_ports_ticket()})
            | {self.ticket})
        self.hold(port)
        return port

    def hold(self, port, rows=None) -> None:
        """Hold ``rows`` (a slice or an index array; default: all) of ``port``, an output of the block."""
        if self._port is not None:
            raise ValueError(f"{self._system.get_name()}: a LastGoodValue holds one port")
        self._port, self._rows = port, rows
        self._port_value = port.Eval  # bound once: read at every sample
        if self._index is not None:
            self._system.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)

    def _value(self, context) -> np.ndarray:
        value = self._port_value(context)
        return value if self._rows is None else value[self._rows]

    def _update(self, context, discrete_state) -> None:
        value = self._port_value(context)  # (_value written out: this runs every sample)
        discrete_state.set_value(self._index, value if self._rows is None else value[self._rows])

    def latch(self, context) -> None:
        """Hold the port's value now (``diagrams.build.latch_sample_holds``)."""
        if self._index is not None:
            context.SetDiscreteState(self._index, self._value(context))

    def held(self, context) -> np.ndarray:
        if self._index is None:
            return self._initial
        return context.get_discrete_state(self._index).get_value()
