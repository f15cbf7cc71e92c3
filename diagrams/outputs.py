"""What a run writes: the time series, the error metrics, the force plot."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from diagrams.build import SimulationResult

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
        if outside.any():
            entry["peak_force_outside_contact"] = float(np.linalg.norm(result[e.name][outside, :3], axis=1).max())
            entry["peak_moment_outside_contact"] = float(np.linalg.norm(result[e.name][outside, 3:], axis=1).max())
        metrics["estimates"][e.name] = entry
    metrics["comparison"] = compare_observers(result.scenario, metrics["estimates"])
    return metrics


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


def plot_force_estimates(result: SimulationResult, estimates=None, components=(0, 1, 2), title=None):
    """Figure: true force and the named estimates, one panel per world-frame component.

    Contact windows are shaded. Returns the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    names = [e.name for e in result.scenario.estimates] if estimates is None else list(estimates)
    residuals = {e.name: e.residuals for e in result.scenario.estimates}
    fig, axes = plt.subplots(len(components), 1, sharex=True, figsize=(8, 2.3 * len(components) + 0.6),
                             squeeze=False)
    for ax, k in zip(axes[:, 0], components):
        for c in result.scenario.contacts:
            ax.axvspan(c.start, c.end, color="0.92", lw=0)
        ax.plot(result.t, result["true_wrench"][:, k], "k", lw=2, label="true")
        for name in names:
            ax.plot(result.t, result[name][:, k], lw=1, label=f"{name} ({residuals[name]})")
        ax.set_ylabel(f"$f_{'xyz'[k]}$ [N]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left", fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title or "Contact force in the world frame: true vs estimates")
    fig.tight_layout()
    return fig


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
