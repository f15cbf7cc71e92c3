"""How a set of isolation answers scores (the isolation study's statistics and histogram).

Rows are the study's (``FIELDS``: one per contact, the final answer a user
acts on). ``summarize`` scores them over ``all``, ``identifiable``,
``ambiguous_by_geometry`` (by each case's noiseless margin,
``diagrams.views.outputs.noiseless_margin``) and ``per_link``.
"""

from __future__ import annotations

import numpy as np

FIELDS = ["case", "seed", "true_body", "body", "status", "candidates", "margin", "noiseless_margin", "identifiable",
          "point_error_m", "point_sigma_m", "force_error_relative", "stability", "detection_delay_s"]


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
