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

With ``--contacts 2`` or ``3`` each case has that many such contacts, each on
a body of its own: ``sequential`` (one arriving every 0.8 s while the earlier
ones go on) or ``simultaneous`` (all from 2.0 to 2.8 s); the campaigns are
``CAMPAIGNS``. ``--noise-scale`` multiplies every sensor noise standard
deviation (the scenario field ``sensor_noise_scale``).

With a ``SCENARIO`` (``orbital-contact isolation-study SCENARIO ...``) the study runs on that
scenario's robot and set-up instead (``own_robot_parameters``): its model (a shipped one or a
user's file with its mount), sensors, filters, observer, detector and isolator, and the timing
of its first ``--contacts`` contacts; the draws are the same kind on its bodies' exposed
surfaces, about its initial joint angles, with forces from half to twice each of those
contacts' magnitude (the shipped study's 5-20 N about 10 N).

Every contact is labelled by its noiseless margin (``diagrams.views.outputs.
noiseless_margin``): ``identifiable`` when every other body misses the
noiseless residuals by at least 3 noise standard deviations, else
``ambiguous_by_geometry``. ``diagrams.campaigns.isolation_scores.summarize`` scores
the final answer (the one a user acts on) over each group and per body, and
the cases of several contacts as wholes.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from diagrams.campaigns.campaign import CampaignError, load_campaign
from diagrams.campaigns.report import isolation_rows
from diagrams.campaigns.runner import run_campaign
from diagrams.campaigns.runner import run_case as run_campaign_case
from diagrams.campaigns.store import ResultsStore
from diagrams.campaigns.isolation_scores import FIELDS, isolation_histograms, summarize
from diagrams.config.loading import read_yaml
from diagrams.config.paths import parse_path

HERE = Path(__file__).resolve().parent
CAMPAIGN = HERE / "isolation_accuracy.yaml"
CONTACT_COUNTS = (1, 2, 3)
ARRIVALS = ("sequential", "simultaneous")
# (contacts, arrival) -> campaign file; one contact arrives the same either way
CAMPAIGNS = {(1, "sequential"): CAMPAIGN, (1, "simultaneous"): CAMPAIGN} | {
    (n, arrival): HERE / f"isolation_{word}_contacts_{arrival}.yaml"
    for n, word in ((2, "two"), (3, "three")) for arrival in ARRIVALS}


def campaign_file(contacts: int = 1, arrival: str = "sequential") -> Path:
    """The campaign file of a study of ``contacts`` contacts per case arriving ``arrival``."""
    if contacts not in CONTACT_COUNTS:
        raise ValueError(f"contacts: must be one of {', '.join(map(str, CONTACT_COUNTS))}; got {contacts!r}")
    if arrival not in ARRIVALS:
        raise ValueError(f"arrival: must be one of {', '.join(ARRIVALS)}; got {arrival!r}")
    return CAMPAIGNS[contacts, arrival]


def own_robot_parameters(scenario_path: Path, parameters: list, contacts: int) -> list:
    """The study's ``parameters`` (a shipped study campaign's) for the robot and set-up of the
    scenario at ``scenario_path``: joint angles about its initial ones, contacts on every one of
    its bodies that has an exposed surface, forces from half to twice the magnitude of its own
    contacts. Raises ``CampaignError`` naming what the scenario lacks."""
    import numpy as np

    from diagrams.campaigns.surface_contacts import study_locator
    from diagrams.config.loading import load_scenario
    from diagrams.config.resolve import robot_description

    s = load_scenario(scenario_path)
    missing = [name for name, block in (("detector", s.detector), ("isolator", s.isolator)) if block is None]
    if missing:
        raise CampaignError(f"SCENARIO: {scenario_path} has no {' and no '.join(missing)}: the study isolates "
                            f"its contacts (add e.g. 'detector: {{observer: NAME}}' and 'isolator: {{}}')")
    if len(s.contacts) < contacts:
        raise CampaignError(f"SCENARIO: {scenario_path} has {len(s.contacts)} contacts; --contacts {contacts} takes "
                            f"the timing and force magnitude of its first {contacts}")
    locator = study_locator(robot_description(s))
    bodies = [name for name, surface in zip(locator.body_names, locator.surfaces) if surface.shapes]
    out = []
    for p in parameters:
        p = json.loads(json.dumps(p))
        d = p.get("distribution", {})
        if p.get("path") == "initial_joint_positions_deg":
            d["mean"] = list(s.initial_joint_positions_deg)
        elif d.get("kind") == "surface_contact":
            index = parse_path(p["path"], p["path"], CampaignError)[1]  # contacts[i]
            magnitude = float(np.linalg.norm(s.contacts[index].force))
            if not magnitude > 0:
                raise CampaignError(f"SCENARIO: contacts[{index}].force is zero: the study draws forces from half "
                                    f"to twice its magnitude")
            d.update(links=bodies, force_low=0.5 * magnitude, force_high=2.0 * magnitude)
        out.append(p)
    return out


