"""Isolation accuracy over random contacts: ``orbital-contact isolation-study``.

Each case: a random body (the base or a link), a point drawn uniformly on
its *exposed* collision surface at the case's joint angles (not inside
another body's shape: no contact can happen there), a force of 5-20 N
within 60 degrees of the inward normal (so it pushes into the surface), a
configuration within N(0, 5 deg) of ``q0`` per joint, the paper's sensor
noise, Kalman-filter velocity and MEKF attitude, the centroid-joints
observer at 20 1/s, the default detector and isolator. The study is the
campaign ``campaigns/isolation_accuracy.yaml`` (its sampler
``surface_contact`` is below) run by ``diagrams.campaign_runner`` with
``--cases`` samples: a process pool, a results store in the output
directory, resumable.

Every case is labelled by its noiseless margin (``diagrams.outputs.
noiseless_margin``): ``identifiable`` when every other body misses the
noiseless residuals by at least 3 noise standard deviations, else
``ambiguous_by_geometry``. ``summarize`` scores the final answer (the one a
user acts on) over each group and per body.
"""

from __future__ import annotations

import csv
import functools
import json
import os
from pathlib import Path

import numpy as np

BODIES = ["base", "link1", "link2", "link3", "link4", "link5", "link6", "link7"]  # what the study samples
FIELDS = ["case", "seed", "true_body", "body", "status", "candidates", "margin", "noiseless_margin", "identifiable",
          "point_error_m", "point_sigma_m", "force_error_relative", "stability", "detection_delay_s"]


def surface_contact(rng, locator, body: str, q, max_tilt_deg: float = 60.0, tries: int = 1000):
    """A point drawn uniformly on ``body``'s exposed collision surface at joint angles ``q``
    and a unit force direction pushing into it within ``max_tilt_deg`` of the inward normal,
    both in the body frame. ``locator``: a ``ContactLocator`` of the robot (its geometry)."""
    from observers.geometry import random_surface_point, surface_area

    i = locator.body_names.index(body)
    shapes = locator.surfaces[i].shapes
    if not shapes:
        raise ValueError(f"surface_contact: body {body!r} has no collision shape")
    areas = np.array([surface_area(shape) for shape in shapes])
    for _ in range(tries):
        shape = shapes[int(rng.choice(len(shapes), p=areas / areas.sum()))]
        point_G, normal_G = random_surface_point(rng, shape)
        point, normal = shape.R_LG @ point_G + shape.p_LG, shape.R_LG @ normal_G
        if locator.exposed(i, point, q)[0]:
            break
    else:
        raise ValueError(f"surface_contact: no exposed point found on {body!r} in {tries} draws")
    tilt = rng.uniform(0, np.radians(max_tilt_deg))
    side = rng.normal(size=3)
    side -= (side @ normal) * normal
    side /= np.linalg.norm(side)
    return point, -np.cos(tilt) * normal + np.sin(tilt) * side


@functools.lru_cache(maxsize=None)
def study_locator(model: str):
    """A ``ContactLocator`` of ``model`` (centroid-joints coordinates), built once per process."""
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.robot import add_orbital_plant
    from observers.contact_isolation import ContactLocator

    plant, scene_graph, robot = add_orbital_plant(DiagramBuilder(), model)
    return ContactLocator(plant, scene_graph, robot, "centroid_joints")


def body_rotation_in_world(body: str, q_deg, model: str = "paper_robot") -> np.ndarray:
    """``R_WL`` of a body of ``model`` at joint angles ``q_deg``, the base at the identity pose."""
    locator = study_locator(model)
    i = locator.body_names.index(body)
    return locator.dynamics.body_pose_in_base(np.radians(q_deg), locator.bodies[i]).rotation().matrix()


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


def _rate(rows, test):
    return float(np.mean([bool(test(r)) for r in rows])) if rows else None


def _group(rows: list[dict]) -> dict:
    """Scores of the final answers of ``rows`` (the isolated answer is the one a user acts on)."""
    point = np.array([r["point_error_m"] for r in rows if r["status"] == "isolated" and r["body"] == r["true_body"]
                      and r["point_error_m"] is not None])
    return {
        "cases": len(rows),
        "correct_link_rate": _rate(rows, lambda r: r["status"] == "isolated" and r["body"] == r["true_body"]),
        "wrong_isolated_rate": _rate(rows, lambda r: r["status"] == "isolated" and r["body"] != r["true_body"]),
        "ambiguous_rate": _rate(rows, lambda r: r["status"] == "ambiguous"),
        "no_fit_rate": _rate(rows, lambda r: r["status"] == "no_fit"),
        # the true body is the isolated one, or among an ambiguous answer's candidates
        "true_link_in_candidates_rate": _rate(rows, lambda r: (r["status"] == "isolated" and r["body"] == r["true_body"])
                                              or (r["status"] == "ambiguous" and r["true_body"] in r["candidates"])),
        "best_body_correct_rate": _rate(rows, lambda r: r["body"] == r["true_body"]),
        "median_point_error_m": float(np.median(point)) if len(point) else None,
        "p95_point_error_m": float(np.percentile(point, 95)) if len(point) else None,
        "max_point_error_m": float(np.max(point)) if len(point) else None,
    }


def summarize(rows: list[dict]) -> dict:
    """``all``, ``identifiable``, ``ambiguous_by_geometry`` and ``per_link`` scores of the study's rows."""
    force = np.array([r["force_error_relative"] for r in rows if r["force_error_relative"] is not None])
    delays = np.array([r["detection_delay_s"] for r in rows if r["detection_delay_s"] is not None])
    stability = np.array([r["stability"] for r in rows if r["stability"] is not None])
    statuses = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    labelled = [r for r in rows if r["identifiable"] is not None]
    return {
        "cases": len(rows),
        "status_counts": statuses,
        "detected_rate": float(len(delays) / len(rows)),
        "all": _group(rows),
        "identifiable": _group([r for r in labelled if r["identifiable"]]),
        "ambiguous_by_geometry": _group([r for r in labelled if not r["identifiable"]]),
        "per_link": {body: _group([r for r in rows if r["true_body"] == body]) | {
            "identifiable": sum(bool(r["identifiable"]) for r in rows if r["true_body"] == body)}
            for body in sorted({r["true_body"] for r in rows}, key=lambda b: (b != "base", b))},
        "median_force_error_relative": float(np.median(force)) if len(force) else None,
        "median_detection_delay_s": float(np.median(delays)) if len(delays) else None,
        "median_stability": float(np.median(stability)) if len(stability) else None,
    }


def isolation_histograms(rows: list[dict]):
    """Figure: histograms of the point error and the relative force error of the isolated cases."""
    import matplotlib.pyplot as plt

    point = [100 * r["point_error_m"] for r in rows if r["point_error_m"] is not None and r["body"] == r["true_body"]]
    force = [100 * r["force_error_relative"] for r in rows if r["force_error_relative"] is not None]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].hist(point, bins=30)
    axes[0].set_xlabel("point error [cm]")
    axes[1].hist(force, bins=30)
    axes[1].set_xlabel("force error [% of |f|]")
    for ax in axes:
        ax.set_ylabel("cases")
    fig.suptitle(f"Isolation over {len(rows)} random contacts (paper noise; isolated on the true body)")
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
