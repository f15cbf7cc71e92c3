"""What a run writes: the time series, the error metrics, the force plot."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
from pydrake.multibody.tree import BodyIndex

from diagrams.config.resolve import robot_description
from diagrams.views.analysis import analysis_plant, true_point_in_world, true_wrench_about
from diagrams.build import SimulationResult
from diagrams.views.plots import plot_force_estimates
from diagrams.views.summary import detection_episodes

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


def per_contact_errors(result: SimulationResult, body: str, error: np.ndarray, true: np.ndarray,
                       tau: float) -> list:
    """One entry per scenario contact: its body, start and end (s), ``own`` (on ``body``), and
    over its settled part while it acts alone (``samples``), the force error's RMS norm (N) and
    its ratio to the true force's RMS (``error``, ``true``: wrench error and truth per sample)."""
    t = result.t
    contacts = result.scenario.contacts
    out = []
    for k, c in enumerate(contacts):
        alone = (t >= c.start + SETTLING_TIME_CONSTANTS * tau) & (t < c.end)
        for j, other in enumerate(contacts):
            if j != k:
                alone &= ~((t >= other.start) & (t < other.end + SETTLING_TIME_CONSTANTS * tau))
        entry = {"body": c.body, "start": c.start, "end": c.end, "own": c.body == body, "samples": int(alone.sum())}
        if alone.any():
            rms = float(np.sqrt(np.mean(np.sum(error[alone, :3] ** 2, axis=1))))
            true_rms = float(np.sqrt(np.mean(np.sum(true[alone, :3] ** 2, axis=1))))
            entry.update(force_rms_norm=rms, force_rms_relative=rms / true_rms if true_rms > 0 else None)
        out.append(entry)
    return out


def compute_metrics(result: SimulationResult) -> dict:
    """Per estimate: error statistics during settled contact, peak outside contact.

    Errors are estimate minus the true wrench with its moment about the
    estimate's own point, in the world frame (``analysis.true_wrench_about``:
    at the contact point, ``true_wrench``). ``rms``/``max_abs`` per component;
    ``force_rms_norm`` is the RMS of the force error norm. Outside contact
    the true wrench is zero, so the peaks there are peak error norms.
    ``comparison``: the ratio of the base-joints to the centroid-joints
    force RMS for each residual set.
    ``per_contact``: the same force errors per scenario contact, over its settled part while no
    other contact acts (so each number belongs to one contact), with ``own`` marking the
    contacts on the estimate's body: an estimate at one known point is only meant for them.
    """
    metrics = {"duration": result.scenario.duration, "wall_time_s": result.wall_time, "estimates": {}}
    for e in result.scenario.estimates:
        tau = estimate_time_constant(result, e.name)
        settled, outside = contact_windows(result, tau)
        true = true_wrench_about(result, e.body, e.point)
        error = result[e.name] - true
        entry = {"observer": e.observer, "residuals": e.residuals, "settling_time_s": SETTLING_TIME_CONSTANTS * tau,
                 "samples_in_contact": int(settled.sum()), "samples_outside_contact": int(outside.sum()),
                 "max_condition_number": float(result[f"{e.name}_condition_number"].max()),
                 "samples_not_valid": int((result[f"{e.name}_valid"] == 0).sum())}
        if settled.any():
            entry["rms"] = dict(zip(COMPONENTS, np.sqrt(np.mean(error[settled] ** 2, axis=0)).tolist()))
            entry["max_abs"] = dict(zip(COMPONENTS, np.abs(error[settled]).max(axis=0).tolist()))
            entry["force_rms_norm"] = float(np.sqrt(np.mean(np.sum(error[settled, :3] ** 2, axis=1))))
            true_rms = float(np.sqrt(np.mean(np.sum(true[settled, :3] ** 2, axis=1))))
            entry["force_rms_relative"] = entry["force_rms_norm"] / true_rms if true_rms > 0 else None
            entry["force_mean_error"] = np.mean(error[settled, :3], axis=0).tolist()
        entry["per_contact"] = per_contact_errors(result, e.body, error, true, tau)
        if outside.any():
            entry["peak_force_outside_contact"] = float(np.linalg.norm(result[e.name][outside, :3], axis=1).max())
            entry["peak_moment_outside_contact"] = float(np.linalg.norm(result[e.name][outside, 3:], axis=1).max())
        metrics["estimates"][e.name] = entry
    metrics["comparison"] = compare_observers(result.scenario, metrics["estimates"])
    metrics["residual_sets"] = compare_residual_sets(result.scenario, metrics["estimates"])
    filters = filter_metrics(result)
    if filters:
        metrics["filters"] = filters
    if result.scenario.model_error is not None:
        metrics["model_error"] = dataclasses.asdict(result.scenario.model_error)
    metrics["effort_limits"] = effort_limit_metrics(result)
    if result.scenario.objects:
        metrics["impacts"] = impact_metrics(result)
    if result.scenario.detector is not None:
        metrics["detection"] = detection_metrics(result)
    if result.scenario.isolator is not None:
        metrics["isolation"] = isolation_metrics(result)
    return metrics


def effort_limit_metrics(result: SimulationResult) -> dict:
    """Where the actuators' effort limits clamped the joint torque command: per clamped joint
    (by name), the fraction of logged samples and the first time (s). ``clamped`` is false
    when the plant applied every command as it was."""
    command, applied = result["joint_torques"], result["applied_joint_torques"]
    clamped = np.abs(command - applied) > 1e-9 * np.maximum(1.0, np.abs(command))
    names = [j.name() for j in analysis_plant(robot_description(result.scenario))[1].joints]
    joints = {names[j]: {"fraction": float(clamped[:, j].mean()), "first_s": float(result.t[np.argmax(clamped[:, j])])}
              for j in np.flatnonzero(clamped.any(axis=0))}
    return {"clamped": bool(joints), "joints": joints}


