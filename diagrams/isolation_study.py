"""Isolation accuracy over random contacts: ``orbital-contact isolation-study``.

Each case: a random link among 2-7, a random point on its collision
surface (cylinder side between 10% and 90% of its length, or anywhere on
a sphere), a force of 5-20 N whose direction is within 60 degrees of the
inward normal (so it pushes into the surface), a configuration within
N(0, 5 deg) of ``q0`` per joint, the paper's sensor noise, Kalman-filter
velocity and MEKF attitude, the centroid-joints observer at 20 1/s, the
default detector and the ``decoupled`` isolator. Cases run on a process
pool (every core by default); only scenario data and result rows cross
between processes.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from diagrams.scenario import (
    ContactConfig,
    DetectorConfig,
    EstimateConfig,
    IsolatorConfig,
    ObserverConfig,
    Scenario,
)
from observers import ObserverGains

Q0_DEG = [0.0, 40.0, 0.0, 110.0, 0.0, 45.0, 0.0]
LINKS = ["link2", "link3", "link4", "link5", "link6", "link7"]
CONTACT_START, CONTACT_END, DURATION = 2.0, 2.8, 3.0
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


@functools.lru_cache(maxsize=1)
def _paper_plant():
    from diagrams.robot import make_orbital_plant

    return make_orbital_plant("paper_robot")


def link_rotation_in_world(link_name: str, q_deg) -> np.ndarray:
    """``R_WL`` of a link of the paper robot with the base at the identity pose."""
    plant, robot = _paper_plant()
    context = plant.CreateDefaultContext()
    for joint, angle in zip(robot.joints, np.radians(q_deg)):
        joint.set_angle(context, angle)
    return plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(link_name)).rotation().matrix()


def random_scenario(case: int, seed: int) -> Scenario:
    """The scenario of case ``case`` of a study seeded with ``seed``."""
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from models import add_robot

    rng = np.random.default_rng([seed, case])
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    robot = add_robot(plant)
    plant.Finalize()
    link_name = LINKS[rng.integers(len(LINKS))]
    point_L, direction_L = surface_contact(rng, plant, scene_graph, plant.GetBodyByName(link_name, robot.instance))
    q_deg = np.array(Q0_DEG) + rng.normal(scale=5.0, size=len(Q0_DEG))
    force_W = rng.uniform(5.0, 20.0) * (link_rotation_in_world(link_name, q_deg) @ direction_L)
    gains = ObserverGains(20.0, 20.0, 20.0)
    return Scenario(
        duration=DURATION, random_seed=int(seed * 100_003 + case), sample_rate=200.0, sensors="paper",
        base_velocity="kalman", attitude="mekf", initial_joint_positions_deg=q_deg.tolist(),
        contacts=[ContactConfig(link_name, point_L.tolist(), force_W.tolist(), [0, 0, 0], CONTACT_START, CONTACT_END)],
        observers=[ObserverConfig("centroid_joints", "centroid_joints", gains)],
        estimates=[EstimateConfig("true_point", "centroid_joints", "decoupled", True, link_name, point_L.tolist())],
        detector=DetectorConfig(observer="centroid_joints", calibration_start=0.5, calibration_end=1.8),
        isolator=IsolatorConfig(method="decoupled"))


def run_case(args) -> dict:
    """Simulate one case and return its row (runs in a worker process)."""
    case, seed = args
    from diagrams.build import simulate
    from diagrams.outputs import compute_metrics

    scenario = random_scenario(case, seed)
    metrics = compute_metrics(simulate(scenario))
    iso = metrics["isolation"]["contacts"][0]
    det = metrics["detection"]["contacts"][0]
    return {"case": case, "seed": scenario.random_seed, "true_link": iso["true_link"],
            "found_link": iso.get("link"), "status": iso["status"], "point_error_m": iso.get("point_error_m"),
            "force_error_N": iso.get("force_error_N"), "force_error_relative": iso.get("force_error_relative"),
            "detection_delay_s": det["delay_s"]}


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


class Progress:
    """One status line on stderr: cases done, rate, time left."""

    def __init__(self, total: int, stream=sys.stderr):
        self.total, self.done, self.start, self.stream = total, 0, time.perf_counter(), stream

    def step(self) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        self.stream.write(f"\r{self.done}/{self.total} cases, {60 * rate:.1f}/min, {left:.0f} s left   ")
        if self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_study(cases: int, seed: int, out: Path, workers: int | None = None, progress: bool = True) -> dict:
    workers = workers or os.cpu_count() or 1
    jobs = [(case, seed) for case in range(cases)]
    bar = Progress(cases) if progress else None
    rows = []
    start = time.perf_counter()
    if workers == 1:
        for job in jobs:
            rows.append(run_case(job))
            bar and bar.step()
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            for row in pool.map(run_case, jobs):
                rows.append(row)
                bar and bar.step()
    summary = summarize(rows) | {"seed": seed, "workers": workers, "wall_time_s": time.perf_counter() - start}
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "cases.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_histograms(rows, out / "histogram.png")
    return summary
