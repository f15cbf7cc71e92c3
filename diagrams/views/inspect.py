"""What a scenario's robot is, and which contacts it can observe, before a run:
``orbital-contact inspect SCENARIO``.

At the scenario's initial joint angles (the base at the identity pose):

- the robot: its bodies and masses, the joints in the observers' order
  (``q``), the free base and the end-effector frame;
- which isolation methods work on this robot, and on which rows: a contact's
  5 unknowns (force and surface point) need at least 6 rows, so an arm of
  fewer than 3 joints fits all 6+n rows, and the paper's ``decoupled``
  method (Sect. 5.2) is not available;
- per body and observer kind (the scenario's observers, or both kinds), the
  rank and condition of the isolation map of eq. 32: the fit's residual
  rows (moment and joints) from a wrench at the body origin. Rank 6 places a
  line of action; the isolator counts it deficient above
  ``isolator.max_condition`` (default 1000). A rank below 5 means a contact
  there cannot be located, only reported (``ambiguous``; marked ``no point``);
  so does a body without collision geometry (marked ``no surface``: its
  contacts come out ``ambiguous`` with it listed, never on another body);
- per estimate, the rank and condition of the map it inverts (eqs. 3,
  22-25), against its ``max_condition``: an estimate above it, or whose map
  has a rank below its unknowns, reports ``valid`` 0 during the run.
"""

from __future__ import annotations

import numpy as np

from diagrams.config.resolve import robot_description

from diagrams.config.scenario import IsolatorConfig, Scenario
from diagrams.systems.robot import shared_orbital_plant
from observers import FreeFloatingDynamics
from observers.contacts.isolation import METHODS, fit_rows
from observers.dynamics import COORDINATES, contact_map
from observers.momentum.wrench_estimator import estimate_map, rank_and_condition


def inspect_scenario(scenario: Scenario) -> dict:
    """The robot and its observability at ``scenario``'s initial configuration (see module doc)."""
    plant, scene_graph, robot = shared_orbital_plant(robot_description(scenario))
    dynamics = FreeFloatingDynamics(plant, robot)
    q = np.radians(scenario.initial_joint_positions_deg)
    kinds = sorted({o.kind for o in scenario.observers}) or list(COORDINATES)
    max_condition = (scenario.isolator or IsolatorConfig()).max_condition
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(robot.instance)]
    report = {
        "model": scenario.model,
        "base": robot.base.name(),
        "end_effector": {"frame": robot.ee_frame.name(), "body": robot.ee_frame.body().name()},
        "bodies": [{"name": b.name(), "mass_kg": float(b.default_mass())} for b in bodies],
        "joints": [{"index": k + 1, "name": j.name(), "child": j.child_body().name()}
                   for k, j in enumerate(robot.joints)],
        "notes": list(robot.notes),  # what loading a model file changed (models.description)
        "isolation_max_condition": max_condition,
        "isolation": [],
        "estimates": [],
        "surface_notes": [],  # what loading did to collision meshes for isolation (hulls, simplification)
    }
    report["isolation_rows"] = fit_rows(dynamics.n)  # as the isolator's
    report["isolation_methods"] = [m for m in METHODS if m != "decoupled" or report["isolation_rows"] == "decoupled"]
    first = 3 if report["isolation_rows"] == "decoupled" else 0
    surfaced = {}
    if scene_graph is not None:
        from observers.contacts.geometry import isolation_body, link_shapes

        links = [robot.base] + list(robot.links)
        for body in bodies:
            link = links[isolation_body(plant, body, links)[0]] if body not in links else body
            shapes = link_shapes(plant, scene_graph, link)
            surfaced[body.name()] = bool(shapes)
            report["surface_notes"] += [f"{s.body}: {s.mesh.note}" for s in shapes
                                        if s.mesh is not None and s.mesh.note and s.body == body.name()]
    for body in bodies:
        row = {"body": body.name(), "surface": surfaced.get(body.name(), True)}
        for kind in kinds:
            A = contact_map(dynamics, q, body, np.zeros(3), kind)[first:]
            rank, condition = rank_and_condition(A, max_condition)
            row[kind] = {"rank": rank, "condition": condition}
        report["isolation"].append(row)
    observer_kinds = {o.name: o.kind for o in scenario.observers}
    for e in scenario.estimates:
        A = estimate_map(dynamics, q, plant.GetBodyByName(e.body, robot.instance), e.point,
                         observer_kinds[e.observer], e.residuals, e.force_only)
        rank, condition = rank_and_condition(A, e.max_condition)
        report["estimates"].append({
            "name": e.name, "observer": e.observer, "residuals": e.residuals, "body": e.body,
            "unknowns": A.shape[1], "rank": rank, "condition": condition, "max_condition": e.max_condition,
            "valid": bool(rank == A.shape[1] and condition <= e.max_condition)})
    return report