FILTER_SETTLING_TIME_S = 1.0  # filter metrics leave out the first second (a cold start's transient)


def nees(error: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """``e^T P^-1 e`` per sample (``covariance`` row-major 3x3 per row)."""
    P = covariance.reshape(-1, 3, 3)
    return np.einsum("ki,ki->k", error, np.linalg.solve(P, error[:, :, None])[:, :, 0])


def per_axis_sigma(covariance: np.ndarray) -> float:
    """The RMS over the samples of the per-axis standard deviation of a logged 3x3 covariance."""
    return float(np.sqrt(np.mean(np.trace(covariance.reshape(-1, 3, 3), axis1=1, axis2=2)) / 3))


def filter_metrics(result: SimulationResult) -> dict:
    """How well the scenario's filters did, from ``FILTER_SETTLING_TIME_S`` on.

    ``kalman_filter``: velocity error RMS per axis (m/s), the filter's own
    sigma per axis (RMS over the samples), the mean NEES of the velocity (3
    for a consistent filter; samples are correlated, so it is a mean, not a
    test), and the jumps: the size of the velocity correction at each camera
    update (``jump_median_m_s``, ``jump_p95_m_s``, ``jump_max_m_s``).
    ``attitude_filter``: the same for the attitude (rad).
    """
    from observers.quaternions import attitude_error

    s = result.scenario
    after = result.t >= FILTER_SETTLING_TIME_S
    out = {}
    if s.base_velocity == "kalman" and after.any():
        error = (result["kalman_velocity"] - result["true_base_linear_velocity"])[after]
        covariance = result["kalman_velocity_covariance"][after]
        entry = {"model": s.kalman_filter.model, "initialization": s.kalman_filter.initialization,
                 "from_time_s": FILTER_SETTLING_TIME_S,
                 "velocity_error_rms_m_s": float(np.sqrt(np.mean(error**2))),
                 "velocity_sigma_m_s": per_axis_sigma(covariance),
                 "nees_mean": float(np.mean(nees(error, covariance)))}
        times = result["kalman_correction_time"][:, 0]
        first = np.unique(times, return_index=True)[1]
        first = first[(times[first] > 0) & (times[first] >= FILTER_SETTLING_TIME_S)]  # 0: no update yet
        jumps = np.linalg.norm(result["kalman_velocity_correction"][first], axis=1)
        entry["camera_updates"] = int(len(jumps))
        if len(jumps):
            entry |= {"jump_median_m_s": float(np.median(jumps)), "jump_p95_m_s": float(np.percentile(jumps, 95)),
                      "jump_max_m_s": float(jumps.max())}
        out["kalman_filter"] = entry
    if s.attitude == "mekf" and after.any():
        error = np.array([attitude_error(q_est, q_true) for q_est, q_true in
                          zip(result["mekf_attitude"][after], result["true_base_attitude"][after])])
        covariance = result["mekf_attitude_covariance"][after]
        out["attitude_filter"] = {
            "initialization": s.attitude_filter.initialization, "from_time_s": FILTER_SETTLING_TIME_S,
            "attitude_error_rms_rad": float(np.sqrt(np.mean(error**2))),
            "attitude_sigma_rad": per_axis_sigma(covariance),
            "nees_mean": float(np.mean(nees(error, covariance)))}
    return out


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
    events = [(c.start, c.end) for c in s.contacts] + [(e["start"], e["end"]) for e in solver_contact_events(result)]
    for start, end in events:
        # a short impact is over before the residual can rise: a rise within the 5 time
        # constants after it counts for it too
        window_end = end if (start, end) in [(c.start, c.end) for c in s.contacts] else end + SETTLING_TIME_CONSTANTS * tau
        hits = np.flatnonzero((rises >= start) & (rises < window_end))
        at = min(int(np.searchsorted(t, start)), len(t) - 1)
        entry = {"start": start, "end": end, "detected_at": None, "delay_s": None,
                 "released_at": None, "fired_channels": None,
                 # the flag still up from an earlier contact: this one cannot raise it again
                 "flag_up_at_start": bool(at > 0 and flag[at - 1] > 0.5)}
        if len(hits):
            i = rise_index[hits[0]]
            falls = fall_index[fall_index > i]
            last = falls[0] - 1 if len(falls) else len(t) - 1
            entry.update(detected_at=float(t[i]), delay_s=float(t[i] - start),
                         released_at=float(t[falls[0]]) if len(falls) else None,
                         fired_channels=np.flatnonzero(result["detector_fired_channels"][last] > 0.5).tolist())
        contacts.append(entry)
    false = [float(x) for x in rises
             if not any(start <= x < end + SETTLING_TIME_CONSTANTS * tau for start, end in events)]
    return {"observer": s.detector.observer, "contacts": contacts, "false_alarms": len(false),
            "false_alarm_times": false}


def solver_contact_events(result: SimulationResult, gap: float = 0.02) -> list[dict]:
    """The contact solver's contacts on the robot as events: runs of logged samples with a
    force on one body, merged across gaps shorter than ``gap`` (s, a bounce's chatter); a force
    on another body (a bounce onto a neighbour) starts a new event. Per event: start and end
    (s, the first and last logged sample with a force), duration, peak force (N), the true
    impulse (N s, in W: the integral of the solver's force, from ``solver_impulse``) and the
    body (of the largest force, at the peak). The same hit can press on two bodies at once (a
    box on the wrist, where link 6 and link 7 meet): ``touched`` lists, per robot body with a force
    in the event's samples (``solver_body_wrenches``), ``[body, share, force-weighted point in W,
    impulse in W]``, the largest share first: its share of the samples' summed force norms, and
    its samples' force sum scaled to the true impulse's norm (the log's samples are coarser than
    a hit). Empty without ``objects``."""
    if "solver_wrench" not in result.signals:
        return []
    t, force = result.t, np.linalg.norm(result["solver_wrench"][:, :3], axis=1)
    body = result["solver_contact_point"][:, 3]
    on = np.flatnonzero(force > 0)
    events = []
    for k in on:
        if events and t[k] - t[events[-1][1]] <= gap and body[k] == body[events[-1][1]]:
            events[-1][1] = k
        else:
            events.append([k, k])
    out = []
    impulse = result["solver_impulse"]
    per_body = result["solver_body_wrenches"].reshape(len(t), -1, 9) if "solver_body_wrenches" in result.signals else None
    indices = []
    if per_body is not None:  # SolverContactTruth.body_indices: the robot's bodies (added first: the same indices)
        plant, robot = analysis_plant(robot_description(result.scenario))
        indices = [int(b) for b in plant.GetBodyIndices(robot.instance)]
    for first, last in events:
        before = first - 1 if first > 0 else first
        peak = first + int(np.argmax(force[first:last + 1]))
        after = min(last + 1, len(t) - 1)  # the log after the last force sample: the impulse is complete
        out.append({"start": float(t[first]), "end": float(t[last]), "duration_s": float(t[last] - t[first]),
                    "peak_force_n": float(force[peak]), "peak_time": float(t[peak]),
                    "impulse_ns": (impulse[after, :3] - impulse[before, :3]).tolist(),
                    "body": int(result["solver_contact_point"][peak, 3]),
                    "touched": _touched(per_body, indices, first, last, impulse[after, :3] - impulse[before, :3])
                    if per_body is not None else []})
    return out


def _touched(per_body, indices, first: int, last: int, impulse) -> list:
    """``[body, share, point in W, impulse in W]`` of each robot body with a force in samples
    ``first..last`` of ``solver_body_wrenches`` (``per_body``: samples x bodies x 9)."""
    forces = per_body[first:last + 1, :, :3]
    sums = np.linalg.norm(forces, axis=2)  # samples x bodies
    scale = np.linalg.norm(impulse) / max(np.linalg.norm(forces.sum(axis=(0, 1))), 1e-300)
    out = []
    for k in np.argsort(-sums.sum(axis=0)):
        weight = sums[:, k]
        if weight.sum() > 0:
            point = weight @ per_body[first:last + 1, k, 6:9] / weight.sum()
            out.append([int(indices[k]), float(weight.sum() / sums.sum()), point.tolist(),
                        (scale * forces[:, k].sum(axis=0)).tolist()])
    return out


IMPACT_DETECTION_S = 0.1  # s after an impact's last force within which its detection must come


def _impact_isolation(result: SimulationResult, event: dict, next_start: float = np.inf) -> dict:
    """The isolator's answer for a solver contact event: the contact of the isolator's list
    (as it stands when the detector's flag falls) that was taken up between the event's start
    and ``IMPACT_DETECTION_S`` after its end (before the next event's start), the first such;
    against the solver's point at the peak force: body (the best fit's, also when ambiguous),
    candidates, when it was taken up (``detected_s``) and ended (``end_s``: the end of the impulse
    it was isolated on), and the distance between the two points in the hit body's frame (m). ``answers`` counts the listed contacts of that
    stretch: more than one for one event is one impact answered as several. An event taken up by
    no contact of the list but inside the impulse of an earlier one (its start before the event's,
    its end after the event's start: a second hit within the first one's burst) has that
    contact's answer, with ``within_earlier_answer`` true. Of contacts taken up at once (a pair
    fitted on one burst), the one on the event's body answers it. ``noiseless_margin`` and
    ``identifiable``: the true impulse at the solver's point against the noise of the impulse the
    answer came from (``noiseless_margin``), where the event has an answer of its own. A hit that
    pressed on several bodies at once (``solver_contact_events``' ``touched``) has
    ``touched_bodies``; its label is its own body's share at that body's point, with the others'
    forces in the same data: identifiable only where one contact still explains them."""
    from observers.contacts.isolation import STATUS
    from observers.contacts.isolator import CONTACT, CONTACT_SIZE

    t, locator = result.t, result.locator
    names = {v: k for k, v in STATUS.items()}
    slot = CONTACT_SIZE + len(locator.body_names)
    plant, robot = analysis_plant(robot_description(result.scenario))
    true_name = plant.get_body(BodyIndex(event["body"])).name()
    true_index, _, _ = locator.isolation_body(true_name)
    out = {"status": "not_run", "true_body": locator.body_names[true_index]}
    until = min(event["end"] + IMPACT_DETECTION_S, next_start)
    rows, covering = [], []
    for _, final in detection_episodes(t, result["detector_contact"][:, 0]):
        for row in result["isolator_contacts"][final].reshape(-1, slot):
            start, end = row[CONTACT["start"][0]], row[CONTACT["end"][0]]
            if row[0] > 0 and event["start"] <= start < until:
                rows.append((start, final, row))
            elif row[0] > 0 and start < event["start"] and (end < 0 or end >= event["start"]):
                covering.append((start, final, row))
    if not rows and not covering:
        return out
    # An event inside an earlier answer's impulse (a second hit before the first one's burst ended)
    # is answered by it: right when that answer's body is this event's too.
    start = min(x[0] for x in rows) if rows else max(x[0] for x in covering)
    # Of the contacts taken up at once (a pair fitted on one burst's impulse), the one on its body.
    tied = [x for x in (rows or covering) if x[0] == start]
    start, final, row = next((x for x in tied if int(x[2][CONTACT["body"][0]]) == true_index), tied[0])
    out["within_earlier_answer"] = not rows
    status, found = names[int(row[0])], int(row[CONTACT["body"][0]])
    end = float(row[CONTACT["end"][0]])
    out.update(status=status, body=locator.body_names[found] if found >= 0 else None,
               candidates=[locator.body_names[int(b)] for b in row[CONTACT_SIZE:] if b >= 0], answers=len(rows),
               detected_s=float(start), end_s=end if end >= 0 else None,
               point_sigma_m=float(row[CONTACT["point_sigma"][0]]) if status == "isolated" else None)
    peak = int(np.searchsorted(t, event["peak_time"]))
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, robot.instance, result["robot_state"][peak])

    def in_body(name, point_W):  # a point in W at the peak, in the frame of the body isolation answers
        i, R_LB, p_LB = locator.isolation_body(name)
        X_WL = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(name))
        return locator.body_names[i], R_LB @ (X_WL.inverse() @ np.asarray(point_W, float)) + p_LB

    solver_point = in_body(true_name, result["solver_contact_point"][peak, :3])[1]
    # A hit on two bodies at once: the event's body gets its own share and point; the others' forces
    # are in the same data, and the label says whether one contact can explain them (``noiseless_margin``).
    own_impulse, others = np.asarray(event["impulse_ns"], float), []
    touched = [(*in_body(plant.get_body(BodyIndex(b)).name(), point), s, np.asarray(f, float))
               for b, s, point, f in event.get("touched", [])]
    if len({name for name, _, _, _ in touched}) > 1:
        out["touched_bodies"] = sorted({name for name, _, _, _ in touched})
        own = [(p, s, f) for name, p, s, f in touched if name == out["true_body"]]
        solver_point = sum(s * p for p, s, _ in own) / sum(s for _, s, _ in own)
        own_impulse = sum(f for _, _, f in own)
        others = [(name, p, f) for name, p, _, f in touched if name != out["true_body"]]
    if status == "isolated" and found == true_index:
        out["point_error_m"] = float(np.linalg.norm(row[slice(*CONTACT["point_in_body"])] - solver_point))
    # Identifiable: the true impulse at the solver's point, against the noise the isolator gave the
    # impulse it answered from (its mean force over the burst, with that mean's covariance: the
    # margin does not depend on the span, as mean and noise scale alike), misses every other body
    # by IDENTIFIABLE_MARGIN, as the study labels its contacts.
    listed = result["isolator_contacts"].reshape(len(t), -1, slot)
    written = np.flatnonzero(np.any((listed[:, :, 0] > 0) & (listed[:, :, CONTACT["start"][0]] == start), axis=1))
    if len(written) and not out["within_earlier_answer"]:
        k = int(written[0])
        covariance = result["isolator_noise_covariance"][k].reshape(locator.m, locator.m)
        span = float(result["isolator_window"][k, 0])
        if np.all(np.isfinite(covariance)) and span > 0:
            R_WB, _, q = true_configuration(robot_description(result.scenario), result["robot_state"][peak])
            out["noiseless_margin"] = noiseless_margin(
                locator, locator.body_names[true_index], solver_point, R_WB.T @ own_impulse / span, q, covariance,
                others=[(name, p, R_WB.T @ f / span) for name, p, f in others])
            out["identifiable"] = out["noiseless_margin"] >= IDENTIFIABLE_MARGIN
    return out


