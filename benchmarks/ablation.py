"""Where the comparison diagram's time goes: CPU per 5 ms sample as parts are taken away.

    python benchmarks/ablation.py [--repeats 3] [--duration 4.0]

Builds ``paper_fig3_fig4.yaml`` whole, then without its four estimates,
without its observers too, and last with ideal sensors and the true base
velocity and attitude as well (what is left: the plant, its controllers,
the ideal-signal sensors, the contact source and the logger). Each variant
is run ``--repeats`` times in this process; the figure is the least CPU
time (``process_time``) per sample of ``AdvanceTo(duration)`` after
``Initialize``. The differences between rows are what each part costs in
the diagram, all its Python callbacks and Drake's work for it included.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def variants():
    from diagrams.config.loading import load_scenario
    from diagrams.systems.sensors import SENSOR_PRESETS

    full = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    no_estimates = dataclasses.replace(full, estimates=[])
    no_observers = dataclasses.replace(no_estimates, observers=[])
    ideal = dataclasses.replace(no_observers, sensors="ideal", sensor_parameters=SENSOR_PRESETS["ideal"](),
                                base_velocity="truth", attitude="truth")
    return {"whole diagram": full, "without the 4 estimates": no_estimates,
            "without observers and estimates": no_observers,
            "also ideal sensors, true velocity and attitude": ideal}


def us_per_sample(scenario, duration: float, repeats: int) -> float:
    from diagrams.build import build_diagram, make_simulator

    best = float("inf")
    for _ in range(repeats):
        simulator = make_simulator(build_diagram(scenario))
        simulator.Initialize()
        start = time.process_time()
        simulator.AdvanceTo(duration)
        best = min(best, time.process_time() - start)
    return best / (duration * scenario.sample_rate) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=4.0)
    args = parser.parse_args()
    if args.repeats < 1 or not args.duration > 0:
        parser.error("--repeats must be >= 1 and --duration > 0")
    previous = None
    for name, scenario in variants().items():
        cost = us_per_sample(scenario, args.duration, args.repeats)
        step = "" if previous is None else f"   (the part taken away: {previous - cost:6.1f} us)"
        print(f"{name:48s} {cost:7.1f} us per sample{step}")
        previous = cost


if __name__ == "__main__":
    main()
