"""Isolation accuracy over random contacts: ``orbital-contact isolation-study``.

Each case: a random link among 2-7, a random point on its collision
surface (cylinder side between 10% and 90% of its length, or anywhere on
a sphere), a force of 5-20 N whose direction is within 60 degrees of the
inward normal (so it pushes into the surface), a configuration within
N(0, 5 deg) of ``q0`` per joint, the paper's sensor noise, Kalman-filter
velocity and MEKF attitude, the centroid-joints observer at 20 1/s, the
default detector and the ``decoupled`` isolator. The study is the campaign
``campaigns/isolation_accuracy.yaml`` (its sampler ``surface_contact`` is
below) run by ``diagrams.campaign_runner`` with ``--cases`` samples: a
process pool, a results store in the output directory, resumable.
"""

from __future__ import annotations

import csv
import functools
import json
import os
from pathlib import Path

import numpy as np

LINKS = ["link2", "link3", "link4", "link5", "link6", "link7"]  # the links the study samples
FIELDS = ["case", "seed", "true_link", "found_link", "status", "point_error_m", "force_error_N",
          "force_error_relative", "detection_delay_s"]


def surface_contact(rng, plant, scene_graph, link, max_tilt_deg: float = 60.0):
    """A random point on ``link``'s collision surface and a unit force direction
    pushing into it, both in the link frame."""
    from observers.geometry import link_primitives

    (shape,) = link_primitives(plant, scene_graph, link)
    if shape.kind == "sphere":
        normal_G = rng.normal(size=3)
        normal_G /= np.linalg.norm(normal_G)
        point_G = shape.radius * normal_G
    elif shape.kind == "cylinder":  # the side, away from the end caps
        angle = rng.uniform(0, 2 * np.pi)
        normal_G = np.array([np.cos(angle), np.sin(angle), 0.0])
        point_G = shape.radius * normal_G + [0, 0, rng.uniform(-0.4, 0.4) * shape.length]
    else:
        raise ValueError(f"surface_contact: {shape.kind} links are not sampled")
    normal_L = shape.R_LG @ normal_G
    tilt = rng.uniform(0, np.radians(max_tilt_deg))
    side = rng.normal(size=3)
    side -= (side @ normal_L) * normal_L
    side /= np.linalg.norm(side)
    return shape.R_LG @ point_G + shape.p_LG, -np.cos(tilt) * normal_L + np.sin(tilt) * side


@functools.lru_cache(maxsize=None)
def _plant(model: str):
    from diagrams.robot import make_orbital_plant

    return make_orbital_plant(model)


def link_rotation_in_world(link_name: str, q_deg, model: str = "paper_robot") -> np.ndarray:
    """``R_WL`` of a link of ``model`` at joint angles ``q_deg``, the base at the identity pose."""
    plant, robot = _plant(model)
    context = plant.CreateDefaultContext()
    for joint, angle in zip(robot.joints, np.radians(q_deg)):
        joint.set_angle(context, angle)
    return plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(link_name)).rotation().matrix()


CAMPAIGN = Path(__file__).resolve().parent / "campaigns" / "isolation_accuracy.yaml"


def study_campaign(cases: int, seed: int):
    """The isolation campaign with ``cases`` samples and campaign seed ``seed``.

    Case ``k`` depends only on ``seed`` and ``k``, so a study with more cases
    extends a smaller one (and its results store).
    """
    from diagrams.campaign import load_campaign

    return load_campaign(CAMPAIGN, overrides={"samples": cases, "seed": seed})


def run_case(args) -> dict:
    """Simulate case ``case`` of a study seeded with ``seed`` here; return its row (``FIELDS``)."""
    from diagrams.campaign_report import isolation_rows
    from diagrams.campaign_runner import run_case as run_campaign_case

    case, seed = args
    c = study_campaign(case + 1, seed).cases[case]
    result = run_campaign_case(c.payload())
    if result["status"] != "ok":
        raise RuntimeError(f"isolation case {case}: {result['error']}")
    return isolation_rows([{"case_index": c.index, "seed": c.seed, "status": "ok", "metrics": result["metrics"]}])[0]


def summarize(rows: list[dict]) -> dict:
    point = np.array([r["point_error_m"] for r in rows if r["point_error_m"] is not None])
    force = np.array([r["force_error_relative"] for r in rows if r["force_error_relative"] is not None])
    delays = np.array([r["detection_delay_s"] for r in rows if r["detection_delay_s"] is not None])
    statuses = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return {
        "cases": len(rows),
        "correct_link_rate": float(np.mean([r["found_link"] == r["true_link"] for r in rows])),
        "status_counts": statuses,
        "detected_rate": float(len(delays) / len(rows)),
        "median_point_error_m": float(np.median(point)) if len(point) else None,
        "p95_point_error_m": float(np.percentile(point, 95)) if len(point) else None,
        "median_force_error_relative": float(np.median(force)) if len(force) else None,
        "median_detection_delay_s": float(np.median(delays)) if len(delays) else None,
    }


def isolation_histograms(rows: list[dict]):
    """Figure: histograms of the point error and the relative force error of the isolated cases."""
    import matplotlib.pyplot as plt

    point = [100 * r["point_error_m"] for r in rows if r["point_error_m"] is not None]
    force = [100 * r["force_error_relative"] for r in rows if r["force_error_relative"] is not None]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].hist(point, bins=30)
    axes[0].set_xlabel("point error [cm]")
    axes[1].hist(force, bins=30)
    axes[1].set_xlabel("force error [% of |f|]")
    for ax in axes:
        ax.set_ylabel("cases")
    fig.suptitle(f"Isolation over {len(rows)} random contacts (decoupled method, paper noise)")
    fig.tight_layout()
    return fig


def plot_histograms(rows: list[dict], path: Path) -> None:
    """``isolation_histograms`` to ``path`` and ``plot_isolation_scatter`` to scatter.png beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diagrams.plots import plot_isolation_scatter

    for fig, target in ((isolation_histograms(rows), path), (plot_isolation_scatter(rows), path.with_name("scatter.png"))):
        fig.savefig(target, dpi=110)
        plt.close(fig)


def run_study(cases: int, seed: int, out: Path, workers: int | None = None, progress: bool = True) -> dict:
    """Run the isolation campaign (``campaigns/isolation_accuracy.yaml``) with ``cases``
    samples into ``out/results.sqlite`` (a rerun resumes it), then write ``cases.csv``,
    ``summary.json``, ``histogram.png`` and ``scatter.png``."""
    from diagrams.campaign_report import isolation_rows
    from diagrams.campaign_runner import run_campaign
    from diagrams.campaign_store import ResultsStore

    loaded = study_campaign(cases, seed)
    run = run_campaign(loaded, out, workers=workers, progress=progress)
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
