"""Speed of estimation from a recorded log (issue 33): the paper_fig3_fig4 observer stack run on
its own recorded CSV log, against real time. No plant is integrated: the playback source, the
MEKF, the velocity filter, the four observers' and estimates' samples.

    .venv/bin/python benchmarks/playback_speed.py [--repeats 3]

Prints the wall time of the whole ``estimate_from_log`` (reading, policies, building, running)
and of the run alone, each as a real-time factor (best of the repeats); then the run alone with
the stack cut down (no estimates; the playback and the filters only), which says where the time
goes."""

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

from diagrams.config.loading import load_scenario
from diagrams.logs.estimate import estimate_from_log
from diagrams.logs.recording import record_run, write_log

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenario", default=str(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml"))
    args = parser.parse_args()
    s = load_scenario(args.scenario)
    with tempfile.TemporaryDirectory() as d:
        result, log, channels, robot = record_run(s)
        path = Path(d) / "run.csv"
        write_log(path, log, channels, s, robot)
        print(f"{Path(args.scenario).name}: {s.duration:g} s; simulated and recorded in {result.wall_time:.2f} s "
              f"({s.duration / result.wall_time:.1f}x real time)")
        totals, runs = [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            estimated, _ = estimate_from_log(s, path)
            totals.append(time.perf_counter() - start)
            runs.append(estimated.run_wall_time)
        total, run = min(totals), min(runs)
        print(f"estimate_from_log: {total:.3f} s wall ({s.duration / total:.1f}x real time); "
              f"the playback run alone {run:.3f} s ({s.duration / run:.1f}x real time); best of {args.repeats}")
        for name, cut in (("without the estimates", dataclasses.replace(s, estimates=[])),
                          ("the playback and the filters only",
                           dataclasses.replace(s, estimates=[], observers=[], detector=None, isolator=None))):
            run = min(estimate_from_log(cut, path)[0].run_wall_time for _ in range(args.repeats))
            print(f"  {name}: the run {run:.3f} s ({s.duration / run:.1f}x real time)")


if __name__ == "__main__":
    main()
