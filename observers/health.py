"""Holding the last good value of a block's output when its inputs are not finite."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer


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
    """For a stateless block: its output, or the last finite one while the inputs are bad.

    ``compute(context)`` is evaluated once per change of ``prerequisites``
    (a cache entry, default: all input ports); ``computed(context)`` returns
    what it returned. Its fresh value (``value_of`` of that, by default the
    whole of it) is an array, or None when the inputs are not finite; a block
    that derives more than the held vector from the same inputs returns a
    tuple and picks the vector with ``value_of``, so all of it is computed in
    one call. With ``period > 0`` the last finite value is stored by a
    periodic update (which sees the inputs of the sample that ends) and
    returned while the fresh value is None; with ``period == 0`` the fallback
    is ``initial``. Either way the block also reports ``fresh(context)`` for
    its ``valid`` output, so a held number is never mistaken for a new one.
    """

    def __init__(self, system, size: int, compute, period: float, initial=None, prerequisites=None,
                 value_of=None):
        self._initial = np.zeros(size) if initial is None else np.asarray(initial, float)
        self._value_of = (lambda computed: computed) if value_of is None else value_of
        self._fresh = system.DeclareCacheEntry(
            "fresh_value", ValueProducer(allocate=lambda: AbstractValue.Make(None),
                                         calc=lambda context, value: value.set_value(compute(context))),
            prerequisites_of_calc=prerequisites or {system.all_input_ports_ticket()})
        if period > 0:
            self._index = system.DeclareDiscreteState(self._initial)
            system.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            self.ticket = system.xd_ticket()
        else:
            self._index, self.ticket = None, system.nothing_ticket()
        self.fresh_ticket = self._fresh.ticket()

    def _update(self, context, discrete_state) -> None:
        value = self._value_of(self._fresh.Eval(context))
        if value is not None:
            discrete_state.set_value(self._index, value)

    def latch(self, context) -> None:
        value = self._value_of(self._fresh.Eval(context))
        if value is not None and self._index is not None:
            context.SetDiscreteState(self._index, value)

    def computed(self, context):
        """What ``compute`` returned for the current inputs."""
        return self._fresh.Eval(context)

    def fresh(self, context) -> bool:
        return self._value_of(self._fresh.Eval(context)) is not None

    def value(self, context) -> np.ndarray:
        value = self._value_of(self._fresh.Eval(context))
        if value is not None:
            return value
        return context.get_discrete_state(self._index).get_value() if self._index is not None else self._initial
