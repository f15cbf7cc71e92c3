"""What a run writes: the time series, the error metrics, the force plot."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np

from diagrams.build import SimulationResult
from diagrams.plots import plot_force_estimates

COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")
SETTLING_TIME_CONSTANTS = 5.0


def estimate_time_constant(result: SimulationResult, estimate_name: str) -> float:
    """Slowest time constant (s) of the residuals an estimate uses."""
    s = result.scenario
    estimate = next(e for e in s.estimates if e.name == estimate_name)
    gains = next(o.gains for o in s.observers if o.name == estimate.observer)
    used = [gains.moment, gains.joints] + ([gains.force] if estimate.residuals == "all" else [])
    return 1.0 / min(used)


def contact_windows(result: SimulationResult, tau: float):
    """Boolean masks on ``result.t``: settled contact, and outside any contact.

    Settled contact: ``start + 5 tau <= t < end`` for some contact.
    Outside contact: not in ``[start, end + 5 tau)`` for any contact, so the
    decay after a contact does not count as a false reading.
    """
    t = result.t
    settled = np.zeros(len(t), bool)
    busy = np.zeros(len(t), bool)
    for c in result.scenario.contacts:
        settled |= (t >= c.start + SETTLING_TIME_CONSTANTS * tau) & (t < c.end)
        busy |= (t >= c.start) & (t < c.end + SETTLING_TIME_CONSTANTS * tau)
    return settled, ~busy


def true_wrench_in_frame(result: SimulationResult, frame: str = "end_effector") -> np.ndarray:
    """The logged true wrench (``true_wrench``, in W) expressed in ``frame``, per log sample.

    ``frame``: ``world``, ``base`` (B) or ``end_effector`` (the model's ee
    frame), at the true logged state: what an estimate's ``<name>_in_<frame>``
    signal is compared with. The moment keeps its reference point.
    """
    from diagrams.contact_forces import _analysis_plant

    wrench = result["true_wrench"]
    if frame == "world":
        return wrench.copy()
    plant, robot = _analysis_plant(result.scenario.model)
    target = robot.ee_frame if frame == "end_effector" else robot.base.body_frame()
    context = plant.CreateDefaultContext()
    out = np.empty_like(wrench)
    for k, state in enumerate(result["robot_state"]):
        plant.SetPositionsAndVelocities(context, robot.instance, state)
        R = plant.CalcRelativeTransform(context, plant.world_frame(), target).rotation().matrix()
        out[k] = np.concatenate([R.T @ wrench[k, :3], R.T @ wrench[k, 3:]])
    return out


def compute_metrics(result: SimulationResult) -> dict:
    """Per estimate: error statistics during settled contact, peak outside contact.

    Errors are estimate minus the true wrench at the contact point, in the
    world frame (``true_wrench``). ``rms``/``max_abs`` per component;
    ``force_rms_norm`` is the RMS of the force error norm. Outside contact
    the true wrench is zero, so the peaks there are peak error norms.
    ``comparison``: the ratio of the base-joints to the centroid-joints
    force RMS for each residual set.
    """
    true = result["true_wrench"]
    metrics = {"duration": result.scenario.duration, "wall_time_s": result.wall_time, "estimates": {}}
    for e in result.scenario.estimates:
        tau = estimate_time_constant(result, e.name)
        settled, outside = contact_windows(result, tau)
        error = result[e.name] - true
        entry = {"observer": e.observer, "residuals": e.residuals, "settling_time_s": SETTLING_TIME_CONSTANTS * tau,
                 "samples_in_contact": int(settled.sum()), "samples_outside_contact": int(outside.sum())}
        if settled.any():
            entry["rms"] = dict(zip(COMPONENTS, np.sqrt(np.mean(error[settled] ** 2, axis=0)).tolist()))
            entry["max_abs"] = dict(zip(COMPONENTS, np.abs(error[settled]).max(axis=0).tolist()))
            entry["force_rms_norm"] = float(np.sqrt(np.mean(np.sum(error[settled, :3] ** 2, axis=1))))
            true_rms = float(np.sqrt(np.mean(np.sum(true[settled, :3] ** 2, axis=1))))
            entry["force_rms_relative"] = entry["force_rms_norm"] / true_rms if true_rms > 0 else None
            entry["force_mean_error"] = np.mean(error[settled, :3], axis=0).tolist()
        if outside.any():
            entry["peak_force_outside_contact"] = float(np.linalg.norm(result[e.name][outside, :3], axis=1).max())
            entry["peak_moment_outside_contact"] = float(np.linalg.norm(result[e.name][outside, 3:], axis=1).max())
        metrics["estimates"][e.name] = entry
    metrics["comparison"] = compare_observers(result.scenario, metrics["estimates"])
    metrics["residual_sets"] = compare_residual_sets(result.scenario, metrics["estimates"])
    if result.scenario.model_error is not None:
        metrics["model_error"] = dataclasses.asdict(result.scenario.model_error)
    if result.scenario.detector is not None:
        metrics["detection"] = detection_metrics(result)
    if result.scenario.isolator is not None:
        metrics["isolation"] = isolation_metrics(result)
    return metrics


def _detector_time_constant(scenario) -> float:
    gains = next(o.gains for o in scenario.observers if o.name == scenario.detector.observer)
    return 1.0 / min(gains.force, gains.moment, gains.joints)


def detection_metrics(result: SimulationResult) -> dict:
    """Detection time and delay per contact; rises of the flag outside every contact.

    A rise counts for a contact in ``[start, end)``; outside
    ``[start, end + 5 tau)`` of every contact it is a false alarm. Per
    detected contact also: ``released_at`` (the flag's next fall, None if it
    stays up to the end of the run; the logged flag lags the detector's
    decision by one log period) and ``fired_channels`` (the residual
    channels above their thresholds while that detection's flag was up).
    """
    s, t = result.scenario, result.t
    flag = result["detector_contact"][:, 0]
    rise_index = np.flatnonzero(np.diff(flag) > 0.5) + 1
    fall_index = np.flatnonzero(np.diff(flag) < -0.5) + 1
    rises = t[rise_index]
    tau = _detector_time_constant(s)
    contacts = []
    for c in s.contacts:
        hits = np.flatnonzero((rises >= c.start) & (rises < c.end))
        entry = {"start": c.start, "end": c.end, "detected_at": None, "delay_s": None,
                 "released_at": None, "fired_channels": None}
        if len(hits):
            i = rise_index[hits[0]]
            falls = fall_index[fall_index > i]
            last = falls[0] - 1 if len(falls) else len(t) - 1
            entry.update(detected_at=float(t[i]), delay_s=float(t[i] - c.start),
                         released_at=float(t[falls[0]]) if len(falls) else None,
                         fired_channels=np.flatnonzero(result["detector_fired_channels"][last] > 0.5).tolist())
        contacts.append(entry)
    false = [float(x) for x in rises
             if not any(c.start <= x < c.end + SETTLING_TIME_CONSTANTS * tau for c in s.contacts)]
    return {"observer": s.detector.observer, "contacts": contacts, "false_alarms": len(false),
            "false_alarm_times": false}


def isolation_metrics(result: SimulationResult) -> dict:
    """Per contact: the isolator's last answer before the contact ends, and its errors.

    Point error: in the link frame when the link is right, else between
    world points. Force error: norm of the world-frame force error.
    """
    from diagrams.contact_forces import true_point_in_world
    from diagrams.robot import robot_summary
    from observers.contact_isolation import STATUS

    s, t = result.scenario, result.t
    names = {v: k for k, v in STATUS.items()}
    link_names = robot_summary(s.model).body_names[1:]
    status = result["isolator_status"][:, 0]
    out = []
    for c in s.contacts:
        during = np.flatnonzero((t >= c.start) & (t < c.end) & (status > 0))
        entry = {"start": c.start, "true_link": c.body}
        if len(during) == 0:
            out.append(entry | {"status": "not_run"})
            continue
        i = during[-1]
        entry["status"] = names[int(status[i])]
        found = int(result["isolator_link"][i, 0])
        entry["link"] = link_names[found] if found >= 0 else None
        entry["correct_link"] = entry["link"] == c.body
        errors = []
        for k in during[status[during] == STATUS["isolated"]]:
            if link_names[int(result["isolator_link"][k, 0])] == c.body:
                errors.append(float(np.linalg.norm(result["isolator_point_in_link"][k] - c.point)))
            else:
                truth = true_point_in_world(s.model, result["robot_state"][k], c.body, c.point)
                errors.append(float(np.linalg.norm(result["isolator_point_in_world"][k] - truth)))
        if entry["status"] == "isolated":
            entry["point_error_m"] = errors[-1]
            force_error = np.linalg.norm(result["isolator_force_in_world"][i] - c.force)
            entry["force_error_N"] = float(force_error)
            entry["force_error_relative"] = float(force_error / np.linalg.norm(c.force))
        if errors:
            entry["max_point_error_m"] = max(errors)
        entry["isolated_fraction"] = float(np.mean(status[during] == STATUS["isolated"]))
        out.append(entry)
    return {"method": s.isolator.method, "contacts": out}


def compare_observers(scenario, estimates: dict) -> dict:
    """Base-joints over centroid-joints force RMS, per residual set, when both exist.

    Pairs the first estimate of each observer kind that uses the same
    residual set, body and point.
    """
    kinds = {o.name: o.kind for o in scenario.observers}
    comparison = {}
    for residuals in ("all", "decoupled"):
        pick = {}
        for e in scenario.estimates:
            if e.residuals == residuals and "force_rms_norm" in estimates[e.name]:
                pick.setdefault(kinds[e.observer], e)
        if {"base_joints", "centroid_joints"} <= pick.keys():
            bj, cj = pick["base_joints"], pick["centroid_joints"]
            if bj.body == cj.body and list(bj.point) == list(cj.point):
                comparison[residuals] = {
                    "base_joints": bj.name, "centroid_joints": cj.name,
                    "force_rms_ratio": estimates[bj.name]["force_rms_norm"] / estimates[cj.name]["force_rms_norm"]}
    return comparison


def compare_residual_sets(scenario, estimates: dict) -> dict:
    """Per observer: relative force RMS error with ``all`` and ``decoupled`` residuals.

    Pairs the first estimate of each residual set of an observer at the same
    body and point; ``decoupled_over_all`` is the ratio (paper Sect. 7.1:
    model errors in the joint torques hurt the decoupled estimate more).
    """
    out = {}
    for o in scenario.observers:
        pick = {}
        for e in scenario.estimates:
            if e.observer == o.name and estimates[e.name].get("force_rms_relative") is not None:
                pick.setdefault(e.residuals, e)
        if {"all", "decoupled"} <= pick.keys():
            a, d = pick["all"], pick["decoupled"]
            if a.body == d.body and list(a.point) == list(d.point):
                ra, rd = estimates[a.name]["force_rms_relative"], estimates[d.name]["force_rms_relative"]
                out[o.name] = {"all": a.name, "decoupled": d.name, "all_force_rms_relative": ra,
                               "decoupled_force_rms_relative": rd, "decoupled_over_all": rd / ra}
    return out


def write_timeseries(result: SimulationResult, path: Path) -> None:
    """CSV: ``t``, ``true_*``, ``<estimate>_*`` (world frame), ``<observer>_r<i>``."""
    s = result.scenario
    header = ["t"] + [f"true_{c}" for c in COMPONENTS]
    columns = [result.t[:, None], result["true_wrench"]]
    for e in s.estimates:
        header += [f"{e.name}_{c}" for c in COMPONENTS]
        columns.append(result[e.name])
    for o in s.observers:
        r = result[f"{o.name}_residuals"]
        header += [f"{o.name}_r{i}" for i in range(r.shape[1])]
        columns.append(r)
    data = np.hstack(columns)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows([[repr(float(v)) for v in row] for row in data])


def plot_forces(result: SimulationResult, path: Path) -> None:
    """``plot_force_estimates`` of every estimate, saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plot_force_estimates(result)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(result: SimulationResult, directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    write_timeseries(result, directory / "timeseries.csv")
    (directory / "metrics.json").write_text(json.dumps(compute_metrics(result), indent=2) + "\n")
    plot_forces(result, directory / "forces.png")
    return [directory / name for name in ("timeseries.csv", "metrics.json", "forces.png")]
