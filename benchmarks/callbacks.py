"""Which of our Python functions run how often per sensor sample, and what they cost.

    python benchmarks/callbacks.py [diagrams/scenarios/paper_fig3_fig4.yaml] [--duration 2.0] [--top 25]

Simulates the scenario (the first 0.5 s are left out: start-up) under
``cProfile`` and prints, for every function defined in ``observers/`` or
``diagrams/``, its calls per sample (``sample_rate`` samples per second) and
its own and cumulative CPU time per sample, sorted by cumulative time. A
function called about 3-4 times per sample runs at every stage of the
integrator (RK3 evaluates 3 stages, error control one more); once per sample
is a sampled update. Also prints the integrator's step count per sample.
The profiler's own overhead inflates the times (about 2x here); the call
counts are exact.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def profile(scenario_path: Path, duration: float, warmup: float = 0.5):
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
    steps = simulator.get_num_steps_taken() - steps_before
    rows = []
    for (filename, line, name), (_, calls, own, cumulative, _) in pstats.Stats(profiler).stats.items():
        path = Path(filename)
        if ROOT in path.parents and path.parts[len(ROOT.parts)] in ("observers", "diagrams"):
            rows.append((f"{path.relative_to(ROOT)}:{line} {name}", calls / samples, 1e6 * own / samples,
                         1e6 * cumulative / samples))
    rows.sort(key=lambda r: -r[3])
    return rows, steps / samples, samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", nargs="?", default=ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml",
                        type=Path)
    parser.add_argument("--duration", type=float, default=2.0, help="s simulated under the profiler")
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args()
    rows, steps, samples = profile(args.scenario, args.duration)
    print(f"{args.scenario.name}: {samples:.0f} samples, {steps:.2f} integrator steps per sample")
    print(f"{'function':<78} {'calls/sample':>12} {'own us':>8} {'cum us':>8}")
    for name, calls, own, cumulative in rows[:args.top]:
        print(f"{name[:78]:<78} {calls:12.2f} {own:8.1f} {cumulative:8.1f}")


if __name__ == "__main__":
    main()
