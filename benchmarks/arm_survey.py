"""Every arm of example-robot-data on a bus: does it load, what did loading change,
which estimates does ``inspect`` call valid, and are those within 1 % in a noiseless run?

    .venv/bin/python benchmarks/arm_survey.py [--only NAME] [--timeout S] [--list] [--report]

1. Every URDF under example-robot-data's ``robots`` folder is parsed (XML only) for its arm
   chains: runs of revolute/continuous joints, not mimic and not named like a hand, finger,
   gripper, wheel or rotor joint, between branch points of the joint tree (a torso that carries
   two arms and a head ends a run) and prismatic/floating joints (a mobile base's torso lift).
   A run of 5 or more joints is an arm unless its joints are named like a leg's (hip, knee,
   ankle, leg, foot). Every file is listed with why it has no arm (fewer than 5 revolute joints
   in a chain, legs only, an empty file).
2. Per arm chain: a scenario in a temporary folder, the URDF's root link (the child of its
   ``world`` link) welded onto a 200 kg bus (its top face; if the arm is inside the bus at every
   angle pattern, as the hextilt's and the human's left arm, which hang below their root, the
   bottom face, then the x faces), every other movable joint welded (``robot.weld_joints``:
   fingers, mimic joints, legs, head, torso, wheels, the other arm), the end effector the
   chain's last link, initial angles 35 % / 62 % (alternating) of the way from lower to upper
   limit (continuous joints 25 / -40 deg alternating), or the next of ``PATTERNS`` until every
   chain link is 60 % exposed (not inside the bus or another link); 1.6 s, ``sample_rate: 0``
   (noiseless, continuous), one ``centroid_joints`` and one ``base_joints`` observer (gains 30);
   a constant force on the chain's middle link (child of joint ceil(n/2), else the nearest link
   with an exposed surface) from 0.2 to 0.8 s and on its last link from 1.0 to 1.6 s, each at an
   exposed point of the link's own collision surface (``ContactLocator`` surface grid) nearest
   its middle where a push along the inward normal enters the link, pushing along that normal
   (world = base frame at t = 0), of 2 % of the weight of the chain's moving subtree (at least
   0.1 N) but at most what bends a joint 1 deg statically under the default joint PD
   (``Kp = w^2 M*``: a light wrist is soft, and a bent arm is not the configuration inspect
   ranked); estimates at each contact point: cj all, cj decoupled (``force_only`` below 3
   joints), bj all.
3. ``inspect_scenario`` (notes, joints, valid estimates), then ``simulate``: per estimate, over
   its contact's settled window (start + 6/30 s to end), the largest relative force error
   against ``true_wrench_about``, and whether the run's ``_valid`` output agrees with inspect.
   Each arm runs in a child process (one at a time), killed after ``--timeout`` s.
4. ``benchmarks/results/arm_survey.md`` (the table) and ``arm_survey.json`` (everything).
   ``--only NAME`` runs the arms whose id contains NAME and updates their rows in the JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
GAIN = 30.0
TOLERANCE = 0.01
HAND = re.compile(r"finger|thumb|index|middle|ring|pinky|little|knuckle|jaw|gripper|hand|palm|wheel|caster|rotor|"
                  r"prop|_f\d|GRIPPER", re.I)
LEG = re.compile(r"hip|knee|ankle|leg|foot|thigh|calf|shin", re.I)


def robots_folder() -> Path:
    sys.path.insert(0, str(ROOT))
    from models.description import installed_packages

    folders = dict(installed_packages())
    return Path(folders["example-robot-data"]) / "robots"


# -- 1. arm chains from the XML joint tree ---------------------------------------------------

def _float(text, default):
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def survey_file(path: Path) -> dict:
    """Chains of ``path``: ``{"file", "arms": [...], "excluded": [...], "reason"}``."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        return {"arms": [], "excluded": [], "reason": f"not readable XML: {e}"}
    joints = root.findall("joint")
    links = [link.get("name") for link in root.findall("link")]
    if not links:
        return {"arms": [], "excluded": [], "reason": "no links (an empty xacro output)"}
    kids, parent_joint = {}, {}
    for j in joints:
        p, c = j.find("parent").get("link"), j.find("child").get("link")
        kids.setdefault(p, []).append((j, c))
        parent_joint[c] = j
    roots = [name for name in links if name not in parent_joint]
    mass = {link.get("name"): _float(link.find("inertial/mass").get("value") if link.find("inertial/mass") is not None
                                     else None, 0.0) for link in root.findall("link")}

    def armlike(j):
        return j.get("type") in ("revolute", "continuous") and j.find("mimic") is None and not HAND.search(j.get("name"))

    memo = {}

    def has_arm_joint(link):
        if link not in memo:
            memo[link] = any(armlike(j) or has_arm_joint(c) for j, c in kids.get(link, []))
        return memo[link]

    runs = []

    def walk(link, run):
        branches = [(j, c) for j, c in kids.get(link, []) if armlike(j) or has_arm_joint(c)]
        if len(branches) != 1 and run:
            runs.append(run)
        for j, c in branches:
            r = run if len(branches) == 1 else []
            if armlike(j):
                walk(c, r + [j])
            elif j.get("type") == "fixed":
                walk(c, r)
            else:  # prismatic, floating, a finger or mimic joint: the run ends, another may start
                if r:
                    runs.append(r)
                walk(c, [])

    for r in roots:
        walk(r, [])
    # the arm's root on the bus: the URDF root, or the child of its world link (the loader removes the weld)
    (top,) = roots if len(roots) == 1 else (roots[0],)
    arm_root = top
    if top == "world" and len(kids.get(top, [])) == 1:
        arm_root = kids[top][0][1]
    movable = [j for j in joints if j.get("type") not in ("fixed",)]
    arms, excluded = [], []
    for run in runs:
        names = [j.get("name") for j in run]
        if len(run) < 5:
            continue
        # links (the contacts' middle and last link, the end effector) in the chain's order from its
        # root; joints (and limits, angles) in the file's order: Drake's, so the observers'
        first, links = run[0].get("name"), [j.find("child").get("link") for j in run]
        chain = [j.get("name") for j in run]
        run = sorted(run, key=joints.index)
        names = [j.get("name") for j in run]
        entry = {"joints": names, "links": links, "chain": chain, "first": first}
        if sum(bool(LEG.search(n)) for n in names) >= len(names) / 2:
            excluded.append({**entry, "reason": "a leg (joints named hip/knee/ankle/leg)"})
            continue

        def subtree_mass(link):
            return mass.get(link, 0.0) + sum(subtree_mass(c) for _, c in kids.get(link, []))

        limits = []
        for j in run:
            limit = j.find("limit")
            lo = _float(limit.get("lower") if limit is not None else None, None)
            hi = _float(limit.get("upper") if limit is not None else None, None)
            limits.append(None if j.get("type") == "continuous" or lo is None or hi is None or hi <= lo else (lo, hi))
        welded = [j.get("name") for j in movable if j.get("name") not in names]
        entry.update(arm_root=arm_root, weld_joints=welded, limits=limits,
                     moving_mass=subtree_mass(run[0].find("child").get("link")))
        arms.append(entry)
    reason = ""
    if not arms:
        n = sum(1 for j in joints if j.get("type") in ("revolute", "continuous"))
        reason = ("legs only" if excluded else
                  f"no chain of 5 or more arm joints ({n} revolute/continuous joints; longest arm-like run "
                  f"{max((len(r) for r in runs), default=0)})")
    return {"arms": arms, "excluded": excluded, "reason": reason}


