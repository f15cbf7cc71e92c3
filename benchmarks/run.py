"""Timing of the demo simulation and of the per-sample dynamics, on one core.

    python benchmarks/run.py [--repeats 5]

Writes benchmarks/results/demo.json and prints a table. Each figure is the
median of the repeats, with the min-max spread.
"""

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from diagrams.build import build_diagram, simulate
from diagrams.robot import make_orbital_plant
from diagrams.scenario import load_scenario
from observers import FreeFloatingDynamics, centroidal_terms

ROOT = Path(__file__).resolve().parents[1]


def per_call_us(fn, calls):
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e6


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_sect6_3.yaml")
    walls = []
    for _ in range(args.repeats):
        walls.append(simulate(scenario, built=build_diagram(scenario)).wall_time)
    plant, robot = make_orbital_plant("paper_robot")
    dyn = FreeFloatingDynamics(plant, robot)
    rng = np.random.default_rng(0)
    context = plant.CreateDefaultContext()
    costs = {"mass_matrix_and_derivatives (AutoDiff)": [], "centroidal_terms": [],
             "drake CalcMassMatrix + CalcBiasTerm": []}
    for _ in range(args.repeats):
        qs = rng.uniform(-2, 2, (200, dyn.n))
        it = iter(qs)
        costs["mass_matrix_and_derivatives (AutoDiff)"].append(
            per_call_us(lambda: dyn.mass_matrix_and_derivatives(next(it)), len(qs)))
        M, dM = dyn.mass_matrix_and_derivatives(qs[0])
        costs["centroidal_terms"].append(per_call_us(lambda: centroidal_terms(M, dM), 200))
        costs["drake CalcMassMatrix + CalcBiasTerm"].append(
            per_call_us(lambda: (plant.CalcMassMatrix(context), plant.CalcBiasTerm(context)), 200))
    results = {
        "machine": platform.platform(), "python": platform.python_version(), "repeats": args.repeats,
        "demo_wall_s": {"median": float(np.median(walls)), "min": min(walls), "max": max(walls)},
        "demo_real_time_factor": float(scenario.duration / np.median(walls)),
        "per_call_us": {k: {"median": float(np.median(v)), "min": min(v), "max": max(v)} for k, v in costs.items()},
    }
    out = ROOT / "benchmarks" / "results" / "demo.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"demo (paper_sect6_3, {scenario.duration:g} s): median {results['demo_wall_s']['median']:.2f} s wall "
          f"[{min(walls):.2f}, {max(walls):.2f}], {results['demo_real_time_factor']:.1f}x real time")
    for k, v in results["per_call_us"].items():
        print(f"  {k:>42s}: {v['median']:8.1f} us [{v['min']:.1f}, {v['max']:.1f}]")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
