"""Which of our Python functions run how often per sensor sample, and what they cost.

    python benchmarks/callbacks.py [diagrams/scenarios/paper_fig3_fig4.yaml] [--duration 2.0] [--top 25]
    python benchmarks/callbacks.py --census
    python benchmarks/callbacks.py --timers

Simulates the scenario (the first 0.5 s are left out: start-up) under
``cProfile`` and prints, for every function defined in ``observers/`` or
``diagrams/``, its calls per sample (``sample_rate`` samples per second) and
its own and cumulative CPU time per sample, sorted by cumulative time. A
function called about 3-4 times per sample runs at every stage of the
integrator (RK3 evaluates 3 stages, error control one more); once per sample
is a sampled update. Also prints the integrator's step count per sample.
The profiler's own overhead inflates the times (about 2x here); the call
counts are exact.

``--census`` counts instead the calls that Drake makes into our Python per
sample (callbacks: output ports, cache entries, events, derivatives; calls
between our own functions are not counted), per block class and in all:
every callback costs the pybind trampoline on top of its work.

``--timers`` times every callback instead, without the profiler: a
``perf_counter`` around each (0.1 us of its own), its time less the nested
callbacks' (the C++ work it sets off, upstream systems included, stays in
it). These are what our Python costs inside the whole diagram, where a
numpy or pydrake call costs several times what it costs alone (the
diagram's code and data do not stay in the caches from one call to the next).
"""

from __future__ import annotations

import argparse
import ast
import cProfile
import collections
import functools
import pstats
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# pydrake functions through which Drake calls our Python (the simulator loop, Eval of a port or cache entry).
DRAKE_ENTRY_POINTS = ("AdvanceTo", "Eval", "Calc")


def _profile(scenario_path: Path, duration: float, warmup: float):
    from diagrams.build import build_diagram, make_simulator
    from diagrams.config.loading import load_scenario

    scenario = load_scenario(scenario_path)
    simulator = make_simulator(build_diagram(scenario))
    simulator.Initialize()
    simulator.AdvanceTo(warmup)
    steps_before = simulator.get_num_steps_taken()
    profiler = cProfile.Profile()
    profiler.enable()
    simulator.AdvanceTo(warmup + duration)
    profiler.disable()
    samples = duration * scenario.sample_rate
    return pstats.Stats(profiler).stats, (simulator.get_num_steps_taken() - steps_before) / samples, samples


@functools.lru_cache(maxsize=None)
def _code_root() -> Path:
    """The checkout whose ``diagrams`` is imported (another commit's, first on ``PYTHONPATH``)."""
    import diagrams

    return Path(diagrams.__file__).resolve().parents[1]


def _ours(filename: str) -> Path | None:
    path, root = Path(filename), _code_root()
    if root in path.parents and path.parts[len(root.parts)] in ("observers", "diagrams"):
        return path
    return None


def profile(scenario_path: Path, duration: float, warmup: float = 0.5):
    stats, steps, samples = _profile(scenario_path, duration, warmup)
    rows = []
    for (filename, line, name), (_, calls, own, cumulative, _) in stats.items():
        path = _ours(filename)
        if path is not None:
            rows.append((f"{path.relative_to(_code_root())}:{line} {name}", calls / samples, 1e6 * own / samples,
                         1e6 * cumulative / samples))
    rows.sort(key=lambda r: -r[3])
    return rows, steps, samples


@functools.lru_cache(maxsize=None)
def _classes(path: Path) -> list[tuple[int, int, str]]:
    """(first line, last line, name) of the classes defined in ``path``."""
    tree = ast.parse(path.read_text())
    return [(node.lineno, node.end_lineno, node.name) for node in ast.walk(tree) if isinstance(node, ast.ClassDef)]


def _owner(path: Path, line: int) -> str:
    """The innermost class of ``path`` around ``line`` (the block whose method or lambda it is)."""
    inside = [(first, name) for first, last, name in _classes(path) if first <= line <= last]
    return max(inside)[1] if inside else f"{path.stem} (module function)"


def census(scenario_path: Path, duration: float, warmup: float = 0.5) -> tuple[dict, float]:
    """``({block class: {function: callbacks per sample}}, callbacks per sample in all)``."""
    stats, _, samples = _profile(scenario_path, duration, warmup)
    blocks = collections.defaultdict(dict)
    for (filename, line, name), (_, _, _, _, callers) in stats.items():
        path = _ours(filename)
        if path is None:
            continue
        from_drake = sum(counts[1] for (caller_file, _, caller), counts in callers.items()
                         if caller_file == "~" and any(entry in caller for entry in DRAKE_ENTRY_POINTS))
        if from_drake:
            blocks[_owner(path, line)][f"{name} (line {line})"] = from_drake / samples
    total = sum(sum(functions.values()) for functions in blocks.values())
    return dict(blocks), total