def arm_id(file: str, arm: dict, several: bool) -> str:
    stem = Path(file).stem
    return f"{stem}:{arm['first']}" if several else stem


def all_arms(robots: Path):
    files, arms = [], []
    for path in sorted(robots.rglob("*.urdf")):
        rel = str(path.relative_to(robots))
        found = survey_file(path)
        files.append({"file": rel, "arms": len(found["arms"]), "reason": found["reason"],
                      "excluded_chains": [{"joints": e["chain"], "reason": e["reason"]} for e in found["excluded"]]})
        for arm in found["arms"]:
            arms.append({"id": arm_id(rel, arm, len(found["arms"]) > 1), "file": rel, **arm})
    return files, arms


# -- 2. the scenario ------------------------------------------------------------------------

# (even, odd) joints: the fraction of the way from lower to upper limit, and a continuous joint's angle (deg)
PATTERNS = [((0.35, 0.62), (25.0, -40.0)), ((0.62, 0.35), (-40.0, 25.0)), ((0.4, 0.7), (30.0, 60.0)),
            ((0.7, 0.4), (60.0, 30.0)), ((0.3, 0.45), (-30.0, -60.0)), ((0.45, 0.3), (-60.0, -30.0)),
            ((0.55, 0.3), (10.0, -70.0)), ((0.3, 0.55), (-70.0, 10.0)), ((0.6, 0.6), (45.0, 45.0)),
            ((0.4, 0.4), (-45.0, -45.0))]


