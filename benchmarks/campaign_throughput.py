"""Campaign throughput: cases per minute at 1 and 2 local workers, and on Dask.

    python benchmarks/campaign_throughput.py [--samples 6]

The campaign: ``campaigns/scenarios/smoke_paper_sensors.yaml`` (the smoke
scenario with the paper's sensors, both observers, 1 s runs); 2 gains x ``--samples`` seeds. Each
executor runs the same cases into a fresh store; the wall time is the whole
``run_campaign`` call (pool start-up and imports included, as a user sees
it). Dask runs on a ``LocalCluster`` of 2 worker processes with 1 thread
each on this machine, started before the clock (its start-up is reported
separately); the Dask overhead is its wall time minus the 2-process pool's
on the same cases. Writes benchmarks/results/campaign_throughput.json.
"""

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CAMPAIGN = """
name: throughput
scenario: {base}
seed: 11
samples: {samples}
parameters:
  - {{name: gain, paths: ["observers[0].gains.force", "observers[1].gains.moment"], values: [20, 40]}}
metrics: [estimates.bj_all.force_rms_norm, estimates.cj_decoupled.force_rms_norm]
"""


def main():
    from distributed import LocalCluster

    from diagrams.campaign import load_campaign
    from diagrams.campaign_runner import run_campaign
    from diagrams.campaign_store import ResultsStore

    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=6, help="seeds per gain (cases = 2 x samples)")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="campaign-throughput-"))
    base = ROOT / "diagrams" / "campaigns" / "scenarios" / "smoke_paper_sensors.yaml"
    (work / "campaign.yaml").write_text(CAMPAIGN.format(samples=args.samples, base=base))
    loaded = load_campaign(work / "campaign.yaml")
    n = len(loaded.cases)
    runs, stored = {}, {}

    def timed(name, **kwargs):
        start = time.perf_counter()
        run = run_campaign(loaded, work / name, progress=False, **kwargs)
        wall = time.perf_counter() - start
        assert run.ran == n and run.errors == 0, run
        with ResultsStore(work / name) as store:
            rows = store.cases()
        stored[name] = {r["case_id"]: r["metrics"] for r in rows}
        runs[name] = {"cases": n, "wall_s": wall, "cases_per_minute": 60 * n / wall,
                      "mean_case_wall_s": sum(r["wall_time_s"] for r in rows) / n}
        print(f"{name:>8s}: {n} cases in {wall:6.1f} s = {60 * n / wall:5.1f} cases/min "
              f"(mean case {runs[name]['mean_case_wall_s']:.2f} s inside its worker)")

    timed("local_1", workers=1)
    timed("local_2", workers=2)
    start = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        cluster_start = time.perf_counter() - start
        timed("dask_2", executor="dask", address=cluster.scheduler_address)
    same = stored["local_1"] == stored["local_2"] == stored["dask_2"]
    overhead = runs["dask_2"]["wall_s"] - runs["local_2"]["wall_s"]
    results = {
        "machine": platform.platform(), "cpus": os.cpu_count(), "load_average_at_end": os.getloadavg(),
        "cases": n, "runs": runs, "dask_cluster_start_s": cluster_start,
        "dask_overhead_s": overhead, "dask_overhead_per_case_s": overhead / n,
        "dask_over_local_2_wall_ratio": runs["dask_2"]["wall_s"] / runs["local_2"]["wall_s"],
        "speedup_2_over_1": runs["local_2"]["cases_per_minute"] / runs["local_1"]["cases_per_minute"],
        "identical_results": same,
    }
    out = ROOT / "benchmarks" / "results" / "campaign_throughput.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"dask cluster start {cluster_start:.1f} s (not counted); dask overhead {overhead:+.1f} s "
          f"({overhead / n:+.2f} s per case) against the 2-process pool; 2 workers are "
          f"{results['speedup_2_over_1']:.2f}x one; results identical: {same}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
