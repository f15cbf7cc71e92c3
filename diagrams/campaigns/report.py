"""Summaries of a campaign's results store: ``orbital-contact report DIR``.

Writes, next to ``results.sqlite``:

- ``cases.csv``: one row per case (parameters, status, seed, wall time, metrics);
- ``errors.csv``: the cases that raised, with their errors (when there are any);
- ``summary.csv`` and ``summary.json``: per grid point (the values of the
  grid parameters), the number of cases, how many raised, and the mean,
  standard deviation, median, min and max of every numeric metric over the
  samples (booleans as rates); ``summary.json`` also holds, per plot, what
  it shows in numbers (``versus``: the ``x`` with the smallest mean of each
  metric; ``roc``: the rates per threshold; ``isolation``: the study summary;
  ``scatter``: its points);
- one PNG per plot of the campaign (``diagrams.campaigns.plots``).

The notebook ``notebooks/campaigns.ipynb`` calls the same functions.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from diagrams.campaigns.campaign import Campaign, LoadedCampaign, load_campaign
from diagrams.campaigns.store import ResultsStore

STATISTICS = ("mean", "std", "median", "min", "max")


def load_results(directory: str | Path) -> tuple[LoadedCampaign, list[dict]]:
    """The campaign last run into ``directory`` and its stored cases (``ResultsStore.cases``).

    Only the cases of that campaign count: a store also holds the cases of
    earlier versions of the file (another grid), which a rerun of them reuses.
    """
    with ResultsStore(directory, create=False) as store:
        meta, rows = store.meta(), store.cases()
    loaded = load_campaign(data=meta["campaign_text"], base_dir=meta["campaign_base_dir"])
    ids = {c.case_id for c in loaded.cases}
    return loaded, [r for r in rows if r["case_id"] in ids]


def _key(value) -> str:
    """A parameter value as a table cell (lists and mappings as JSON)."""
    return json.dumps(value, sort_keys=True) if isinstance(value, (list, dict)) else value


def grid_columns(campaign: Campaign) -> list[str]:
    return [p.column for p in campaign.parameters if p.is_grid]


def case_table(campaign: Campaign, rows: list[dict]) -> list[dict]:
    """One flat dict per case: index, id, status, seed, wall time, parameters, metrics."""
    table = []
    for r in rows:
        entry = {"case": r["case_index"], "case_id": r["case_id"], "status": r["status"], "seed": r["seed"],
                 "wall_time_s": r["wall_time_s"]}
        entry |= {k: _key(v) for k, v in r["parameters"].items()}
        entry |= {m: (r["metrics"] or {}).get(m) for m in campaign.metrics}
        table.append(entry)
    return table


def _numeric(values) -> np.ndarray | None:
    """The numbers among ``values`` (booleans as 0/1; None dropped), or None if there are others."""
    out = []
    for v in values:
        if v is None:
            continue
        if isinstance(v, bool):
            v = float(v)
        if not isinstance(v, (int, float)):
            return None
        out.append(float(v))
    return np.array(out)


def summary_table(campaign: Campaign, rows: list[dict]) -> list[dict]:
    """Per grid point, in case order: counts and statistics of every numeric metric."""
    columns = grid_columns(campaign)
    groups: dict = {}
    for r in rows:
        key = tuple(_key(r["parameters"][c]) for c in columns)
        groups.setdefault(key, []).append(r)
    table = []
    for key, members in groups.items():
        ok = [m for m in members if m["status"] == "ok"]
        entry = dict(zip(columns, key)) | {"cases": len(members), "errors": len(members) - len(ok)}
        for metric in campaign.metrics:
            values = _numeric(m["metrics"].get(metric) for m in ok)
            if values is None:
                continue
            entry[f"{metric} n"] = len(values)
            for stat, fn in zip(STATISTICS, (np.mean, np.std, np.median, np.min, np.max)):
                entry[f"{metric} {stat}"] = float(fn(values)) if len(values) else None
        table.append(entry)
    return table


def versus_best(plot, summary: list[dict]) -> dict:
    """For a ``versus`` plot: per metric (and group), the ``x`` with the smallest mean."""
    best = {}
    for metric in plot.y:
        groups = sorted({row.get(plot.group) for row in summary}) if plot.group else [None]
        for g in groups:
            rows = [r for r in summary if (not plot.group or r.get(plot.group) == g)
                    and r.get(f"{metric} mean") is not None]
            if not rows:
                continue
            top = min(rows, key=lambda r: r[f"{metric} mean"])
            name = metric if g is None else f"{metric} [{plot.group}={g}]"
            best[name] = {plot.x: top[plot.x], "mean": top[f"{metric} mean"], "std": top[f"{metric} std"],
                          "n": top[f"{metric} n"]}
    return best


def roc_table(plot, rows: list[dict]) -> list[dict]:
    """Per group and threshold: detection rate (``detected`` not null), false-alarm
    rate (fraction of cases with ``false_alarms`` > 0) and false alarms per case."""
    groups: dict = {}
    for r in rows:
        if r["status"] != "ok":
            continue
        key = (_key(r["parameters"][plot.group]) if plot.group else None, r["parameters"][plot.x])
        groups.setdefault(key, []).append(r["metrics"])
    out = []
    for (g, x), metrics in sorted(groups.items(), key=lambda kv: (str(kv[0][0]), kv[0][1])):
        alarms = np.array([m[plot.false_alarms] for m in metrics], float)
        out.append({plot.group or "group": g, plot.x: x, "cases": len(metrics),
                    "detection_rate": float(np.mean([m[plot.detected] is not None for m in metrics])),
                    "false_alarm_rate": float(np.mean(alarms > 0)),
                    "false_alarms_per_case": float(np.mean(alarms))})
    return out


def isolation_rows(rows: list[dict]) -> list[dict]:
    """Stored cases as the isolation study's rows (``diagrams.campaigns.isolation_scores.FIELDS``):
    one per true contact whose ``isolation.contacts[i]`` metrics the campaign keeps."""
    out = []
    for r in rows:
        if r["status"] != "ok":
            continue
        m = r["metrics"]
        count = 0
        while f"isolation.contacts[{count}].true_body" in m:
            count += 1
        for i in range(count):
            row = {"case": r["case_index"], "seed": r["seed"]}
            for field in ("true_body", "body", "status", "candidates", "margin", "noiseless_margin", "identifiable",
                          "point_error_m", "point_sigma_m", "force_error_relative", "own_force_error_relative",
                          "stability", "noiseless_point_sigma_m", "point_within_probability"):
                row[field] = m.get(f"isolation.contacts[{i}].{field}")
            row["candidates"] = row["candidates"] or []
            row["detection_delay_s"] = m.get(f"detection.contacts[{i}].delay_s")
            # the case's counts: None where the campaign or the code that ran it has none
            row |= {"contact": i, "count": count, "extra_isolated": m.get("isolation.extra_isolated"),
                    "count_reported": m.get("isolation.count_reported")}
            out.append(row)
    return out


def plot_numbers(loaded: LoadedCampaign, rows: list[dict], summary: list[dict]) -> dict:
    """What each plot of the campaign shows, in numbers (the ``plots`` entry of summary.json)."""
    from diagrams.campaigns.isolation_scores import summarize

    out = {}
    for i, plot in enumerate(loaded.campaign.plots):
        name = plot.name or f"plot{i}"
        if plot.kind == "versus":
            out[name] = {"best": versus_best(plot, summary)}
        elif plot.kind == "scatter":
            out[name] = {"points": [{k: v for k, v in r.items() if k in grid_columns(loaded.campaign)
                                     or any(k.startswith(f"{m} ") for m in [plot.x] + list(plot.y))}
                                    for r in summary]}
        elif plot.kind == "roc":
            out[name] = {"rates": roc_table(plot, rows)}
        elif plot.kind == "cases":
            out[name] = {"points": [{m: r["metrics"].get(m) for m in [plot.x] + list(plot.y)}
                                    for r in rows if r["status"] == "ok"]}
        elif plot.kind == "isolation":
            iso = isolation_rows(rows)
            out[name] = summarize(iso) if iso else {}
    return out


def figures(loaded: LoadedCampaign, rows: list[dict]) -> dict:
    """``{file stem: matplotlib figure}`` for every plot of the campaign."""
    from diagrams.campaigns import plots as campaign_plots

    summary = summary_table(loaded.campaign, rows)
    figs = {}
    for i, plot in enumerate(loaded.campaign.plots):
        name = plot.name or f"plot{i}"
        if plot.kind == "versus":
            figs[name] = campaign_plots.plot_versus(plot, summary, loaded.base)
        elif plot.kind == "scatter":
            figs[name] = campaign_plots.plot_scatter(plot, summary, loaded.base)
        elif plot.kind == "cases":
            figs[name] = campaign_plots.plot_cases(plot, rows, loaded.base)
        elif plot.kind == "roc":
            figs[name] = campaign_plots.plot_roc(plot, roc_table(plot, rows))
        elif plot.kind == "isolation":
            iso = isolation_rows(rows)
            if iso:
                figs[f"{name}_histogram"], figs[f"{name}_scatter"] = campaign_plots.plot_isolation(iso)
    return figs


def _write_csv(path: Path, table: list[dict]) -> None:
    fields = []
    for row in table:
        fields += [k for k in row if k not in fields]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(table)


def write_report(directory: str | Path) -> list[Path]:
    """Write the tables and plots of the campaign in ``directory``; return the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    loaded, rows = load_results(directory)
    campaign = loaded.campaign
    summary = summary_table(campaign, rows)
    cases = case_table(campaign, rows)
    errors = [{"case": r["case_index"], "case_id": r["case_id"], "parameters": json.dumps(r["parameters"]),
               "error": r["error"]} for r in rows if r["status"] != "ok"]
    numbers = {"campaign": campaign.name, "cases_in_campaign": len(loaded.cases), "cases_stored": len(rows),
               "cases_ok": sum(r["status"] == "ok" for r in rows), "cases_with_errors": len(errors),
               "total_wall_time_s": float(sum(r["wall_time_s"] or 0.0 for r in rows)),
               "code_versions": sorted({r["code_version"] for r in rows}),
               "plots": plot_numbers(loaded, rows, summary), "grid": summary}
    # Everything goes to a staging directory first, then moves in: an
    # interrupted report leaves no half-written file in DIR.
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=directory))
    try:
        _write_csv(staging / "cases.csv", cases)
        _write_csv(staging / "summary.csv", summary)
        if errors:
            _write_csv(staging / "errors.csv", errors)
        (staging / "summary.json").write_text(json.dumps(numbers, indent=2) + "\n")
        for name, fig in figures(loaded, rows).items():
            fig.savefig(staging / f"{name}.png", dpi=110)
            plt.close(fig)
        files = []
        for f in sorted(staging.iterdir()):
            os.replace(f, directory / f.name)
            files.append(directory / f.name)
    finally:
        for f in staging.iterdir():
            f.unlink()
        staging.rmdir()
    return files