# where the arm's root sits on the bus: its top face, else (an arm inside the bus at every angle
# pattern, like the hextilt's, which hangs below its root) the bottom face, then the x faces
MOUNTS = [("top face", {"xyz": [0.0, 0.0, 0.5], "rpy_deg": [0.0, 0.0, 0.0]}),
          ("bottom face (the arm hanging from it)", {"xyz": [0.0, 0.0, -0.5], "rpy_deg": [0.0, 0.0, 0.0]}),
          ("+x face, root z along bus x", {"xyz": [0.5, 0.0, 0.0], "rpy_deg": [0.0, 90.0, 0.0]}),
          ("-x face, root z along bus -x", {"xyz": [-0.5, 0.0, 0.0], "rpy_deg": [0.0, -90.0, 0.0]})]


def initial_angles_deg(limits, pattern: int = 0) -> list:
    (even, odd), (c_even, c_odd) = PATTERNS[pattern]
    out = []
    for k, limit in enumerate(limits):
        if limit is None:
            out.append(c_even if k % 2 == 0 else c_odd)
        else:
            lo, hi = limit
            out.append(round(math.degrees(lo + (even if k % 2 == 0 else odd) * (hi - lo)), 3))
    return out


def _yaml(raw) -> str:
    return json.dumps(raw, indent=1)  # JSON is YAML


def scenario_data(arm: dict, contacts=(), estimates=()) -> dict:
    return {
        "model": f"package://example-robot-data/robots/{arm['file']}",
        "robot": {"mount": {"arm_root": arm["arm_root"], "mass": 200.0, "inertia_diagonal": [30.0, 30.0, 30.0],
                            "size": [1.0, 1.0, 1.0], **MOUNTS[arm.get("mount", 0)][1]},
                  "end_effector_frame": arm["links"][-1],
                  **({"weld_joints": arm["weld_joints"]} if arm["weld_joints"] else {})},
        "initial_joint_positions_deg": initial_angles_deg(arm["limits"], arm.get("pattern", 0)),
        "duration": 1.6,
        "sample_rate": 0.0,
        "observers": [{"name": "bj", "kind": "base_joints", "gains": {"force": GAIN, "moment": GAIN, "joints": GAIN}},
                      {"name": "cj", "kind": "centroid_joints", "gains": {"force": GAIN, "moment": GAIN, "joints": GAIN}}],
        "contacts": list(contacts),
        "estimates": list(estimates),
    }


