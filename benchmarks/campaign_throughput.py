"""Campaign throughput: cases per minute at 1 and 2 local workers, and on Dask.

    python benchmarks/campaign_throughput.py [--samples 6] [--duration 1.5] [--repeats 3]

The campaign: ``campaigns/scenarios/smoke_paper_sensors.yaml`` (the smoke
scenario with the paper's sensors, both observers) run for ``--duration``
s; 2 gains x ``--samples`` seeds. Each executor runs the same cases into a
fresh store; the wall time is the whole
``run_campaign`` call (pool start-up and imports included, as a user sees
it). Dask runs on a ``LocalCluster`` of 2 worker processes with 1 thread
each on this machine, started before the clock (its start-up is reported
separately); the Dask overhead is its wall time minus the 2-process pool's
on the same cases. ``--repeats`` rounds interleave the three executors and
the best round of each counts (the least disturbed on a shared machine);
every run must give the same numbers. Writes
benchmarks/results/campaign_throughput.json.
"""

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

CAMPAIGN = """
name: throughput
scenario: {base}
seed: 11
samples: {samples}
parameters:
  - {{name: duration, path: duration, values: [{duration}]}}
  - {{name: gain, paths: ["observers[0].gains.force", "observers[1].gains.moment"], values: [20, 40]}}
metrics: [estimates.bj_all.force_rms_norm, estimates.cj_decoupled.force_rms_norm]
"""


def main():
    from distributed import LocalCluster

    from diagrams.campaigns.campaign import load_campaign
    from diagrams.campaigns.runner import run_campaign
    from diagrams.campaigns.store import ResultsStore

    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=6, help="seeds per gain (cases = 2 x samples)")
    parser.add_argument("--duration", type=float, default=1.5, help="simulated seconds per case (>= 0.8)")
    parser.add_argument("--repeats", type=int, default=3, help="rounds of the three executors, interleaved")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="campaign-throughput-"))
    base = ROOT / "diagrams" / "campaigns" / "scenarios" / "smoke_paper_sensors.yaml"
    (work / "campaign.yaml").write_text(CAMPAIGN.format(samples=args.samples, base=base, duration=args.duration))
    loaded = load_campaign(work / "campaign.yaml")
    n = len(loaded.cases)
    walls = {"local_1": [], "local_2": [], "dask_2": []}
    case_walls = {k: [] for k in walls}
    stored = {}

    def timed(name, round_, **kwargs):
        out = work / f"{name}-{round_}"
        start = time.perf_counter()
        run = run_campaign(loaded, out, progress=False, **kwargs)
        wall = time.perf_counter() - start
        assert run.ran == n and run.errors == 0, run
        with ResultsStore(out) as store:
            rows = store.cases()
        metrics = {r["case_id"]: r["metrics"] for r in rows}
        assert stored.setdefault("reference", metrics) == metrics, f"{name}: other numbers"
        walls[name].append(wall)
        case_walls[name].append(sum(r["wall_time_s"] for r in rows) / n)
        print(f"round {round_} {name:>8s}: {n} cases in {wall:6.1f} s = {60 * n / wall:5.1f} cases/min "
              f"(mean case {case_walls[name][-1]:.2f} s in its worker; load {os.getloadavg()[0]:.1f})", flush=True)

    # The machine may be shared: the rounds interleave the executors, and the
    # best round of each is the least disturbed.
    start = time.perf_counter()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None)
    cluster_start = time.perf_counter() - start
    try:
        for round_ in range(args.repeats):
            timed("local_1", round_, workers=1)
            timed("local_2", round_, workers=2)
            timed("dask_2", round_, executor="dask", address=cluster.scheduler_address)
    finally:
        cluster.close()
    runs = {name: {"cases": n, "wall_s": w, "best_wall_s": min(w), "median_wall_s": float(np.median(w)),
                   "cases_per_minute_best": 60 * n / min(w), "cases_per_minute_median": 60 * n / float(np.median(w)),
                   "mean_case_wall_in_worker_s": case_walls[name]}
            for name, w in walls.items()}
    overhead = runs["dask_2"]["best_wall_s"] - runs["local_2"]["best_wall_s"]
    results = {
        "machine": platform.platform(), "cpus": os.cpu_count(), "load_average_at_end": os.getloadavg(),
        "cases": n, "simulated_s_per_case": args.duration, "repeats": args.repeats, "runs": runs,
        "dask_cluster_start_s": cluster_start,
        "dask_overhead_s": overhead, "dask_overhead_per_case_s": overhead / n,
        "dask_over_local_2_wall_ratio": runs["dask_2"]["best_wall_s"] / runs["local_2"]["best_wall_s"],
        "speedup_2_over_1": runs["local_1"]["best_wall_s"] / runs["local_2"]["best_wall_s"],
        "identical_results": True,  # asserted for every run above
    }
    out = ROOT / "benchmarks" / "results" / "campaign_throughput.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    for name, r in runs.items():
        print(f"{name:>8s}: best {r['best_wall_s']:.1f} s = {r['cases_per_minute_best']:.1f} cases/min, "
              f"median {r['median_wall_s']:.1f} s = {r['cases_per_minute_median']:.1f} cases/min")
    print(f"dask cluster start {cluster_start:.1f} s (not counted); dask overhead {overhead:+.1f} s "
          f"({overhead / n:+.2f} s per case) against the 2-process pool (best rounds); 2 workers are "
          f"{results['speedup_2_over_1']:.2f}x one; every run gave the same numbers")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
