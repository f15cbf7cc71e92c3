"""Real-time factor of a scenario on two checkouts, run alternately (before/after on a shared machine).

    python benchmarks/rtf_pairs.py BEFORE_DIR AFTER_DIR [--pairs 9] [--scenario paper_fig3_fig4.yaml]
                                   [--no-observers | --harness]

Each run is a fresh process in its checkout (working directory and ``PYTHONPATH``): it builds the scenario,
initializes the simulator and times ``AdvanceTo(duration)`` in CPU time (``process_time``).
Before and after alternate, so a change in the machine's load hits both alike; prints each
side's median with its interquartile range and the median of the per-pair ratios (after /
before), the steadier figure on a shared machine. ``--no-observers`` drops the observers and
estimates (what is left: plant, sensors, filters, controllers, actuation, contact source).
``--harness`` times instead ``run.py``'s per-sample cost of both observers with their four
estimates (``ObserverHarness``, paper robot, 400 samples, the least of 3 runs in the process,
the cost of fixing the inputs subtracted), in us: this script's ``run.py`` on each checkout's
blocks.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys

RUN = """
import dataclasses, sys, time
from pathlib import Path
from diagrams.build import build_diagram, make_simulator
from diagrams.config.loading import load_scenario
s = load_scenario(Path(sys.argv[1]) / "diagrams" / "scenarios" / sys.argv[2])
if sys.argv[3] == "1":
    s = dataclasses.replace(s, observers=[], estimates=[])
simulator = make_simulator(build_diagram(s))
simulator.Initialize()
start = time.process_time()
simulator.AdvanceTo(s.duration)
print(s.duration / (time.process_time() - start))
"""


HARNESS = """
import sys
sys.path.insert(0, sys.argv[1])  # this script's benchmarks/run.py, on the checkout's blocks
from run import ObserverHarness
from diagrams.systems.robot import make_orbital_plant
harness = ObserverHarness(*make_orbital_plant("paper_robot"))
samples = harness.samples(400)
print(min(total - fixing for total, fixing in (harness.run(samples) for _ in range(3))))
"""


def measure(checkout: str, scenario: str, no_observers: bool, harness: bool) -> float:
    env = dict(os.environ, PYTHONPATH=checkout)
    # In the checkout: ``python -c`` puts the working directory first on the path.
    args = [HARNESS, os.path.dirname(os.path.abspath(__file__))] if harness else [
        RUN, checkout, scenario, "1" if no_observers else "0"]
    out = subprocess.run([sys.executable, "-c", *args], env=env, cwd=checkout, check=True, capture_output=True,
                         text=True).stdout
    return float(out.split()[-1])


def summary(values) -> str:
    q1, _, q3 = statistics.quantiles(values, n=4) if len(values) > 1 else (values[0],) * 3
    return f"{statistics.median(values):.2f} (IQR {q1:.2f}-{q3:.2f}, range {min(values):.2f}-{max(values):.2f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--pairs", type=int, default=9)
    parser.add_argument("--scenario", default="paper_fig3_fig4.yaml")
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument("--no-observers", action="store_true")
    kind.add_argument("--harness", action="store_true")
    args = parser.parse_args()
    if args.pairs < 1:
        parser.error(f"--pairs must be >= 1, got {args.pairs}")
    before, after = [], []
    for _ in range(args.pairs):
        before.append(measure(args.before, args.scenario, args.no_observers, args.harness))
        after.append(measure(args.after, args.scenario, args.no_observers, args.harness))
    if args.harness:
        print(f"both observers + 4 estimates, paper robot, {args.pairs} pairs, CPU us per sample")
    else:
        print(f"{args.scenario}{' without observers' if args.no_observers else ''}, {args.pairs} pairs, CPU-time RTF")
    print(f"  before {summary(before)}")
    print(f"  after  {summary(after)}")
    print(f"  after / before, per pair {summary([a / b for a, b in zip(after, before)])}")


if __name__ == "__main__":
    main()