def contact_point(locator, name: str, q):
    """An exposed point of link ``name``'s surface (its frame) where a push along the inward normal
    enters the link, on the link's own shapes if it can be (not a welded hand's), the nearest such point
    to the middle of the link's own surface grid; and the inward normal in the base frame.
    Raises LookupError when there is none."""
    import numpy as np

    from observers.contacts.geometry import entry_point

    i = locator.body_names.index(name)
    surface = locator.surfaces[i]
    if not surface.shapes:
        raise LookupError(f"link {name!r} has no collision surface")
    R = locator.dynamics.body_pose_in_base(q, locator.bodies[i]).rotation().matrix()
    exposed = np.flatnonzero(locator.exposed(i, surface.points, q))
    own = np.array([surface.shapes[k].body == name for k in surface.shape_of_point])
    middle = surface.points[own].mean(axis=0) if own.any() else surface.centre
    for subset in (exposed[own[exposed]], exposed[~own[exposed]]):
        for k in subset[np.argsort(np.linalg.norm(surface.points[subset] - middle, axis=1))]:
            p, n = surface.points[k], surface.normals[k]
            hit = entry_point(p, -n, surface.shapes)
            if hit is not None and np.linalg.norm(hit - p) < 1e-9:
                return p, -(R @ n)
    raise LookupError(f"link {name!r}: no exposed surface point where an inward push enters it "
                      f"({len(exposed)} exposed of {len(surface.points)})")


def deflection_per_newton(dynamics, q, body, point, u, frequency_hz: float = 1.5) -> float:
    """The largest joint deflection (rad) per N of a force along ``u`` (base frame) at ``point`` of
    ``body`` under the default joint PD, ``Kp = w^2 M*(q0)`` (``joint_pd_gains``): ``M*^-1 J*^T u / w^2``."""
    import numpy as np

    from observers.dynamics import centroidal_terms, contact_map

    n = dynamics.n
    tau = contact_map(dynamics, q, body, np.asarray(point, float), "centroid_joints")[6:6 + n, :3] @ u
    M_star = centroidal_terms(dynamics.mass_matrix(q)).M_star
    return float(np.abs(np.linalg.solve(M_star, tau)).max() / (2 * np.pi * frequency_hz) ** 2)