def _impact_window_end(t, settled: float, next_start: float) -> tuple[int, bool]:
    """The log index where an impact's window ends: at ``settled`` (s, its end plus 5 time
    constants), or before the next event starts; and whether it reached ``settled`` within the run."""
    if next_start <= settled:
        return max(int(np.searchsorted(t, next_start)) - 1, 0), False
    after = int(np.searchsorted(t, settled - 1e-9))
    return min(after, len(t) - 1), after < len(t)


def impact_metrics(result: SimulationResult) -> list[dict]:
    """Per solver contact event: ``solver_contact_events`` and, per observer, its integrated
    force residual over the event and the 5 time constants after it (N s, rotated to W with
    the base attitude at the peak), and its ratio to the true impulse (the integral's
    projection on the impulse over the impulse's norm squared; 1 is a perfect observer: the
    momentum observer passes an impulse with unit gain); the same for the moment rows against
    the true angular impulse about the point they are about (the system CM for the
    centroid-joints observer, the base origin for the base-joints one; N m s). With a
    filtered base velocity the force rows carry its error times the robot's mass, the
    centroid-joints moment rows do not (the paper's point)."""
    from observers.quaternions import rotation_matrix

    s, t = result.scenario, result.t
    out = []
    events = solver_contact_events(result)
    for number, event in enumerate(events):
        impulse = np.array(event["impulse_ns"])
        # The window ends where the next event starts (a bounce into a neighbour): "complete" says
        # whether it spanned the 5 time constants
        next_start = events[number + 1]["start"] if number + 1 < len(events) else np.inf
        peak = int(np.searchsorted(t, event["peak_time"]))
        R_WB = rotation_matrix(result["robot_state"][peak, :4])
        before = max(int(np.searchsorted(t, event["start"])) - 1, 0)
        entry = dict(event, observers={})
        # The angular impulse about the points the observers' moment rows are about, at the peak
        # (the impact is short): the system CM (centroid-joints) and the base origin (base-joints).
        plant, robot = analysis_plant(robot_description(s))
        context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(context, robot.instance, result["robot_state"][peak])
        about = {"centroid_joints": plant.CalcCenterOfMassPositionInWorld(context, [robot.instance]),
                 "base_joints": plant.EvalBodyPoseInWorld(context, robot.base).translation()}
        full = result["solver_impulse"]
        after_event = min(int(np.searchsorted(t, event["end"])) + 1, len(t) - 1)
        angular_about_origin = full[after_event, 3:] - full[before, 3:]
        for o in s.observers:
            tau = 1.0 / min(o.gains.force, o.gains.moment, o.gains.joints)
            after, complete = _impact_window_end(t, event["end"] + SETTLING_TIME_CONSTANTS * tau, next_start)
            integral = result[f"{o.name}_integrated_residuals"]
            estimated = R_WB @ (integral[after, :3] - integral[before, :3])
            ratio = float(estimated @ impulse / (impulse @ impulse)) if impulse @ impulse > 0 else None
            angular_true = angular_about_origin - np.cross(about[o.kind], impulse)
            angular = R_WB @ (integral[after, 3:6] - integral[before, 3:6])
            entry["observers"][o.name] = {
                "integrated_force_ns": estimated.tolist(), "impulse_ratio": ratio,
                "angular_impulse_nms": angular_true.tolist(), "integrated_moment_nms": angular.tolist(),
                "angular_impulse_ratio": float(angular @ angular_true / (angular_true @ angular_true))
                if angular_true @ angular_true > 0 else None,
                "complete": complete}
        if s.isolator is not None:
            entry["isolation"] = _impact_isolation(result, event, next_start)
        entry["estimates"] = {}
        for e in s.estimates:  # in W already; the observer's window
            o = next(o for o in s.observers if o.name == e.observer)
            tau = 1.0 / min(o.gains.force, o.gains.moment, o.gains.joints)
            after, _ = _impact_window_end(t, event["end"] + SETTLING_TIME_CONSTANTS * tau, next_start)
            integral = result[f"{e.name}_integrated"]
            estimated = integral[after, :3] - integral[before, :3]
            entry["estimates"][e.name] = {"integrated_force_ns": estimated.tolist(), "impulse_ratio":
                                          float(estimated @ impulse / (impulse @ impulse)) if impulse @ impulse > 0 else None}
        out.append(entry)
    return out


