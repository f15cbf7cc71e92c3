"""Per-Context scratch for blocks: Drake's contract is that outputs are functions of the Context.

A block that evaluates dynamics needs a scratch plant context and keeps
results per configuration (``observers.dynamics.DynamicsWorkspace``). That
mutable state must not live on the block (a Python attribute): one built
diagram may be simulated with several Contexts, interleaved or in threads
(``Simulator.AdvanceTo`` releases the GIL; Python callbacks of two threads
then interleave at the interpreter's switch points). ``declare_scratch``
keeps it in the Context instead, as MultibodyPlant keeps its scratch: a
cache entry that depends on nothing (``nothing_ticket``), so it is
allocated once per Context and never recomputed, whose value the block
reads with ``Eval`` and then uses (mutates) as its scratch.

Scratch values must make a fresh one when copied (``__deepcopy__``):
pydrake copies a Python value with ``copy.deepcopy`` when it allocates a
Context from the model value and when a Context is cloned, so every Context
(and every clone) gets its own.

The results kept in a scratch are functions of the configuration they are
keyed on (joint angles), not of the cache's up-to-date flag: Drake
invalidates every cache entry of a system that depends on any of its
discrete state when any of its discrete-update events fires (measured:
a cache entry depending on one discrete group is recomputed at every update
of another group of the same system), so a value latched every
``dynamics_period`` cannot be kept by Drake's caching alone in a block that
also samples faster.
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer


def declare_scratch(system, description: str, allocate):
    """A cache entry of ``system`` holding ``allocate()``, one per Context; ``entry.Eval(context)`` gives it.

    ``allocate()`` must return an object whose ``copy.deepcopy`` allocates a
    fresh one (see the module doc).
    """
    return system.DeclareCacheEntry(
        description, ValueProducer(allocate=lambda: AbstractValue.Make(allocate()), calc=_keep),
        prerequisites_of_calc={system.nothing_ticket()})


def _keep(context, value) -> None:
    """Scratch is never recomputed: it is what the block made of it (with caching disabled too)."""


class PlantScratch:
    """A scratch context of ``plant``; copies allocate a new default context."""

    def __init__(self, plant):
        self.plant, self.context = plant, plant.CreateDefaultContext()

    def __deepcopy__(self, memo):
        return PlantScratch(self.plant)

    __copy__ = lambda self: PlantScratch(self.plant)  # noqa: E731