def run_arm(arm: dict) -> dict:
    """Steps 2 and 3 for one arm (in this process)."""
    import logging

    import numpy as np

    sys.path.insert(0, str(ROOT))
    logging.getLogger("drake").setLevel(logging.ERROR)
    from diagrams.config.loading import load_scenario
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant
    from diagrams.views.inspect import inspect_scenario
    from observers.contacts.isolation import ContactLocator

    out = {"id": arm["id"], "file": arm["file"], "chain": arm["chain"], "joint_order": arm["joints"],
           "arm_root": arm["arm_root"],
           "weld_joints": arm["weld_joints"], "initial_joint_positions_deg": initial_angles_deg(arm["limits"])}
    start = time.perf_counter()
    folder = Path(tempfile.mkdtemp(prefix="arm_survey_"))
    path = folder / "scenario.yaml"
    stage = "load"
    try:
        tried, best = [], []
        order = list(range(len(MOUNTS)))
        for attempt in range(len(MOUNTS) + 1):
            if attempt == len(MOUNTS):  # none was exposed enough: the best one again
                mount = max(range(len(MOUNTS)), key=lambda m: best[m])
            else:
                mount = order[attempt]
            arm = {**arm, "mount": mount}
            stage = "load"
            path.write_text(_yaml(scenario_data(arm)))
            s = load_scenario(path)
            plant, scene_graph, robot = shared_orbital_plant(robot_description(s))
            joints = [j.name() for j in robot.joints]
            if sorted(joints) != sorted(arm["joints"]):
                raise RuntimeError(f"the loaded joints {joints} are not the chain {arm['joints']}")
            if joints != arm["joints"]:  # the observers' order is the plant's: the angles follow it
                limits = dict(zip(arm["joints"], arm["limits"]))
                arm = {**arm, "joints": joints, "limits": [limits[j] for j in joints]}
            out["loads"] = True
            stage = "inspect"  # the notes, before the contacts are chosen (kept if no contact point is found)
            report = inspect_scenario(s)
            out["notes"], out["surface_notes"] = list(report["notes"]), list(report["surface_notes"])
            stage = "contacts"
            locator = ContactLocator(plant, scene_graph, robot, "centroid_joints")
            # the first angle pattern at which every chain link is at least 60 % exposed (not inside the bus
            # or another link), else the most exposed one
            scores = []
            for k in range(len(PATTERNS)):
                q = np.radians(initial_angles_deg(arm["limits"], k))
                fractions = [float(locator.exposed(i, locator.surfaces[i].points, q).mean())
                             for i in (locator.body_names.index(b) for b in arm["links"]) if locator.surfaces[i].shapes]
                scores.append(min(fractions, default=1.0))
                if scores[-1] >= 0.6:
                    break
            if attempt < len(MOUNTS):
                tried.append(f"{MOUNTS[mount][0]}: best exposed fraction {max(scores):.2f}")
                best.append(max(scores))
            if max(scores) >= 0.3 or attempt == len(MOUNTS):
                break
        out["mount"], out["mount_tries"] = MOUNTS[arm["mount"]][0], tried
        arm = {**arm, "pattern": int(np.argmax(scores))}
        out["angle_pattern"], out["exposed_fraction"] = arm["pattern"], max(scores)
        out["initial_joint_positions_deg"] = initial_angles_deg(arm["limits"], arm["pattern"])
        q = np.radians(out["initial_joint_positions_deg"])
        n = len(joints)
        nominal = max(0.1, 0.02 * 9.81 * arm["moving_mass"])
        contacts, estimates, taken = [], [], []
        mid = (n + 1) // 2 - 1  # the middle link, else the nearest one with a surface; the last link, else...
        middle_order = sorted(range(n - 1), key=lambda k: (abs(k - mid), k))
        for tag, candidates, (t0, t1) in (("middle", middle_order, (0.2, 0.8)), ("ee", range(n - 1, -1, -1), (1.0, 1.6))):
            misses = []
            for k in candidates:
                body = arm["links"][k]
                if body in taken:
                    continue
                try:
                    p, u = contact_point(locator, body, q)
                    break
                except LookupError as e:
                    misses.append(str(e))
            else:
                raise RuntimeError(f"no {tag} contact point: " + "; ".join(misses))
            taken.append(body)
            # at most 1 deg of static joint deflection under the default joint PD (a soft wrist bends far)
            per_newton = deflection_per_newton(locator.dynamics, q, locator.bodies[locator.body_names.index(body)],
                                               p, u)
            magnitude = min(nominal, math.radians(1.0) / per_newton) if per_newton > 0 else nominal
            point = [round(float(x), 6) for x in p]
            contacts.append({"body": body, "point": point, "force": [round(float(x), 6) for x in magnitude * u],
                             "start": t0, "end": t1})
            out.setdefault("contact_notes", []).extend(misses)
            out.setdefault("force_N", {})[tag] = magnitude
            out.setdefault("predicted_deflection_deg", {})[tag] = math.degrees(per_newton * magnitude)
            estimates += [
                {"name": f"cj_{tag}_all", "observer": "cj", "residuals": "all", "body": body, "point": point},
                {"name": f"cj_{tag}_decoupled", "observer": "cj", "residuals": "decoupled", "body": body,
                 "point": point, **({"force_only": True} if n < 3 else {})},
                {"name": f"bj_{tag}_all", "observer": "bj", "residuals": "all", "body": body, "point": point}]
        out["contacts"] = contacts
        path.write_text(_yaml(scenario_data(arm, contacts, estimates)))
        out["scenario"] = path.read_text()
        stage = "inspect"
        s = load_scenario(path)
        report = inspect_scenario(s)
        out["notes"] = list(report["notes"])
        out["surface_notes"] = list(report["surface_notes"])
        out["joints"] = len(report["joints"])
        out["end_effector"] = report["end_effector"]
        out["inspect"] = {e["name"]: {k: e[k] for k in ("rank", "unknowns", "condition", "valid")}
                          for e in report["estimates"]}
        stage = "simulate"
        from diagrams.build import simulate
        from diagrams.views.analysis import true_wrench_about

        t_sim = time.perf_counter()
        result = simulate(s)
        out["simulate_s"] = time.perf_counter() - t_sim
        out["estimates"] = {}
        for e in s.estimates:
            (contact,) = [c for c in s.contacts if c.body == e.body and c.point == e.point]
            settled = (result.t >= contact.start + 6 / GAIN) & (result.t < contact.end)
            valid_run = result[f"{e.name}_valid"][settled]
            inspect_valid = out["inspect"][e.name]["valid"]
            true = true_wrench_about(result, e.body, e.point)[settled, :3]
            error = np.linalg.norm(result[e.name][settled, :3] - true, axis=1) / np.linalg.norm(true, axis=1)
            row = {"inspect_valid": inspect_valid, "run_valid_fraction": float(np.mean(valid_run == 1)),
                   "max_error": float(error.max()) if len(error) else None, "samples": int(settled.sum())}
            row["valid_agrees"] = bool(np.all(valid_run == (1 if inspect_valid else 0)))
            if f"{e.name}_condition_number" in result.signals:
                c = result[f"{e.name}_condition_number"][settled]
                row["run_condition"] = [float(np.min(c)), float(np.max(c))]
            row["pass"] = (row["valid_agrees"] and (not inspect_valid or row["max_error"] < TOLERANCE))
            out["estimates"][e.name] = row
        # how far the arm moved under the pushes (a bent arm changes the maps inspect ranked)
        state = result["robot_state"]
        where = plant.GetPositionsFromArray(robot.instance, np.arange(plant.num_positions(), dtype=float))
        columns = [int(np.flatnonzero(where == j.position_start())[0]) for j in robot.joints]
        joints_q = state[:, columns]
        out["max_joint_drift_deg"] = float(np.degrees(np.abs(joints_q - joints_q[0]).max()))
        out["status"] = "ok"
    except Exception as e:  # noqa: BLE001 -- every failure is a row
        out.setdefault("loads", False)
        out["status"] = f"failed at {stage}"
        out["error"] = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
        out["error_full"] = str(e)
    out["wall_s"] = time.perf_counter() - start
    return out