IDENTIFIABLE_MARGIN = 3.0  # noise standard deviations: a contact the data can tell apart from every other body


def true_configuration(model: str, robot_state: np.ndarray):
    """(R_WB, p_WB, joint angles) of a logged robot state."""
    plant, robot = analysis_plant(model)
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, robot.instance, robot_state)
    X = plant.EvalBodyPoseInWorld(context, robot.base)
    return X.rotation().matrix(), X.translation(), np.array([j.get_angle(context) for j in robot.joints])


def noiseless_margin(locator, body: str, point_in_body, force_in_base, q, noise_covariance, known=(),
                     rows: str = "decoupled", others=(), with_fit: bool = False):
    """How far, in noise standard deviations, the best other body's fit misses the noiseless
    residuals of a pushing force ``force_in_base`` at ``point_in_body`` of ``body`` at joint angles ``q``.

    ``known``: earlier contacts that act with it, ``(body name, point in body, force in B)`` each,
    or with a fourth item, the ``(point_sigma, point_covariance)`` their own data fix the point to
    (``IsolationResult``'s): their residuals are added and their true points held, as the isolator
    holds its points, with that uncertainty counted as it counts it (three items: held as exact).
    ``with_fit``: return ``(margin, the IsolationResult)``.
    ``others``: forces on other bodies in the same data, unknown to the fit (a hit pressing on two
    bodies at once): their residuals are added; where one contact then fits beyond the noise
    (``no_fit``), the margin is 0.
    ``rows``: the residual rows of the fit (``noise_covariance`` is theirs).
    The residuals come from ``locator``'s own model and its observer's contact map (eq. 22 or 3), so
    the margin measures what the geometry and the noise let the data tell apart, not the noise draw.
    """
    from observers.contacts.isolation import KnownContact
    from observers.dynamics import contact_map

    def residuals_of(name, point, force):
        i = locator.body_names.index(name)
        return contact_map(locator.dynamics, q, locator.bodies[i], np.asarray(point, float),
                           locator.coordinates) @ np.r_[force, 0.0, 0.0, 0.0]

    i = locator.body_names.index(body)
    residuals = residuals_of(body, point_in_body, force_in_base) + sum(
        (residuals_of(*k[:3]) for k in tuple(known) + tuple(others)), np.zeros(6 + locator.dynamics.n))
    held = tuple(KnownContact(locator.body_names.index(k[0]), np.asarray(k[1], float),
                              *((k[3][0], np.asarray(k[2], float), k[3][1]) if len(k) > 3 else ()))
                 for k in known)
    fit = locator.isolate(residuals, q, noise_covariance, "surface_fit", known=held, rows=rows)
    margin = float(fit.margin)
    if not fit.candidates or fit.candidates[0].body != i:
        margin = 0.0  # another body fits the noiseless residuals as well as the true one
    elif others and fit.status == "no_fit":
        margin = 0.0  # what the other bodies add is beyond the noise: no single contact explains the data
    return (margin, fit) if with_fit else margin


