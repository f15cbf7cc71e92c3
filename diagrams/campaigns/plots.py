"""The figures of a campaign, for ``orbital-contact report`` and the notebooks.

Each function takes the tables of ``diagrams.campaigns.report`` and returns
matplotlib figures; colours follow ``diagrams.views.plots`` (per observer kind and
residual set).
"""

from __future__ import annotations

import re

import numpy as np

from diagrams.views.plots import OBSERVER_COLORS, estimate_color

_ESTIMATE_METRIC = re.compile(r"estimates\.([^.]+)\.(.+)")


def _metric_style(metric: str, scenario, k: int):
    """Label and colour of a metric line: an estimate's metric gets its estimate's colour."""
    m = _ESTIMATE_METRIC.fullmatch(metric)
    if m and any(e.name == m.group(1) for e in scenario.estimates):
        return m.group(1), estimate_color(scenario, m.group(1))
    return metric, f"C{k}"


def _finish(fig, ax, plot, legend_size: int):
    """Labels, log scales, grid, legend and title of a ``versus`` or ``scatter`` figure."""
    ax.set_xlabel(plot.x)
    ax.set_ylabel(plot.title or ", ".join(plot.y))
    if plot.log_x:
        ax.set_xscale("log")
    if plot.log_y:
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=legend_size)
    ax.set_title(plot.title or plot.name, fontsize=10)
    fig.tight_layout()
    return fig


def plot_versus(plot, summary: list[dict], scenario):
    """Mean (markers, line) and standard deviation (band) of each metric of
    ``plot.y`` against the parameter ``plot.x``; one line per metric and
    value of ``plot.group``."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    groups = sorted({r.get(plot.group) for r in summary}, key=str) if plot.group else [None]
    k = 0
    for metric in plot.y:
        for g in groups:
            rows = sorted((r for r in summary if (not plot.group or r.get(plot.group) == g)
                           and r.get(f"{metric} mean") is not None), key=lambda r: float(r[plot.x]))
            if not rows:
                continue
            x = np.array([float(r[plot.x]) for r in rows])
            mean = np.array([r[f"{metric} mean"] for r in rows])
            std = np.array([r[f"{metric} std"] for r in rows])
            label, color = _metric_style(metric, scenario, k)
            if plot.group:
                label = f"{label} ({g})"
                color = OBSERVER_COLORS.get(g, f"C{k}") if len(plot.y) == 1 else color
            ax.plot(x, mean, "o-", color=color, label=label, ms=4)
            low = np.maximum(mean - std, mean * 0.05) if plot.log_y else mean - std
            ax.fill_between(x, low, mean + std, color=color, alpha=0.15, lw=0)
            k += 1
    return _finish(fig, ax, plot, legend_size=8)


def plot_scatter(plot, summary: list[dict], scenario):
    """Each metric of ``plot.y`` against the metric ``plot.x``: one point per grid point
    (mean, standard deviation as bars), colour per metric, marker per value of
    ``plot.group``; ``plot.x_span`` shaded."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.4))
    if plot.x_span:
        ax.axvspan(*plot.x_span, color="0.85", zorder=0, label=plot.x_span_label or None)
    groups = sorted({r.get(plot.group) for r in summary}, key=str) if plot.group else [None]
    markers = "os^Dv<>"
    for k, metric in enumerate(plot.y):
        label, color = _metric_style(metric, scenario, k)
        for i, g in enumerate(groups):
            rows = sorted((r for r in summary if (not plot.group or r.get(plot.group) == g)
                           and r.get(f"{plot.x} mean") is not None and r.get(f"{metric} mean") is not None),
                          key=lambda r: r[f"{plot.x} mean"])
            if not rows:
                continue
            x = np.array([r[f"{plot.x} mean"] for r in rows])
            y = np.array([r[f"{metric} mean"] for r in rows])
            ax.errorbar(x, y, xerr=[r[f"{plot.x} std"] for r in rows], yerr=[r[f"{metric} std"] for r in rows],
                        fmt=markers[i % len(markers)], color=color, ms=5, lw=0.8, capsize=2,
                        mfc=color if i == 0 else "none",
                        label=label if g is None else f"{label} ({plot.group} {g})")
    return _finish(fig, ax, plot, legend_size=7)


def plot_cases(plot, rows: list[dict], scenario):
    """Each metric of ``plot.y`` against the metric ``plot.x``, one point per finished case."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.4))
    if plot.x_span:
        ax.axvspan(*plot.x_span, color="0.85", zorder=0, label=plot.x_span_label or None)
    for k, metric in enumerate(plot.y):
        label, color = _metric_style(metric, scenario, k)
        points = [(r["metrics"][plot.x], r["metrics"][metric]) for r in rows if r["status"] == "ok"
                  and isinstance(r["metrics"].get(plot.x), (int, float))
                  and isinstance(r["metrics"].get(metric), (int, float))]
        if points:
            x, y = np.array(points, float).T
            ax.plot(x, y, "o", color=color, ms=4, alpha=0.8, label=f"{label} ({len(points)} cases)")
    return _finish(fig, ax, plot, legend_size=7)


def plot_roc(plot, rates: list[dict]):
    """Left: detection rate against false-alarm rate, one curve per group,
    each point labelled with its threshold. Right: both rates against the
    threshold."""
    import matplotlib.pyplot as plt

    fig, (roc, vs) = plt.subplots(1, 2, figsize=(10, 4))
    key = plot.group or "group"
    for k, g in enumerate(sorted({r[key] for r in rates}, key=str)):
        rows = sorted((r for r in rates if r[key] == g), key=lambda r: float(r[plot.x]))
        color = OBSERVER_COLORS.get(g, f"C{k}")
        fa = [r["false_alarm_rate"] for r in rows]
        det = [r["detection_rate"] for r in rows]
        x = [float(r[plot.x]) for r in rows]
        roc.plot(fa, det, "o-", color=color, label=str(g))
        labels: dict = {}  # thresholds that land on the same point share one label
        for xi, f, d in zip(x, fa, det):
            labels.setdefault((f, d), []).append(f"{xi:g}")
        for (f, d), names in labels.items():
            roc.annotate(",".join(names), (f, d), textcoords="offset points", xytext=(4, -10), fontsize=7,
                         color=color)
        vs.plot(x, det, "o-", color=color, label=f"{g}: detected")
        vs.plot(x, fa, "s--", color=color, label=f"{g}: false alarm")
    roc.set_xlabel("false-alarm rate (runs with a false alarm)")
    roc.set_ylabel("detection rate")
    roc.set_xlim(-0.05, 1.05)
    roc.set_ylim(-0.05, 1.05)
    roc.legend(fontsize=8, title="observer (labels: threshold)")
    vs.set_xlabel(plot.x)
    vs.set_ylabel("rate")
    vs.set_xscale("log")
    thresholds = sorted({float(r[plot.x]) for r in rates})
    vs.set_xticks(thresholds, [f"{x:g}" for x in thresholds])  # the grid values, not powers of ten
    vs.minorticks_off()
    vs.set_ylim(-0.05, 1.05)
    vs.legend(fontsize=7)
    for ax in (roc, vs):
        ax.grid(True, alpha=0.3)
    fig.suptitle(plot.title or plot.name, fontsize=10)
    fig.tight_layout()
    return fig


def plot_isolation(rows: list[dict]):
    """The isolation study's two figures (histograms, scatter) for rows of ``isolation_rows``."""
    from diagrams.campaigns.isolation_scores import isolation_histograms
    from diagrams.views.plots import plot_isolation_scatter

    return isolation_histograms(rows), plot_isolation_scatter(rows)