# -- 4. the report --------------------------------------------------------------------------

def _short(note: str, width: int = 70) -> str:
    return note if len(note) <= width else note[:width - 1] + "…"


ROUTINE = [("welded joint ", "{n} joints welded"), ("removed joint ", "world weld removed"),
           ("removed viscous joint damping", "joint damping removed"), ("added actuators for", "actuators added"),
           ("effort limits (N m)", "effort limits"), ("mounted ", None), ("end_effector_frame not given", None)]


def abbreviated_notes(row: dict) -> list:
    """The notes of a row, the routine ones counted, the rest shortened (full ones in the JSON)."""
    out, counts = [], {}
    for note in row.get("notes", []):
        for prefix, text in ROUTINE:
            if note.startswith(prefix):
                if text:
                    counts[text] = counts.get(text, 0) + 1
                break
        else:
            out.append(_short(note, 110))
    hulls = sum("convex hull" in n for n in row.get("surface_notes", []))
    simplified = sum("simplified from" in n for n in row.get("surface_notes", []))
    others = [n for n in row.get("surface_notes", []) if "convex hull" not in n and "simplified from" not in n]
    routine = [text.format(n=k) for text, k in counts.items()]
    if hulls:
        routine.append(f"{hulls} open meshes: convex hulls")
    if simplified:
        routine.append(f"{simplified} meshes simplified")
    return out + [_short(n, 110) for n in others] + ([", ".join(routine)] if routine else [])


def failure_cause(row: dict, name: str) -> str:
    """What the numbers say about a failed estimate."""
    e, verdict = row["estimates"][name], row["inspect"][name]
    if not e["valid_agrees"] and "run_condition" in e:
        lo, hi = e["run_condition"]
        return (f"inspect's condition {verdict['condition']:.4g} at t = 0 against max 1000, the run's "
                f"{lo:.4g}-{hi:.4g} in the window as the arm deflected {row.get('max_joint_drift_deg', 0):.2g} deg; "
                f"error {100 * e['max_error']:.2g} %")
    if e["max_error"] is not None and e["max_error"] >= TOLERANCE:
        return f"error {100 * e['max_error']:.3g} %, joint drift {row.get('max_joint_drift_deg', 0):.2g} deg"
    return ""