def callback_timers(scenario_path: Path, duration: float, warmup: float = 0.5) -> tuple[dict, float]:
    """``({callback: (calls per sample, us per sample)}, us of CPU per sample in all)``; each callback's
    time excludes the callbacks nested in it."""
    import sys
    import time

    from pydrake.systems.framework import LeafSystem, ValueProducer

    import diagrams.build  # noqa: F401  (every block's module, before the patches)
    from observers.leaf_system import WitnessFreeLeafSystem

    totals = collections.defaultdict(lambda: [0, 0.0])
    nested = [0.0]  # per open callback: the time of the callbacks inside it
    clock = time.perf_counter

    def timed(key, function):
        def callback(*args):
            nested.append(0.0)
            start = clock()
            try:
                return function(*args)
            finally:
                elapsed = clock() - start
                inside = nested.pop()
                nested[-1] += elapsed
                entry = totals[key]
                entry[0] += 1
                entry[1] += elapsed - inside
        return callback

    def declaring(method, index):
        declare = getattr(LeafSystem, method)

        def patched(self, *args, **kwargs):
            args = list(args)
            if len(args) > index and callable(args[index]):
                name = args[0] if isinstance(args[0], str) else method.replace("Declare", "").replace("Event", "")
                args[index] = timed(f"{type(self).__name__} {name} ({getattr(args[index], '__name__', '')})",
                                    args[index])
            return declare(self, *args, **kwargs)
        return patched

    patches = [(WitnessFreeLeafSystem, method, declaring(method, index)) for method, index in (
        ("DeclareVectorOutputPort", 2), ("DeclareAbstractOutputPort", 2), ("DeclarePeriodicDiscreteUpdateEvent", 2),
        ("DeclarePeriodicUnrestrictedUpdateEvent", 2), ("DeclarePeriodicPublishEvent", 2))]

    def producer(allocate=None, calc=None):
        return ValueProducer(allocate=allocate, calc=timed(f"cache entry ({calc.__qualname__})", calc))
    patches += [(module, "ValueProducer", producer) for name, module in list(sys.modules.items())
                if name.startswith(("observers", "diagrams"))
                and getattr(module, "ValueProducer", None) is ValueProducer]
    classes, stack = [], [WitnessFreeLeafSystem]
    while stack:  # every block class, for the ones that integrate a continuous state
        cls = stack.pop()
        classes.append(cls)
        stack.extend(cls.__subclasses__())
    patches += [(cls, "DoCalcTimeDerivatives",
                 timed(f"{cls.__name__} DoCalcTimeDerivatives", cls.DoCalcTimeDerivatives))
                for cls in set(classes) if "DoCalcTimeDerivatives" in vars(cls)]
    saved = [(owner, name, owner.__dict__.get(name)) for owner, name, _ in patches]
    try:
        for owner, name, value in patches:
            setattr(owner, name, value)
        from diagrams.build import build_diagram, make_simulator
        from diagrams.config.loading import load_scenario

        scenario = load_scenario(scenario_path)
        simulator = make_simulator(build_diagram(scenario))
        simulator.Initialize()
        simulator.AdvanceTo(warmup)
        totals.clear()
        start = time.process_time()
        simulator.AdvanceTo(warmup + duration)
        cpu = time.process_time() - start
    finally:
        for owner, name, value in saved:
            if value is None:
                delattr(owner, name)
            else:
                setattr(owner, name, value)
    samples = duration * scenario.sample_rate
    return ({key: (calls / samples, 1e6 * seconds / samples) for key, (calls, seconds) in totals.items()},
            1e6 * cpu / samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", nargs="?", default=ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml",
                        type=Path)
    parser.add_argument("--duration", type=float, default=2.0, help="s simulated under the profiler")
    parser.add_argument("--top", type=int, default=25)
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument("--census", action="store_true", help="count Drake's calls into our Python per block")
    kind.add_argument("--timers", action="store_true", help="time each callback in the diagram (no profiler)")
    args = parser.parse_args()
    if args.timers:
        rows, cpu = callback_timers(args.scenario, args.duration)
        ours = sum(us for _, us in rows.values())
        print(f"{args.scenario.name}: {cpu:.1f} us of CPU per sample, {ours:.1f} us of it in our callbacks "
              f"({sum(calls for calls, _ in rows.values()):.1f} per sample)")
        print(f"{'callback':<86} {'calls/sample':>12} {'us/sample':>10}")
        for key, (calls, us) in sorted(rows.items(), key=lambda kv: -kv[1][1])[:args.top]:
            print(f"{key[:86]:<86} {calls:12.2f} {us:10.1f}")
        return
    if args.census:
        blocks, total = census(args.scenario, args.duration)
        print(f"{args.scenario.name}: {total:.1f} callbacks from Drake into our Python per sample")
        for block, functions in sorted(blocks.items(), key=lambda kv: -sum(kv[1].values())):
            print(f"{sum(functions.values()):7.2f}  {block}: " + ", ".join(
                f"{name} {count:.2f}" for name, count in sorted(functions.items(), key=lambda kv: -kv[1])))
        return
    rows, steps, samples = profile(args.scenario, args.duration)
    print(f"{args.scenario.name}: {samples:.0f} samples, {steps:.2f} integrator steps per sample")
    print(f"{'function':<78} {'calls/sample':>12} {'own us':>8} {'cum us':>8}")
    for name, calls, own, cumulative in rows[:args.top]:
        print(f"{name[:78]:<78} {calls:12.2f} {own:8.1f} {cumulative:8.1f}")


if __name__ == "__main__":
    main()