def _condition(value: float) -> str:
    return "inf" if not np.isfinite(value) else f"{value:.3g}"


def format_report(report: dict) -> str:
    """The report as the command line prints it."""
    lines = [f"model {report['model']}: {len(report['bodies'])} bodies, {len(report['joints'])} revolute joints; "
             f"free base {report['base']!r}; end effector frame {report['end_effector']['frame']!r} "
             f"on {report['end_effector']['body']!r}",
             "bodies (mass kg): " + ", ".join(f"{b['name']} {b['mass_kg']:.4g}" for b in report["bodies"]),
             "joints in the observers' order (q): "
             + ", ".join(f"{j['index']} {j['name']} ({j['child']})" for j in report["joints"])]
    lines += [f"note: {note}" for note in report.get("notes", [])]
    lines += [f"note: {note}" for note in report.get("surface_notes", [])]
    width = max(12, *(len(row["body"]) + 1 for row in report["isolation"]))
    n = len(report["joints"])
    rows = report.get("isolation_rows", "decoupled")
    described = "moment and joint rows" if rows == "decoupled" else f"all {6 + n} rows (force, moment, joints)"
    methods = report.get("isolation_methods", list(METHODS))
    lines += ["", f"isolation: {', '.join(methods)} on the {3 + n if rows == 'decoupled' else 6 + n} {rows} rows"
              + ("" if "decoupled" in methods else f"; decoupled (Sect. 5.2) needs 3 joints or more: its {3 + n} "
                 f"rows do not exceed a contact's 5 unknowns"),
              f"isolation map (eq. 32: {described}, a wrench at the body origin), rank of 6 and "
              f"condition; deficient above {report['isolation_max_condition']:g}:"]
    kinds = [k for k in COORDINATES if k in report["isolation"][0]]
    lines.append(f"  {'body':<{width}}" + "".join(f"{k:>24}" for k in kinds))
    for row in report["isolation"]:
        cells = []
        for k in kinds:
            rank, condition = row[k]["rank"], row[k]["condition"]
            note = "" if rank >= 5 else "  no point"
            note = note if row.get("surface", True) else "  no surface"
            cells.append(f"{rank:>4} {_condition(condition):>10}{note:<10}")
        lines.append(f"  {row['body']:<{width}}" + "".join(f"{c:>24}" for c in cells))
    if report["estimates"]:
        lines += ["", "estimates (the map each inverts), rank of its unknowns and condition:"]
        name_width = max(len(e["name"]) for e in report["estimates"])
        for e in report["estimates"]:
            verdict = "ok" if e["valid"] else (
                f"NOT VALID: rank {e['rank']} below its {e['unknowns']} unknowns" if e["rank"] < e["unknowns"]
                else f"NOT VALID: above max_condition {e['max_condition']:g}")
            lines.append(f"  {e['name']:<{name_width}} {e['observer']}/{e['residuals']} at {e['body']}: rank {e['rank']} of "
                         f"{e['unknowns']}, condition {_condition(e['condition'])}  {verdict}")
    return "\n".join(lines)