def summary(files, rows) -> str:
    loaded = [r for r in rows if r.get("loads")]
    ran = [r for r in rows if r.get("status") == "ok"]
    valid = sum(v["inspect_valid"] for r in ran for v in r["estimates"].values())
    within = sum(v["inspect_valid"] and v["max_error"] < TOLERANCE for r in ran for v in r["estimates"].values())
    disagree = [f"{r['id']} {k}" for r in ran for k, v in r["estimates"].items() if not v["valid_agrees"]]
    worst = max((v["max_error"] for r in ran for v in r["estimates"].values() if v["inspect_valid"]), default=0)
    return (f"**{len(files)} URDF files, {len(rows)} arm chains: {len(loaded)} load, {len(ran)} run "
            f"({len(loaded) - len(ran)} loaded without a contact point on a surface); {within} of the {valid} "
            f"estimates inspect calls valid are within 1 % (largest {100 * worst:.2g} %); the run's `_valid` "
            f"disagrees with inspect for {len(disagree)}: {', '.join(disagree) or 'none'}. "
            f"{len(rows) - len(loaded)} do not load.**")


def markdown(files, rows) -> str:
    lines = ["# Arm survey: example-robot-data arms on a 200 kg bus", "",
             "Generated by `.venv/bin/python benchmarks/arm_survey.py`; everything (full notes, scenarios, "
             "per-estimate numbers) in `arm_survey.json`. Noiseless continuous runs, observer gains 30, a "
             "constant force on the chain's middle link (0.2-0.8 s) and on its last link (1.0-1.6 s) at exposed "
             "collision-surface points, along the inward normal, of 2 % of the weight of the chain's moving subtree "
             "(at least 0.1 N), but at most what bends a joint 1 deg statically under the default joint PD "
             "(`Kp = w^2 M*`, 1.5 Hz: a light wrist is soft). The chain column lists the joints from the arm's root; "
             "the angles follow the file's joint order (the observers'). "
             f"Error: largest relative force error over the settled window (start + 6/{GAIN:g} s to end); "
             f"pass: below {100 * TOLERANCE:g} % where inspect calls the estimate valid, and the run's `_valid` "
             "output agrees with inspect for every estimate.", "",
             summary(files, rows), "",
             "| arm | chain joints | loads? | notes (abbreviated) | contacts: link, force | valid per inspect "
             "| max error of valid estimates | pass at 1 % | wall s |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        chain = f"{len(r['chain'])}: {r['chain'][0]} … {r['chain'][-1]}"
        note_text = "<br>".join(n.replace("|", "\\|") for n in abbreviated_notes(r)) or "—"
        if r.get("mount") and r["mount"] != MOUNTS[0][0]:
            note_text += f"<br>(survey: on the bus's {r['mount']})"
        if r.get("status") != "ok":
            loads = "yes" if r.get("loads") else "**no**"
            err = r.get("error", "").replace("|", "\\|")
            lines.append(f"| `{r['id']}` | {chain} | {loads} | {note_text}<br>**{r.get('status')}**: {_short(err, 300)} "
                         f"| — | — | — | — | {r.get('wall_s', 0):.0f} |")
            continue
        valid = [k for k, v in r["inspect"].items() if v["valid"]]
        invalid = [f"{k} (rank {v['rank']}/{v['unknowns']})" if v["rank"] < v["unknowns"] else
                   f"{k} (cond {v['condition']:.3g})" for k, v in r["inspect"].items() if not v["valid"]]
        valid_text = f"{len(valid)}/{len(r['inspect'])}" + (f"; not: {', '.join(invalid)}" if invalid else "")
        errors = ", ".join(f"{k} {100 * r['estimates'][k]['max_error']:.2g} %" for k in valid)
        failed = [k for k, v in r["estimates"].items() if not v["pass"]]
        verdict = "pass" if not failed else "**FAIL**: " + ", ".join(failed) + "".join(
            f" ({cause})" for cause in (failure_cause(r, k) for k in failed) if cause)
        forces = r.get("force_N", {})
        contacts = "<br>".join(f"{c['body']} {forces.get(tag, 0):.2g} N" for tag, c in zip(("middle", "ee"), r["contacts"]))
        lines.append(f"| `{r['id']}` | {chain} | yes | {note_text} | {contacts} | {valid_text} | {errors} | {verdict} | "
                     f"{r['wall_s']:.0f} |")
    lines += ["", "## Files considered", "",
              "| file | arm chains | why not (or chains excluded) |", "|---|---|---|"]
    for f in files:
        why = f["reason"]
        if f["excluded_chains"]:
            why = (why + "; " if why else "") + "excluded: " + ", ".join(
                f"{c['joints'][0]} … ({len(c['joints'])}, {c['reason']})" for c in f["excluded_chains"])
        lines.append(f"| `{f['file']}` | {f['arms']} | {why or '—'} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="run only the arms whose id (file stem[:first joint]) contains this")
    parser.add_argument("--timeout", type=float, default=150.0, help="seconds per arm before it is skipped")
    parser.add_argument("--list", action="store_true", help="list the arm chains and exit")
    parser.add_argument("--report", action="store_true", help="write the markdown again from the JSON")
    parser.add_argument("--worker", help=argparse.SUPPRESS)  # run one arm in this process, JSON on stdout
    args = parser.parse_args(argv)
    robots = robots_folder()
    files, arms = all_arms(robots)
    if args.worker:
        (arm,) = [a for a in arms if a["id"] == args.worker]
        print("\n@@RESULT@@" + json.dumps(run_arm(arm)))
        return 0
    if args.report:  # the report again from the JSON, nothing run
        data = json.loads((RESULTS / "arm_survey.json").read_text())
        (RESULTS / "arm_survey.md").write_text(markdown(files, data["arms"]))
        return 0
    if args.list:
        for a in arms:
            print(f"{a['id']:45s} {len(a['joints'])} joints, root {a['arm_root']}, {len(a['weld_joints'])} welded")
        return 0
    RESULTS.mkdir(parents=True, exist_ok=True)
    json_path = RESULTS / "arm_survey.json"
    previous = {}
    if json_path.exists():
        previous = {r["id"]: r for r in json.loads(json_path.read_text()).get("arms", [])}
    chosen = [a for a in arms if not args.only or args.only in a["id"]]
    rows = dict(previous)
    for arm in chosen:
        print(f"{arm['id']} ...", end=" ", flush=True)
        start = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, __file__, "--worker", arm["id"]], capture_output=True, text=True,
                                  timeout=args.timeout, cwd=ROOT)
            marker = done.stdout.rfind("@@RESULT@@")
            if marker < 0:
                row = {"id": arm["id"], "file": arm["file"], "chain": arm["chain"], "status": "crashed",
                       "error": (done.stderr.strip().splitlines() or ["no output"])[-1]}
            else:
                row = json.loads(done.stdout[marker + len("@@RESULT@@"):])
        except subprocess.TimeoutExpired:
            row = {"id": arm["id"], "file": arm["file"], "chain": arm["chain"], "status": "skipped",
                   "error": f"took over {args.timeout:g} s (load, inspect and run)"}
        row.setdefault("wall_s", time.perf_counter() - start)
        rows[arm["id"]] = row
        bad = [k for k, v in row.get("estimates", {}).items() if not v["pass"]]
        print(row.get("status"), row.get("error", ""), f"FAIL {bad}" if bad else "", f"{row['wall_s']:.0f} s", flush=True)
        order = [a["id"] for a in arms]
        ordered = [rows[i] for i in order if i in rows]
        json_path.write_text(json.dumps({"files": files, "arms": ordered}, indent=1))
        (RESULTS / "arm_survey.md").write_text(markdown(files, ordered))
    return 0


if __name__ == "__main__":
    sys.exit(main())