def point_precision(point_sigma: float, point_covariance) -> dict:
    """What a label's noiseless fit says its own data fix a true point to: ``noiseless_point_sigma_m``
    (the fit's ``point_sigma_m``) and ``point_within_probability`` (of an error within
    ``POINT_TOLERANCE_M`` under the fit's point covariance; isotropic along the surface at the
    sigma where the fit gives none: a lower bound of the probability)."""
    from diagrams.campaigns.isolation_scores import point_within_probability

    if not np.isfinite(point_sigma):
        return {}
    C = np.asarray(point_covariance, float) if point_covariance is not None else \
        np.diag([point_sigma ** 2, point_sigma ** 2, 0.0])
    if not np.all(np.isfinite(C)):
        return {}
    return {"noiseless_point_sigma_m": float(point_sigma), "point_within_probability": point_within_probability(C)}


def noiseless_pair_margin(locator, contacts, q, noise_covariance) -> float:
    """``noiseless_margin`` for two contacts at once: how far, in noise standard deviations, the
    best other pair of bodies misses the noiseless residuals of both (``(body name, point in
    body, force in B)`` each), fitted by ``ContactLocator.isolate_pair`` on all rows
    (``noise_covariance``: theirs), with the true points among its starts (its search is local:
    the true pair's own fit is then exact). 0 when another pair fits them as well as the true one."""
    from observers.dynamics import contact_map

    residuals = sum(contact_map(locator.dynamics, q, locator.bodies[locator.body_names.index(name)],
                                np.asarray(point, float), locator.coordinates) @ np.r_[force, 0.0, 0.0, 0.0]
                    for name, point, force in contacts)
    points = {locator.body_names.index(name): np.asarray(point, float) for name, point, _ in contacts}
    true = sorted(points)
    fit = locator.isolate_pair(residuals, q, noise_covariance, extra_starts={tuple(true): [tuple(points[i] for i in true)]})
    if not fit.contacts or sorted(c.body for c in fit.contacts) != true:
        return 0.0
    return float(fit.margin)


