"""The base class of the toolkit's Python blocks."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem


class WitnessFreeLeafSystem(LeafSystem):
    """A ``LeafSystem`` that declares no witness functions, and says so to pybind11 once.

    Drake gathers every system's witness functions again after each
    unrestricted update, which a ``RandomSource`` makes at every sample.
    For a Python ``LeafSystem`` pybind11 then looks for a Python override,
    ``DoGetWitnessFunctions``, that pydrake's ``LeafSystem`` does not bind:
    the lookup fails (an ``AttributeError`` made and cleared), and pybind11
    remembers only lookups that find a C++ function, so every block pays
    the failed lookup again at every sample (about 0.8 us each, 3% of the
    comparison diagram's instructions; ``benchmarks/RESULTS.md``). Here the
    attribute is a C++ function, pybind11's sign of "no Python override":
    after the first sample the C++ default (no witness functions) runs with
    no lookup. A block with witness functions overrides
    ``DoGetWitnessFunctions`` in Python, as with any ``LeafSystem``.
    """

    DoGetWitnessFunctions = LeafSystem.GetWitnessFunctions