def study_campaign(cases: int, seed: int, contacts: int = 1, arrival: str = "sequential",
                   noise_scale: float = 1.0, scenario: Path | None = None):
    """The isolation campaign of ``contacts`` contacts arriving ``arrival`` with ``cases``
    samples, campaign seed ``seed`` and every sensor noise sigma times ``noise_scale``;
    with ``scenario``, on its robot and set-up (``own_robot_parameters``; its own contacts'
    timing is the arrival).

    Case ``k`` depends only on ``seed`` and ``k``, so a study with more cases
    extends a smaller one (and its results store). The noise scale is a grid
    parameter of one value (``sensor_noise_scale``): it draws nothing, so case ``k``
    has the same contacts at every scale; at 1 it is left out, and the cases are
    those of the campaign file as it is.
    """
    path = campaign_file(contacts, arrival)
    overrides = {"samples": cases, "seed": seed}
    _, raw = read_yaml(path, None, "campaign", CampaignError)
    parameters = list(raw["parameters"])
    if scenario is not None:
        overrides["scenario"] = str(Path(scenario).resolve())
        parameters = own_robot_parameters(Path(scenario), parameters, contacts)
    if noise_scale != 1.0:
        parameters.append({"name": "noise_scale", "path": "sensor_noise_scale", "values": [float(noise_scale)]})
    if parameters != raw["parameters"]:
        overrides["parameters"] = parameters
    return load_campaign(path, overrides=overrides)


def run_case_rows(case: int, seed: int, contacts: int = 1, arrival: str = "sequential",
                  noise_scale: float = 1.0) -> list[dict]:
    """Simulate case ``case`` of a study (``study_campaign``'s arguments) here; return its rows
    (``FIELDS``), one per contact."""
    c = study_campaign(case + 1, seed, contacts, arrival, noise_scale).cases[case]
    result = run_campaign_case(c.payload())
    if result["status"] != "ok":
        raise RuntimeError(f"isolation case {case}: {result['error']}")
    return isolation_rows([{"case_index": c.index, "seed": c.seed, "status": "ok", "metrics": result["metrics"]}])


def run_case(args) -> dict:
    """Simulate case ``case`` of a one-contact study seeded with ``seed`` here; return its row (``FIELDS``)."""
    case, seed = args
    return run_case_rows(case, seed)[0]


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
              keep_old_cases: bool = False, contacts: int = 1, arrival: str = "sequential",
              noise_scale: float = 1.0, scenario: Path | None = None) -> dict:
    """Run the isolation campaign (``study_campaign``) with ``cases`` samples into
    ``out/results.sqlite`` (a rerun resumes it), then write ``cases.csv`` (a row per
    contact), ``summary.json`` (``summarize``, and the study's arguments), ``histogram.png``
    and ``scatter.png``."""
    loaded = study_campaign(cases, seed, contacts, arrival, noise_scale, scenario)
    run = run_campaign(loaded, out, workers=workers, progress=progress, keep_old_cases=keep_old_cases)
    ids = {c.case_id for c in loaded.cases}
    with ResultsStore(out) as store:
        stored = [r for r in store.cases() if r["case_id"] in ids]
    rows = isolation_rows(stored)
    summary = (summarize(rows) if rows else {"cases": 0}) | {
        "seed": seed, "contacts": contacts, "arrival": arrival, "noise_scale": noise_scale,
        "scenario": str(scenario) if scenario is not None else None,
        "workers": workers or os.cpu_count() or 1, "wall_time_s": run.wall_time_s,
        "cases_that_raised": sum(r["status"] != "ok" for r in stored), "interrupted": run.interrupted}
    with open(out / "cases.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if rows:
        plot_histograms(rows, out / "histogram.png")
    return summary
