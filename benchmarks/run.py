"""Timing of the shipped scenarios, the per-sample dynamics and one isolation, on one core.

    python benchmarks/run.py [--repeats 5]

Writes benchmarks/results/timing.json and prints a table. Each figure is the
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


def isolation_case():
    """A locator and the noiseless residuals of a contact on link 4 (paper_fig5's)."""
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.robot import add_orbital_plant
    from observers.contact_isolation import ContactLocator
    from observers.dynamics import contact_map

    builder = DiagramBuilder()
    plant, scene_graph, robot = add_orbital_plant(builder)
    locator = ContactLocator(plant, scene_graph, robot)
    q = np.radians([0, 40, 0, 110, 0, 45, 0])
    point = np.array([-0.0409, -0.0439, 0.65])
    residuals = contact_map(locator.dynamics, q, plant.GetBodyByName("link4"), point, "centroid_joints") @ np.r_[
        -10.0, 5.0, 8.0, 0.0, 0.0, 0.0]
    return locator, residuals, q


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    runs = {}
    for name in ("paper_sect6_3", "paper_fig3_fig4", "paper_fig5"):
        scenario = load_scenario(ROOT / "diagrams" / "scenarios" / f"{name}.yaml")
        walls = [simulate(scenario, built=build_diagram(scenario)).wall_time for _ in range(args.repeats)]
        runs[name] = {"simulated_s": scenario.duration, "wall_s": {"median": float(np.median(walls)),
                      "min": min(walls), "max": max(walls)},
                      "real_time_factor": float(scenario.duration / np.median(walls))}
    plant, robot = make_orbital_plant("paper_robot")
    dyn = FreeFloatingDynamics(plant, robot)
    rng = np.random.default_rng(0)
    context = plant.CreateDefaultContext()
    locator, residuals, q_iso = isolation_case()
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
        costs.setdefault("isolation, decoupled, 7 links", []).append(
            per_call_us(lambda: locator.isolate(residuals, q_iso, "decoupled"), 20))
        costs.setdefault("isolation, all_residuals", []).append(
            per_call_us(lambda: locator.isolate(residuals, q_iso, "all_residuals"), 20))
    results = {
        "machine": platform.platform(), "python": platform.python_version(), "repeats": args.repeats,
        "scenarios": runs,
        "per_call_us": {k: {"median": float(np.median(v)), "min": min(v), "max": max(v)} for k, v in costs.items()},
    }
    out = ROOT / "benchmarks" / "results" / "timing.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    for name, run in runs.items():
        w = run["wall_s"]
        print(f"{name:>16s} ({run['simulated_s']:g} s): median {w['median']:.2f} s wall [{w['min']:.2f}, {w['max']:.2f}], "
              f"{run['real_time_factor']:.1f}x real time")
    for k, v in results["per_call_us"].items():
        print(f"  {k:>42s}: {v['median']:8.1f} us [{v['min']:.1f}, {v['max']:.1f}]")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