def mean_contact_force(contact, times) -> np.ndarray:
    """A scenario contact's mean force over ``times`` (s; N, in W): its force times the mean of its
    profile there (1, or the half sine over its start to end)."""
    return np.mean([np.sin(np.pi * (time - contact.start) / (contact.end - contact.start))
                    if contact.profile == "half_sine" else 1.0 for time in times]) * np.asarray(contact.force, float)


def isolation_metrics(result: SimulationResult) -> dict:
    """Per true contact: the isolator's final answer for it and what it is worth; and the count.

    The isolator lists the contacts of each detection (``ContactIsolator``'s ``contacts``: the
    first from the detection, later ones from its change test). A true contact is matched to
    the earliest listed contact of the detection it falls in that started within its window
    ``[start, end)``, or up to one of the change test's blocks (a settling time) before it: the
    test decides per block, and a listed contact whose window holds the push is the push's
    answer, whatever false alarm opened it; the answer is the list's when the detector releases the contact (or at the
    end of the run): it comes from all the contact's settled data. Per contact:

    - ``status`` (isolated | ambiguous | no_fit | not_run), ``body`` (the
      best body, also for ambiguous), ``candidates`` (ambiguous: the bodies
      within the margin, best first), ``margin`` (noise units),
      ``point_sigma_m``, ``detected_s`` (when the isolator's list took it up);
      ``chi2`` and ``window_s`` (settled data averaged) for a detection's first contact;
    - ``true_body``: the contact's body, or the link (or base) it is welded
      to (``ContactLocator.isolation_body``): the body isolation answers;
    - ``correct_body`` (isolated on the true body), ``wrong_isolated``
      (isolated on another body: the confident wrong answer),
      ``true_body_in_candidates`` (ambiguous);
    - ``point_error_m``: the distance between the isolated point and the
      true one on the body (in its frame: the isolation's error;
      ``point_error_world_m`` uses the isolator's own world point, which adds the navigation
      error of the measured base pose); ``force_error_N`` and ``force_error_relative`` of the
      force fitted at the listed points (jointly with the detection's other contacts);
      ``own_force_error_N`` and ``own_force_error_relative`` of its force as fitted on its own
      window (``own_force_in_world``: from its start until the next listed contact's), against
      the true mean force over that window;
    - ``noiseless_margin`` (``noiseless_margin`` of the true contact, with the true earlier
      contacts that act with it held as known, and the noise covariance of its own last answer;
      a contact never listed, ``not_run``, gets that of the window the isolator averaged while it
      acted, so that a missed contact stays in the sample it is scored on) and ``identifiable``
      (at least ``IDENTIFIABLE_MARGIN``): contacts below it are ambiguous by geometry;
      ``noiseless_point_sigma_m`` and ``point_within_probability`` (``point_precision``): what
      that noiseless fit, on the true body, says the contact's data fix its point to (absent where
      the fit is not isolated on the true body, and for two contacts labelled as a pair);
    - ``stability``: the fraction of the isolation updates while it was the newest contact
      whose best body is the final one.

    Case-level: ``count_true`` (contacts of the scenario), ``count_reported`` (listed contacts
    isolated or ambiguous), ``extra_isolated`` (listed isolated contacts matched to no true one).
    """
    from observers.contacts.isolation import STATUS
    from observers.contacts.isolator import CONTACT, CONTACT_SIZE, with_force_rows_error

    s, t = result.scenario, result.t
    locator = result.locator
    names = {v: k for k, v in STATUS.items()}
    body_names = locator.body_names
    best = result["isolator_candidate_bodies"][:, 0]
    status_log = result["isolator_status"][:, 0]
    flag = result["detector_contact"][:, 0]
    listed = result["isolator_contacts"]
    slot = CONTACT_SIZE + len(body_names)
    m = locator.m
    episodes = detection_episodes(t, flag)
    model = robot_description(s)
    field = lambda row, key: row[slice(*CONTACT[key])]  # noqa: E731
    # The change test decides on blocks of a settling time: a contact it lists at the end of the block
    # before a push began (a false alarm there; its window then holds the push) is that push's.
    block = s.isolator.settling_time_constants * _detector_time_constant(s)

    def label(c, true_body, true_point, rise, final, own):
        """Contact ``c``'s ``noiseless_margin`` and ``identifiable``, from the truth over its settled part
        of the detection ``(rise, final)`` and the noise the isolator logged at sample ``own``; and
        its true force in W there. Two true contacts that start together are labelled as a pair
        (``noiseless_pair_margin``, all rows, whatever the isolator answered: the label must not
        depend on the answer), with the noise the pair fit gives the force rows
        (``PAIR_FORCE_ROWS_RELATIVE`` of the true total force)."""
        # The truth over the contact's settled part of the detection.
        settled = np.flatnonzero((t >= max(c.start, t[rise])) & (t < min(c.end, t[final])))
        settled = settled if len(settled) else np.arange(rise, final + 1)
        poses = [true_configuration(model, result["robot_state"][j]) for j in settled]
        R_mean = np.mean([R for R, _, _ in poses], axis=0)
        q = np.mean([qj for _, _, qj in poses], axis=0)
        def mean_force(contact):  # over the settled samples, in W
            return mean_contact_force(contact, t[settled])

        force_W = mean_force(c)
        if len(s.contacts) == 1:
            force_W = np.mean(result["true_wrench"][settled, :3], axis=0)
        f_B = R_mean.T @ force_W
        # The true contacts that act with it and came before it: the isolator holds them as known, each
        # to within what its own data fixed its point to (its label's fit), as it holds its own answers.
        known, labels = [], {}
        for other in s.contacts:
            if other is not c and other.start < c.start and other.end > c.start:
                o_index, o_R, o_p = locator.isolation_body(other.body)
                known.append((body_names[o_index], o_R @ np.asarray(other.point, float) + o_p,
                              R_mean.T @ np.asarray(other.force, float))
                             + ((precision[id(other)],) if id(other) in precision else ()))
        rows = locator.fit_rows(len(known))  # as the isolator
        if known and np.all(np.isfinite(result["isolator_noise_covariance_all"][own])):
            rows = "all"  # the isolator searched its point on all rows (their noise calibrated)
        covariance = result["isolator_noise_covariance"][own].reshape(m, m) if rows == "decoupled" else \
            result["isolator_noise_covariance_all"][own].reshape(m + 3, m + 3)
        known = known[-locator.max_known_contacts("all"):] if rows == "all" else known
        labels["noiseless_margin"] = 0.0
        if np.all(np.isfinite(covariance)):
            labels["noiseless_margin"], fit = noiseless_margin(locator, true_body, true_point, f_B, q, covariance,
                                                               known, rows, with_fit=True)
            if fit.status == "isolated" and fit.candidates[0].body == body_names.index(true_body):
                precision[id(c)] = (fit.point_sigma_m, fit.point_covariance)
                labels |= point_precision(fit.point_sigma_m, fit.point_covariance)
        together = [o for o in s.contacts if o is not c and abs(o.start - c.start) < 1e-9]
        if len(together) == 1:
            other = together[0]
            o_index, o_R, o_p = locator.isolation_body(other.body)
            f_other = R_mean.T @ mean_force(other)
            pair_covariance = with_force_rows_error(result["isolator_noise_covariance_all"][own].reshape(m + 3, m + 3),
                                                    None, f_B + f_other)
            labels["noiseless_margin"] = noiseless_pair_margin(
                locator, [(true_body, true_point, f_B),
                          (body_names[o_index], o_R @ np.asarray(other.point, float) + o_p, f_other)],
                q, pair_covariance) if np.all(np.isfinite(pair_covariance)) else 0.0
            # The pair fit's point sigmas reach as far as its starts that end within the ambiguity margin
            # (2 standard deviations of a quadratic profile; at seed 5, 46 % of the identifiable pairs are
            # within 2.25 cm with every sigma beyond it): no distribution of the point to score against.
            labels.pop("noiseless_point_sigma_m", None), labels.pop("point_within_probability", None)
        labels["identifiable"] = labels["noiseless_margin"] >= IDENTIFIABLE_MARGIN
        return labels, force_W

    precision = {}  # id(true contact) -> (point_sigma, point_covariance) of its label's noiseless fit
    matched = {}  # (episode, row) -> contact index
    out = []
    for index, c in enumerate(s.contacts):
        # A contact on a body welded to a link (a hand on its flange) is a contact on that link.
        true_index, R_LB, p_LB = locator.isolation_body(c.body)
        true_body, true_point = body_names[true_index], R_LB @ np.asarray(c.point, float) + p_LB
        entry = {"start": c.start, "end": c.end, "true_body": true_body}
        found = None
        # A row taken up up to IMPACT_DETECTION_S after the contact's end is its answer: an impact is
        # over before its detection, which the isolator answers from its impulse.
        for e, (rise, final) in enumerate(episodes):
            if t[rise] >= c.end + IMPACT_DETECTION_S or t[final] < c.start:
                continue
            rows = listed[final].reshape(-1, slot)
            starts = rows[:, CONTACT["start"][0]]
            free = [int(k) for k in np.argsort(np.where(np.isfinite(starts), starts, np.inf))
                    if (e, k) not in matched and c.start - block <= starts[k] < c.end + IMPACT_DETECTION_S
                    and rows[k, 0] > 0]
            if not free:
                # Two hits within one burst, answered by the pair fit on its impulse: the partner (the
                # same start) of a row an earlier true contact took, if its impulse reaches this one.
                taken = {starts[k] for (e_, k) in matched if e_ == e}
                ends = rows[:, CONTACT["end"][0]]
                free = [k for k in range(len(rows)) if (e, k) not in matched and rows[k, 0] > 0
                        and starts[k] in taken and starts[k] <= c.start and (ends[k] < 0 or ends[k] >= c.start)]
            if free:
                # The earliest; of contacts listed at once (a pair shares its start), the one on its body.
                first = [k for k in free if starts[k] == starts[free[0]]]
                found = (e, next((k for k in first if rows[k, CONTACT["body"][0]] == true_index), first[0]))
            if found:
                break
        if found is None:
            # Never listed, though a detection ran while it acted: labelled all the same, with the noise of
            # the window the isolator was averaging then (a miss must not leave the identifiable sample).
            entry["status"] = "not_run"
            during = [(rise, final) for rise, final in episodes if t[rise] < c.end and t[final] >= c.start]
            if during:
                rise, final = during[0]
                own = max(rise, int(np.searchsorted(t, min(c.end, t[final]))) - 1)
                entry.update(label(c, true_body, true_point, rise, final, own)[0])
            out.append(entry)
            continue
        matched[found] = index
        e, k = found
        rise, final = episodes[e]
        row = listed[final].reshape(-1, slot)[k]
        entry["status"] = names[int(row[0])]
        body = int(field(row, "body")[0])
        entry["body"] = body_names[body] if body >= 0 else None
        entry["detected_s"] = float(field(row, "start")[0])
        entry["candidates"] = [body_names[int(b)] for b in row[CONTACT_SIZE:] if b >= 0] \
            if entry["status"] == "ambiguous" else []
        for key, name in (("margin", "margin"), ("point_sigma", "point_sigma_m"), ("force_sigma", "force_sigma_N")):
            value = float(field(row, key)[0])
            entry[name] = value if np.isfinite(value) else None
        if k == 0:  # the detection's first contact: the answer ports' window and chi2 (the newest's) are its own
            only = np.all(listed[final].reshape(-1, slot)[1:, 0] == 0)
            for key, name in (("chi2", "chi2"), ("window", "window_s")):
                value = float(result[f"isolator_{key}"][final, 0])
                entry[name] = value if only and np.isfinite(value) else None
        entry["correct_body"] = entry["status"] == "isolated" and entry["body"] == true_body
        entry["wrong_isolated"] = entry["status"] == "isolated" and entry["body"] != true_body
        entry["true_body_in_candidates"] = true_body in entry["candidates"]
        # Its isolation updates: from its detection until the next contact of the list took over.
        later = [x for x in listed[final].reshape(-1, slot)[k + 1:, CONTACT["start"][0]]
                 if np.isfinite(x) and x > entry["detected_s"]]  # a pair found at once shares its start
        until = min(later) if later else t[final] + 1e-9
        window = np.flatnonzero((t >= entry["detected_s"]) & (t <= until) & (status_log > 0))
        window = window[(window >= rise) & (window <= final)]
        entry["stability"] = float(np.mean(best[window] == body)) if body >= 0 and len(window) else 0.0
        # The noise of its own last answer: logged just before the next listed contact took over, or
        # where the list last showed the answer it kept (a change found restores the answer from before
        # its test block, whose later updates saw the new contact begin).
        own = final if not later else max(rise, int(np.searchsorted(t, min(later) - 1e-9)) - 1)
        shown = listed[rise:own + 1].reshape(own + 1 - rise, -1, slot)[:, k]
        columns = lambda key: shown[:, slice(*CONTACT[key])]  # noqa: E731
        kept = np.flatnonzero(np.all(columns("point_in_body") == field(row, "point_in_body"), axis=1)
                              & (columns("point_sigma")[:, 0] == field(row, "point_sigma")[0]))
        own = rise + int(kept[-1]) if len(kept) else own
        labels, force_W = label(c, true_body, true_point, rise, final, own)
        entry.update(labels)
        if entry["status"] == "isolated":
            entry["point_error_m"] = float(np.linalg.norm(field(row, "point_in_body") - true_point))
            truth = true_point_in_world(model, result["robot_state"][final], c.body, c.point)
            entry["point_error_world_m"] = float(np.linalg.norm(field(row, "point_in_world") - truth))
            force_error = np.linalg.norm(field(row, "force_in_world") - force_W)
            entry["force_error_N"] = float(force_error)
            entry["force_error_relative"] = float(force_error / np.linalg.norm(c.force))
            # Its force as fitted on its own window (from its start until the next listed contact's), against
            # the true mean force there: a later contact on a neighbouring link can leave the joint fit's
            # undetermined (force_sigma_N in kN) where its own window had it to a few per cent.
            own_force = field(row, "own_force_in_world")
            own_times = t[(t >= max(entry["detected_s"], c.start)) & (t < min(until, c.end))]
            if np.all(np.isfinite(own_force)) and len(own_times):
                own_error = np.linalg.norm(own_force - mean_contact_force(c, own_times))
                entry["own_force_error_N"] = float(own_error)
                entry["own_force_error_relative"] = float(own_error / np.linalg.norm(c.force))
        out.append(entry)
    reported = extra = 0
    for e, (_, final) in enumerate(episodes):
        rows = listed[final].reshape(-1, slot)
        for k, row in enumerate(rows):
            if row[0] in (STATUS["isolated"], STATUS["ambiguous"]):
                reported += 1
                extra += int(row[0] == STATUS["isolated"] and (e, k) not in matched)
    return {"method": s.isolator.method, "contacts": out, "count_true": len(s.contacts),
            "count_reported": reported, "extra_isolated": extra}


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
    """CSV: ``t``, ``true_*``, ``<estimate>_*`` (world frame), ``<observer>_r<i>``; without the
    ``true_*`` columns for a result with no truth (``estimate`` from a test bed's log)."""
    s = result.scenario
    header, columns = ["t"], [result.t[:, None]]
    if "true_wrench" in result.signals:
        header += [f"true_{c}" for c in COMPONENTS]
        columns.append(result["true_wrench"])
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


OUTPUT_FILES = ("timeseries.csv", "metrics.json", "forces.png")  # what write_outputs writes


def write_outputs(result: SimulationResult, directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    write_timeseries(result, directory / "timeseries.csv")
    (directory / "metrics.json").write_text(json.dumps(compute_metrics(result), indent=2) + "\n")
    plot_forces(result, directory / "forces.png")
    return [directory / name for name in OUTPUT_FILES]
