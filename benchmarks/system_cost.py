"""What one more system costs the comparison diagram per sample, by kind of system.

    python benchmarks/system_cost.py [--count 60] [--repeats 3] [--duration 2.0]

Builds ``paper_fig3_fig4.yaml`` as ``build_diagram`` does, plus ``--count``
extra systems of one kind, each reading the sampled joint angles (so they
change once per sample, as our blocks' inputs do) and read by nothing:

- ``cpp_gain``: Drake's C++ ``Gain`` (no state, no event);
- ``python_bare``: a Python ``LeafSystem`` (our ``WitnessFreeLeafSystem``)
  with one input port and nothing else;
- ``python_state``: the same with a discrete state and a state output port;
- ``python_update``: the same with a periodic discrete update at the sample
  rate that copies its input into the state (one callback per sample: the
  shape of most of our blocks).

The figure is the slope: (CPU time per sample with ``--count`` systems
minus without) / ``--count``, each the least of ``--repeats`` runs of
``--duration`` simulated seconds after 0.5 s of start-up, all in this
process. It is the framework's price of a system in this diagram, before
any work the system does: the floor a diagram of so many systems cannot go
below whatever its blocks compute.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("cpp_gain", "python_bare", "python_state", "python_update")


def extra_system(kind: str, size: int, period: float):
    from pydrake.systems.primitives import Gain

    from observers.leaf_system import WitnessFreeLeafSystem

    if kind == "cpp_gain":
        return Gain(1.0, size)

    class Extra(WitnessFreeLeafSystem):
        def __init__(self):
            super().__init__()
            self.u = self.DeclareVectorInputPort("u", size)
            if kind == "python_bare":
                return
            self._x = self.DeclareDiscreteState(size)
            self.DeclareStateOutputPort("y", self._x)
            if kind == "python_update":
                self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._copy)

        def _copy(self, context, discrete_state):
            discrete_state.set_value(self._x, self.u.Eval(context))

    return Extra()


def us_per_sample(kind: str | None, count: int, duration: float, repeats: int) -> float:
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.build import add_scenario, make_simulator
    from diagrams.config.loading import load_scenario

    scenario = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    builder = DiagramBuilder()
    built = add_scenario(builder, scenario)
    source = built.measurements.joint_positions
    for _ in range(count if kind else 0):
        system = builder.AddSystem(extra_system(kind, source.size(), 1.0 / scenario.sample_rate))
        builder.Connect(source, system.get_input_port(0))
    built.diagram = builder.Build()
    simulator = make_simulator(built)
    simulator.Initialize()
    simulator.AdvanceTo(0.5)
    best, t = float("inf"), 0.5
    for _ in range(repeats):
        start = time.process_time()
        simulator.AdvanceTo(t + duration)
        best = min(best, (time.process_time() - start) / (duration * scenario.sample_rate))
        t += duration
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=2.0)
    args = parser.parse_args()
    if args.count < 1 or args.repeats < 1 or not args.duration > 0:
        parser.error("--count and --repeats must be >= 1 and --duration > 0")
    base = us_per_sample(None, 0, args.duration, args.repeats)
    print(f"comparison diagram as built: {base:.1f} us per sample")
    for kind in KINDS:
        total = us_per_sample(kind, args.count, args.duration, args.repeats)
        print(f"  + {args.count} {kind:14s}: {total:7.1f} us per sample, {(total - base) / args.count:5.2f} us per system")


if __name__ == "__main__":
    main()
