"""Holding the last good value of a block's output when its inputs are not finite."""

from __future__ import annotations

import numpy as np


def finite(*vectors) -> bool:
    return all(np.all(np.isfinite(v)) for v in vectors)


class LastGoodValue:
    """For a stateless block: its output, or the last finite one while the inputs are bad.

    ``compute(context)`` returns the fresh value, or None when the inputs are
    not finite. With ``period > 0`` the last finite value is stored by a
    periodic update (which sees the inputs of the sample that ends) and
    returned while ``compute`` gives None; with ``period == 0`` the fallback
    is ``initial``. Either way the block also reports ``fresh(context)`` for
    its ``valid`` output, so a held number is never mistaken for a new one.
    """

    def __init__(self, system, size: int, compute, period: float, initial=None):
        self._compute = compute
        self._initial = np.zeros(size) if initial is None else np.asarray(initial, float)
        self._period = period
        if period > 0:
            self._index = system.DeclareDiscreteState(self._initial)
            system.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            self.ticket = system.xd_ticket()
        else:
            self._index, self.ticket = None, system.nothing_ticket()

    def _update(self, context, discrete_state) -> None:
        value = self._compute(context)
        if value is not None:
            discrete_state.get_mutable_vector(self._index).SetFromVector(value)

    def latch(self, context) -> None:
        value = self._compute(context)
        if value is not None and self._index is not None:
            context.SetDiscreteState(self._index, value)

    def fresh(self, context) -> bool:
        return self._compute(context) is not None

    def value(self, context) -> np.ndarray:
        value = self._compute(context)
        if value is not None:
            return value
        return context.get_discrete_state(self._index).get_value() if self._index is not None else self._initial
