"""Integrator choices against what they cost in accuracy: is a cheaper integrator accurate enough?

    python benchmarks/integrators.py [--repeats 3] [--out benchmarks/results/integrators.json]

For each candidate Drake ``SimulatorConfig`` (the schema's ``simulator:``),
on one core:

- the real-time factor of the comparison diagram (``paper_fig3_fig4.yaml``,
  the paper's sensors), median of ``--repeats`` runs of CPU time, and its
  integrator steps and derivative evaluations per 5 ms sample;
- what the choice does to its results: every estimate's settled force RMS
  error (``metrics.json``'s ``force_rms_norm``), relative to the default's;
- accuracy where there is an exact answer: the noiseless Sect. 6.3 scenario
  (``paper_sect6_3.yaml``, continuous measurements), each estimate's settled
  force error against the true force, and the drift of the system's linear
  momentum over the run (no external force outside the contact window is
  conserved exactly by the true dynamics).

The default (error-controlled RK3 at 1e-6, 10 ms largest step) is the
reference. Nothing here changes the default; the table is for choosing one.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from diagrams.config.resolve import robot_description

ROOT = Path(__file__).resolve().parents[1]

CANDIDATES = {
    "default: runge_kutta3, error control, 1e-6, max 10 ms": {},
    "runge_kutta3, fixed 5 ms": {"use_error_control": False, "max_step_size": 0.005},
    "runge_kutta2, fixed 5 ms": {"integration_scheme": "runge_kutta2", "use_error_control": False,
                                 "max_step_size": 0.005},
    "runge_kutta3, fixed 1 ms": {"use_error_control": False, "max_step_size": 0.001},
    "runge_kutta3, error control, 1e-4": {"accuracy": 1e-4},
}


def with_simulator(scenario, changes: dict):
    import dataclasses

    from pydrake.systems.analysis import SimulatorConfig

    from diagrams.config.data import to_data

    return dataclasses.replace(scenario, simulator=SimulatorConfig(**to_data(scenario.simulator) | changes))


def timed_run(scenario):
    """(result, CPU s, steps per sample, derivative evaluations per sample) of one run."""
    from diagrams.build import build_diagram, logged_result, make_simulator

    built = build_diagram(scenario)
    simulator = make_simulator(built)
    start = time.process_time()
    simulator.Initialize()
    simulator.AdvanceTo(scenario.duration)
    cpu = time.process_time() - start
    samples = scenario.duration * scenario.sample_rate if scenario.sample_rate > 0 else scenario.duration / 0.005
    result = logged_result(built, simulator.get_context(), scenario, cpu)
    integrator = simulator.get_integrator()
    return (result, cpu, simulator.get_num_steps_taken() / samples,
            integrator.get_num_derivative_evaluations() / samples)


def momentum_drift(result) -> float:
    """Largest change of the system's linear momentum (N s) outside any contact, from the logs."""
    from diagrams.views.analysis import analysis_plant

    plant, robot = analysis_plant(robot_description(result.scenario))
    context = plant.CreateDefaultContext()
    free = np.ones(len(result.t), bool)
    for c in result.scenario.contacts:
        free &= ~((result.t >= c.start) & (result.t <= c.end + 0.01))
    momenta = []
    for x in result["robot_state"][free]:
        plant.SetPositionsAndVelocities(context, robot.instance, x)
        momenta.append(plant.CalcSpatialMomentumInWorldAboutPoint(context, [robot.instance], np.zeros(3))
                       .translational())
    before = [m for m, t in zip(momenta, result.t[free]) if t < result.scenario.contacts[0].start]
    after = [m for m, t in zip(momenta, result.t[free]) if t > result.scenario.contacts[-1].end]
    return float(max(np.max(np.linalg.norm(np.array(before) - before[0], axis=1)),
                     np.max(np.linalg.norm(np.array(after) - after[0], axis=1))))


def main() -> None:
    from diagrams.config.loading import load_scenario
    from diagrams.views.outputs import compute_metrics

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "integrators.json")
    args = parser.parse_args()
    comparison = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    noiseless = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_sect6_3.yaml")
    table = {}
    for label, changes in CANDIDATES.items():
        runs = [timed_run(with_simulator(comparison, changes)) for _ in range(args.repeats)]
        factors = [comparison.duration / cpu for _, cpu, _, _ in runs]
        result, _, steps, derivatives = runs[0]
        estimates = compute_metrics(result)["estimates"]
        exact, _, _, _ = timed_run(with_simulator(noiseless, changes))
        exact_estimates = compute_metrics(exact)["estimates"]
        table[label] = {
            "real_time_factor": {"median": float(np.median(factors)), "min": min(factors), "max": max(factors)},
            "steps_per_sample": steps, "derivative_evaluations_per_sample": derivatives,
            "fig3_fig4_force_rms": {name: e.get("force_rms_norm") for name, e in estimates.items()},
            "noiseless_force_rms": {name: e.get("force_rms_norm") for name, e in exact_estimates.items()},
            "noiseless_momentum_drift_n_s": momentum_drift(exact),
        }
    reference = next(iter(table.values()))
    print(f"{'simulator':<52} {'RTF':>6} {'steps':>6} {'derivs':>7} {'fig3-4 rms vs default':>22} "
          f"{'noiseless rms N':>16} {'p drift N s':>12}")
    for label, row in table.items():
        ratios = [row["fig3_fig4_force_rms"][k] / v for k, v in reference["fig3_fig4_force_rms"].items() if v]
        exact = max(v for v in row["noiseless_force_rms"].values() if v is not None)
        print(f"{label:<52} {row['real_time_factor']['median']:6.2f} {row['steps_per_sample']:6.2f} "
              f"{row['derivative_evaluations_per_sample']:7.2f} {min(ratios):10.4f}-{max(ratios):<10.4f} "
              f"{exact:16.2e} {row['noiseless_momentum_drift_n_s']:12.2e}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(table, indent=2) + "\n")


if __name__ == "__main__":
    main()
