"""Isolation accuracy over random contacts: ``orbital-contact isolation-study``.

Each case: a random body (the base or a link), a point drawn uniformly on
its *exposed* collision surface at the case's joint angles (not inside
another body's shape: no contact can happen there), a force of 5-20 N
within 60 degrees of the inward normal (so it pushes into the surface), a
configuration within N(0, 5 deg) of ``q0`` per joint, the paper's sensor
noise, Kalman-filter velocity and MEKF attitude, the centroid-joints
observer at 20 1/s, the default detector and isolator. The study is the
campaign ``campaigns/isolation_accuracy.yaml`` (its sampler is
``diagrams.campaigns.surface_contacts``) run by ``diagrams.campaigns.runner`` with
``--cases`` samples: a process pool, a results store in the output
directory, resumable.

Every case is labelled by its noiseless margin (``diagrams.views.outputs.
noiseless_margin``): ``identifiable`` when every other body misses the
noiseless residuals by at least 3 noise standard deviations, else
``ambiguous_by_geometry``. ``diagrams.campaigns.isolation_scores.summarize`` scores
the final answer (the one a user acts on) over each group and per body.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from diagrams.campaigns.campaign import load_campaign
from diagrams.campaigns.report import isolation_rows
from diagrams.campaigns.runner import run_campaign
from diagrams.campaigns.runner import run_case as run_campaign_case
from diagrams.campaigns.store import ResultsStore
from diagrams.campaigns.isolation_scores import FIELDS, isolation_histograms, summarize

CAMPAIGN = Path(__file__).resolve().parent / "isolation_accuracy.yaml"


def study_campaign(cases: int, seed: int):
    """The isolation campaign with ``cases`` samples and campaign seed ``seed``.

    Case ``k`` depends only on ``seed`` and ``k``, so a study with more cases
    extends a smaller one (and its results store).
    """
    return load_campaign(CAMPAIGN, overrides={"samples": cases, "seed": seed})


def run_case(args) -> dict:
    """Simulate case ``case`` of a study seeded with ``seed`` here; return its row (``FIELDS``)."""
    case, seed = args
    c = study_campaign(case + 1, seed).cases[case]
    result = run_campaign_case(c.payload())
    if result["status"] != "ok":
        raise RuntimeError(f"isolation case {case}: {result['error']}")
    return isolation_rows([{"case_index": c.index, "seed": c.seed, "status": "ok", "metrics": result["metrics"]}])[0]


def plot_histograms(rows: list[dict], path: Path) -> None:
    """``isolation_histograms`` to ``path`` and ``plot_isolation_scatter`` to scatter.png beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diagrams.views.plots import plot_isolation_scatter

    for fig, target in ((isolation_histograms(rows), path), (plot_isolation_scatter(rows), path.with_name("scatter.png"))):
        fig.savefig(target, dpi=110)
        plt.close(fig)


def run_study(cases: int, seed: int, out: Path, workers: int | None = None, progress: bool = True,
              keep_old_cases: bool = False) -> dict:
    """Run the isolation campaign (``campaigns/isolation_accuracy.yaml``) with ``cases``
    samples into ``out/results.sqlite`` (a rerun resumes it), then write ``cases.csv``,
    ``summary.json``, ``histogram.png`` and ``scatter.png``."""
    loaded = study_campaign(cases, seed)
    run = run_campaign(loaded, out, workers=workers, progress=progress, keep_old_cases=keep_old_cases)
    ids = {c.case_id for c in loaded.cases}
    with ResultsStore(out) as store:
        stored = [r for r in store.cases() if r["case_id"] in ids]
    rows = isolation_rows(stored)
    summary = (summarize(rows) if rows else {"cases": 0}) | {
        "seed": seed, "workers": workers or os.cpu_count() or 1, "wall_time_s": run.wall_time_s,
        "cases_that_raised": sum(r["status"] != "ok" for r in stored), "interrupted": run.interrupted}
    with open(out / "cases.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if rows:
        plot_histograms(rows, out / "histogram.png")
    return summary
