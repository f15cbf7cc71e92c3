"""What ``estimate`` writes: the same files as ``run`` (``diagrams.views.outputs``), from a log.

With the run's truth (``diagrams.logs.truth``) the time series, metrics and plot are ``run``'s
own (``write_outputs``), plus the log's health under ``metrics["log"]``. Without it nothing
is compared with a truth there is not: the time series has no ``true_*`` columns, the metrics
are what the outputs alone say (``metrics_without_truth``), the plot shows the estimates.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from diagrams.views.outputs import OUTPUT_FILES, compute_metrics, write_outputs, write_timeseries


def metrics_without_truth(result) -> dict:
    """Per estimate its condition and validity and its peak force (N); per detection its times
    and fired channels; the isolator's listed contacts; the filters' validity."""
    s = result.scenario
    out = {"duration": s.duration, "wall_time_s": result.wall_time, "estimates": {}}
    for e in s.estimates:
        force = np.linalg.norm(result[e.name][:, :3], axis=1)
        out["estimates"][e.name] = {
            "observer": e.observer, "residuals": e.residuals,
            "max_condition_number": float(result[f"{e.name}_condition_number"].max()),
            "samples_not_valid": int((result[f"{e.name}_valid"] == 0).sum()),
            "peak_force_n": float(force.max()), "peak_force_at_s": float(result.t[int(force.argmax())])}
    if s.detector is not None:
        from diagrams.views.summary import detection_episodes

        flag = result["detector_contact"][:, 0]
        out["detection"] = {"observer": s.detector.observer, "detections": [
            {"detected_at": float(result.t[rise]),
             "released_at": float(result.t[final - 1]) if flag[final] < 0.5 else None,
             "fired_channels": np.flatnonzero(result["detector_fired_channels"][max(final - 1, rise)] > 0.5).tolist()}
            for rise, final in detection_episodes(result.t, flag)]}
    if s.isolator is not None:
        from diagrams.views.summary import listed_contacts

        out["isolation"] = {"listed_contacts": listed_contacts(result)}
    for name in ("mekf_valid", "kalman_valid"):
        if name in result.signals:
            out.setdefault("filters", {})[name.split("_")[0]] = {
                "samples_not_valid": int((result[name][:, 0] == 0).sum())}
    return out


def plot_estimates(result, path: Path) -> None:
    """The estimates' force components against time, the detections shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diagrams.views.plots import estimate_color

    s = result.scenario
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7.5))
    flag = result["detector_contact"][:, 0] if s.detector is not None else np.zeros(len(result.t))
    for k, ax in enumerate(axes):
        ax.fill_between(result.t, 0, 1, where=flag > 0.5, transform=ax.get_xaxis_transform(), color="0.92", lw=0)
        for e in s.estimates:
            ax.plot(result.t, result[e.name][:, k], lw=1, color=estimate_color(s, e.name), label=f"{e.name} ({e.residuals})")
        ax.set_ylabel(f"$f_{'xyz'[k]}$ [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8, ncol=2)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Contact force estimated from the log (no truth; detections shaded)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def log_metrics(result, health: dict, log_path, truth_path) -> dict:
    metrics = compute_metrics(result) if truth_path is not None else metrics_without_truth(result)
    metrics["log"] = {"path": str(log_path), "truth": None if truth_path is None else str(truth_path),
                      "channels": health,
                      "held_samples": {name: h["held"] for name, h in health.items() if h["held"]}}
    return metrics


def write_log_outputs(result, health: dict, directory: Path, log_path, truth_path) -> tuple[list, dict]:
    """The files of ``OUTPUT_FILES`` in ``directory`` and the metrics written."""
    directory.mkdir(parents=True, exist_ok=True)
    metrics = log_metrics(result, health, log_path, truth_path)
    if truth_path is not None:
        files = write_outputs(result, directory)
    else:
        write_timeseries(result, directory / "timeseries.csv")  # no true_* columns without truth
        plot_estimates(result, directory / "forces.png")
        files = [directory / name for name in OUTPUT_FILES]
    (directory / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return files, metrics
