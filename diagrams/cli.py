"""Command line: ``orbital-contact run | estimate | diagram | inspect | isolation-study | campaign | report | compile-kernels``.

Exit codes: 0 done, 1 a campaign finished but some of its cases raised
(they are stored with their errors), 2 bad scenario, campaign or arguments
(nothing is written), 3 a needed external program (Graphviz) is missing or
failed, the Dask scheduler cannot be reached or a campaign's worker process
died, 4 a run failed while simulating (one line on stderr; ``--debug`` for
the traceback), 130 interrupted (a campaign's finished cases are stored;
the same command completes it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ScenarioError



def _load(path, overrides=(), scenario_text=None):
    """The scenario at ``path`` with the ``--scenario-text`` snippet merged over it and then the
    ``--set`` overrides, or None after printing what is wrong."""
    from diagrams.config.loading import read_scenario_data, scenario_from_data
    from diagrams.config.paths import apply_overrides, merge_scenario_text

    try:
        if not overrides and scenario_text is None:
            return load_scenario(path)
        raw = read_scenario_data(path)
        if scenario_text is not None:
            raw = merge_scenario_text(raw, scenario_text)
        return apply_overrides(raw, overrides) if overrides else scenario_from_data(raw)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return None


def _print_model_notes(scenario) -> None:
    """For a model file: what loading it did, and the joint order the observers use."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    description = robot_description(scenario)
    if not description.is_file:
        return
    robot = shared_orbital_plant(description)[2]
    print(f"model {description.label}: joints in the observers' order: "
          + ", ".join(j.name() for j in robot.joints))
    for note in robot.notes:
        print(f"  note: {note}")


def _open_output_directory(args, kind: str, files):
    """``args.out`` as the ``OutputDirectory`` of a ``kind`` command of ``args.scenario``, opened;
    None after printing what is wrong. Checked and its staging directory made before the work:
    a directory that cannot be written, or holds the user's own files, costs nothing."""
    from diagrams.views.run_directory import OutputDirectory, OutputDirectoryError

    directory = OutputDirectory(Path(args.out), kind, files, command=["orbital-contact", *getattr(args, "argv", [])],
                                scenario=str(Path(args.scenario).resolve()))
    try:
        directory.open()
    except OutputDirectoryError as e:
        print(f"error: {e}", file=sys.stderr)
        return None
    return directory


def _run(args) -> int:
    scenario = _load(args.scenario, args.set, args.scenario_text)
    if scenario is None:
        return 2
    from diagrams.config.validation import run_warnings

    for line in run_warnings(scenario):  # said before the run: a huge or long one must not look hung
        print(f"warning: {line}", file=sys.stderr)
    from diagrams.build import simulate
    from diagrams.views.outputs import OUTPUT_FILES, compute_metrics, write_outputs
    from diagrams.views.summary import estimate_line, isolation_lines, listed_contact_line, listed_contacts

    if args.record is not None:
        from diagrams.logs.recording import check_record_path

        if args.html or args.meshcat:
            print("error: --record: not with --html or --meshcat (record the run, then view it)", file=sys.stderr)
            return 2
        try:
            check_record_path(args.record, scenario)
        except ScenarioError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    out = Path(args.out)
    run_files = OUTPUT_FILES + ("replay.html",)  # what a run writes, with --html
    directory = _open_output_directory(args, "run", run_files)
    if directory is None:
        return 2
    try:
        if not args.quiet:
            _print_model_notes(scenario)
        progress = not args.quiet and not args.meshcat
        meshcat = None
        if args.html or args.meshcat:
            from pydrake.systems.framework import DiagramBuilder

            from diagrams.build import add_scenario
            from diagrams.views.visualization import add_visualization, live_view_line, make_meshcat

            try:
                meshcat = make_meshcat(args.host)
            except RuntimeError as e:  # Drake: "Meshcat failed to open a websocket port."
                if args.host is None:
                    raise
                print(f"error: --host {args.host}: the view's server cannot listen there ({e}); give localhost, "
                      "an address of this machine, or '*' for every interface", file=sys.stderr)
                return 2
            builder = DiagramBuilder()
            built = add_scenario(builder, scenario)
            drawer = add_visualization(builder, built, meshcat)
            built.diagram = builder.Build()
            if args.meshcat:
                print(live_view_line(args.host, meshcat.port()), flush=True)
            if args.html:
                meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=bool(args.meshcat))
            result = simulate(scenario, built=built, target_realtime_rate=1.0 if args.meshcat else 0.0,
                              progress=progress)
        elif args.record is not None:
            from diagrams.logs.recording import record_run

            result, recorded, channels, robot = record_run(scenario, progress=progress)
        else:
            result = simulate(scenario, progress=progress)
        staging = directory.staging  # inside DIR: the moves below are renames on one file system
        files = write_outputs(result, staging)
        if args.html:
            from diagrams.views.visualization import force_scale, replay_html

            meshcat.StopRecording()
            meshcat.PublishRecording()
            (staging / "replay.html").write_text(
                replay_html(meshcat, scenario, force_scale(scenario), isolated_point=scenario.isolator is not None,
                            listed_contacts=drawer.listed_drawn))
            files.append(staging / "replay.html")
        if args.record is not None:  # each file whole or not at all, before the run's directory is
            from diagrams.logs.recording import write_log
            from diagrams.logs.truth import truth_path, truth_signals, write_truth

            write_log(args.record, recorded, channels, scenario, robot)
            write_truth(truth_path(args.record), result.t, truth_signals(result))
        # A previous run's files that this one does not write (replay.html without --html) go.
        directory.commit(files, obsolete=set(run_files) - {f.name for f in files})
    finally:
        directory.close()
    metrics = compute_metrics(result)
    for name, clamp in metrics["effort_limits"]["joints"].items():  # always said: it changes what the run means
        print(f"warning: the effort limit of {name} clamped its torque command from {clamp['first_s']:.3f} s "
              f"({100 * clamp['fraction']:.1f}% of the run); the torque sensors read the clamped torque",
              file=sys.stderr)
    if not args.quiet:
        for contact in metrics.get("detection", {}).get("contacts", []):
            delay, released = contact["delay_s"], contact.get("released_at")
            # A contact that begins while an earlier one holds the flag up cannot raise it again:
            # the isolator's change test takes it up (its line below), not the detector.
            missed = "flag already up (an earlier contact)" if contact.get("flag_up_at_start") else "not detected"
            print(f"  contact at {contact['start']:g} s: " + (f"detected after {1e3 * delay:.0f} ms" if delay is not None
                                                           else missed)
                  + (f", released at {released:.3f} s" if released is not None else ""))
        isolation = metrics.get("isolation")
        if isolation is not None:
            lines = isolation_lines(isolation)
            # The solver's contacts are not scenario contacts, so not in the count: its events below say them.
            for line in lines[:-1] if scenario.objects else lines:
                print(f"  {line}")
        for impact in metrics.get("impacts", []):  # Drake's contact solver's events
            ratios = ", ".join(f"{name} {o['angular_impulse_ratio']:.3f}" for name, o in impact["observers"].items()
                               if o["angular_impulse_ratio"] is not None)
            iso = impact.get("isolation")
            print(f"  solver contact at {impact['start']:.3f} s: {1e3 * impact['duration_s']:.0f} ms, peak "
                  f"{impact['peak_force_n']:.1f} N, impulse {sum(v * v for v in impact['impulse_ns']) ** 0.5:.3f} N s"
                  + (f"; angular impulse passed: {ratios}" if ratios else "")
                  + (f"; isolation {iso['status']} on {iso['body']} (solver: {iso['true_body']})"
                     + (f", {100 * iso['point_error_m']:.1f} cm" if iso.get("point_error_m") is not None else "")
                     if iso else ""))
        if scenario.objects and scenario.isolator is not None:
            # The solver's contacts on several bodies make one event above: the isolator's list says what it found.
            for contact in listed_contacts(result):
                print(f"  {listed_contact_line(contact)}")
        kalman = metrics.get("filters", {}).get("kalman_filter")
        if kalman is not None:
            jumps = (f", jumps at camera updates {1e3 * kalman['jump_median_m_s']:.2f} median / "
                     f"{1e3 * kalman['jump_p95_m_s']:.2f} p95 / {1e3 * kalman['jump_max_m_s']:.2f} max mm/s"
                     if kalman["camera_updates"] else ", no camera update")
            print(f"  velocity filter ({kalman['model']}, {kalman['initialization']}): error "
                  f"{1e3 * kalman['velocity_error_rms_m_s']:.2f} mm/s RMS per axis (its sigma "
                  f"{1e3 * kalman['velocity_sigma_m_s']:.2f}), NEES {kalman['nees_mean']:.1f}{jumps}")
        print(f"simulated {scenario.duration:g} s in {result.wall_time:.2f} s wall "
              f"({scenario.duration / result.wall_time:.1f}x real time); wrote {out}/")
        if args.record is not None:
            from diagrams.logs.truth import truth_path

            print(f"recorded the measurements to {args.record}, the truth to {truth_path(args.record)}")
        for name, m in metrics["estimates"].items():
            line = estimate_line(name, m)
            if line is not None:
                print(f"  {line}")
    return 0


def _estimate(args) -> int:
    """``estimate``: the scenario's observer stack on a recorded log (``diagrams.logs``)."""
    scenario = _load(args.scenario, args.set, args.scenario_text)
    if scenario is None:
        return 2
    from diagrams.logs.estimate import estimate_from_log
    from diagrams.logs.outputs import write_log_outputs
    from diagrams.logs.truth import truth_path
    from diagrams.views.outputs import OUTPUT_FILES
    from diagrams.views.summary import estimate_line, listed_contact_line

    truth = args.truth
    if truth is None and not args.no_truth and Path(truth_path(args.log)).is_file():
        truth = truth_path(args.log)
    estimate_files = OUTPUT_FILES + ("replay.html",)  # with --html
    directory = _open_output_directory(args, "estimate", estimate_files)
    if directory is None:
        return 2
    try:
        visualize, drawn = None, {}
        if args.html:
            from diagrams.logs.replay import add_log_visualization
            from diagrams.views.visualization import make_meshcat

            meshcat = make_meshcat()

            def visualize(builder, built):
                drawn["drawer"] = add_log_visualization(builder, built, meshcat)
                meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=False)
        try:
            result, health = estimate_from_log(scenario, args.log, truth, visualize)
        except ScenarioError as e:  # LogError: one line naming the channel and the time
            print(f"error: {e}", file=sys.stderr)
            return 2
        files, metrics = write_log_outputs(result, health, directory.staging, args.log, truth)
        if args.html:
            from diagrams.logs.replay import log_replay_html

            meshcat.StopRecording()
            meshcat.PublishRecording()
            (directory.staging / "replay.html").write_text(
                log_replay_html(meshcat, scenario, drawn["drawer"].listed_drawn))
            files.append(directory.staging / "replay.html")
        directory.commit(files, obsolete=set(estimate_files) - {f.name for f in files})
    finally:
        directory.close()
    if not args.quiet:
        for name, h in health.items():
            flags = [f"{h[k]} {k.replace('_', ' ')}" for k in ("held", "nan_samples", "duplicates", "reordered",
                                                                "decimated") if h.get(k)]
            if h["jitter_rms_s"] > 1e-6:  # above the rounding of stamps in ns
                flags.append(f"stamp jitter {1e3 * h['jitter_rms_s']:.3g} ms RMS")
            if flags:
                print(f"  log {name}: " + ", ".join(flags))
        for d in metrics.get("detection", {}).get("detections", []):
            print(f"  detected at {d['detected_at']:.3f} s" + (f", released at {d['released_at']:.3f} s"
                                                                if d["released_at"] is not None else ""))
        for contact in metrics.get("detection", {}).get("contacts", []):
            print(f"  contact at {contact['start']:g} s: " + (f"detected after {1e3 * contact['delay_s']:.0f} ms"
                                                           if contact["delay_s"] is not None else "not detected"))
        if scenario.isolator is not None:
            from diagrams.views.summary import listed_contacts

            for contact in listed_contacts(result):
                print(f"  {listed_contact_line(contact)}")
        if truth is not None:
            for name, m in metrics["estimates"].items():
                line = estimate_line(name, m)
                if line is not None:
                    print(f"  {line}")
        print(f"estimated {scenario.duration:g} s of log in {result.wall_time:.2f} s wall "
              f"({scenario.duration / result.wall_time:.1f}x real time)"
              + (f", truth from {truth}" if truth else ", no truth") + f"; wrote {args.out}/")
    return 0


def _diagram(args) -> int:
    scenario = _load(args.scenario, args.set, args.scenario_text)
    if scenario is None:
        return 2
    dot = shutil.which("dot")
    if dot is None:
        print("error: the diagram picture needs Graphviz's `dot` program, which is not installed "
              "(Debian/Ubuntu: apt-get install graphviz; macOS: brew install graphviz)", file=sys.stderr)
        return 3
    from diagrams.build import build_diagram

    graph = build_diagram(scenario).diagram.GetGraphvizString(max_depth=1)
    out = Path(args.out)
    fmt = out.suffix.lstrip(".") or "svg"
    proc = subprocess.run([dot, f"-T{fmt}", "-o", str(out)], input=graph, text=True, capture_output=True)
    if proc.returncode != 0:
        print(f"error: dot failed: {proc.stderr.strip()}", file=sys.stderr)
        return 3
    if not args.quiet:
        print(f"wrote {out}")
    return 0


def _inspect(args) -> int:
    scenario = _load(args.scenario, args.set, args.scenario_text)
    if scenario is None:
        return 2
    from diagrams.views.inspect import format_report, inspect_scenario

    report = inspect_scenario(scenario)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(format_report(report))
    return 0


# What isolation-study writes into its --out: the campaign store (sqlite's WAL files beside it, the
# run's lock file) and run_study's tables and plots.
STUDY_FILES = ("results.sqlite", "results.sqlite-wal", "results.sqlite-shm", "results.sqlite-journal", "results.lock",
               "cases.csv", "summary.json", "histogram.png", "scatter.png")


def _isolation_study(args) -> int:
    if args.cases < 1:
        print(f"error: --cases must be at least 1, got {args.cases}", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"error: --workers must be at least 1, got {args.workers}", file=sys.stderr)
        return 2
    from diagrams.campaigns.isolation_study import ARRIVALS, CONTACT_COUNTS, run_study, study_campaign

    # read here rather than by argparse: a bad value is one line naming the allowed ones
    if args.contacts not in [str(n) for n in CONTACT_COUNTS]:
        print(f"error: --contacts must be one of {', '.join(map(str, CONTACT_COUNTS))}, got {args.contacts!r}",
              file=sys.stderr)
        return 2
    if args.scenario is not None and args.arrival is not None:
        print("error: --arrival: with SCENARIO the contacts arrive at the times of its own contacts; "
              "leave --arrival out", file=sys.stderr)
        return 2
    arrival = args.arrival or "sequential"
    if arrival not in ARRIVALS:
        print(f"error: --arrival must be one of {', '.join(ARRIVALS)}, got {arrival!r}", file=sys.stderr)
        return 2
    try:
        noise_scale = float(args.noise_scale)
    except ValueError:
        noise_scale = math.nan
    if not (math.isfinite(noise_scale) and noise_scale > 0):
        print(f"error: --noise-scale must be a positive number (a factor on every sensor noise sigma), "
              f"got {args.noise_scale!r}", file=sys.stderr)
        return 2
    if args.scenario is not None:  # its set-up and robot checked before anything is written
        from diagrams.config.scenario import ScenarioError

        try:
            study_campaign(1, args.seed, int(args.contacts), arrival, noise_scale, Path(args.scenario))
        except ScenarioError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    from diagrams.views.run_directory import OutputDirectory, OutputDirectoryError

    # Checked before any case runs; the marker goes in before the store, so a study killed
    # midway leaves a directory the same command resumes.
    directory = OutputDirectory(args.out, "isolation-study", STUDY_FILES,
                                command=["orbital-contact", *getattr(args, "argv", [])])
    try:
        directory.open()
    except OutputDirectoryError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        directory.commit()
        summary = run_study(args.cases, args.seed, Path(args.out), workers=args.workers, progress=not args.quiet,
                            keep_old_cases=args.keep_old_cases, contacts=int(args.contacts), arrival=arrival,
                            noise_scale=noise_scale, scenario=Path(args.scenario) if args.scenario else None)
    except ValueError as e:  # cases of other code in the store
        directory.discard_marker()
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BaseException:
        directory.discard_marker()
        raise
    finally:
        directory.close()
    if not args.quiet:
        print(json.dumps(summary, indent=2))
    return 0


def _campaign(args) -> int:
    from diagrams.campaigns.campaign import CampaignError, load_campaign

    if args.workers is not None and args.workers < 1:
        print(f"error: --workers must be at least 1, got {args.workers}", file=sys.stderr)
        return 2
    try:
        loaded = load_campaign(args.campaign)
    except CampaignError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"error: --out {out} exists and is not a directory", file=sys.stderr)
        return 2
    kind = args.executor or loaded.campaign.executor.kind
    if kind == "dask" and not (args.address or loaded.campaign.executor.address):
        print("error: --executor dask needs --address (or executor.address in the campaign file)", file=sys.stderr)
        return 2
    from concurrent.futures.process import BrokenProcessPool

    from diagrams.campaigns.runner import run_campaign

    import sqlite3

    try:
        run = run_campaign(loaded, out, executor=args.executor, workers=args.workers, address=args.address,
                           progress=not args.quiet, retry_errors=args.retry_errors,
                           keep_old_cases=args.keep_old_cases)
    except ValueError as e:  # the store holds another campaign, or cases of other code
        print(f"error: {e}", file=sys.stderr)
        return 2
    except sqlite3.OperationalError as e:
        if "locked" not in str(e):
            raise
        print(f"error: {out}/results.sqlite is in use by another campaign run; wait for it to finish or choose "
              f"another --out (no stored case is lost)", file=sys.stderr)
        return 2
    except BrokenProcessPool as e:  # a worker process died (killed, out of memory, a crash in Drake)
        print(f"error: a worker process died ({e}); the finished cases are stored in {out}/results.sqlite, "
              "run the same command again to go on", file=sys.stderr)
        return 3
    except OSError as e:  # the Dask scheduler cannot be reached
        print(f"error: {e}", file=sys.stderr)
        return 3
    if run.interrupted:
        print(f"interrupted: {run.skipped + run.ran} of {run.total} cases stored in {out}/results.sqlite; "
              "run the same command again to finish", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"{run.total} cases: {run.skipped} already stored, {run.ran} run in {run.wall_time_s:.1f} s"
              f" ({run.errors} raised); results in {out}/results.sqlite")
    from diagrams.campaigns.store import ResultsStore

    with ResultsStore(out) as store:
        errors = sum(r["status"] != "ok" for r in store.cases())
    if errors:
        print(f"warning: {errors} stored cases raised; see `orbital-contact report {out}` (errors.csv)",
              file=sys.stderr)
        return 1
    return 0


def _report(args) -> int:
    from diagrams.campaigns.report import write_report
    from diagrams.views.run_directory import OutputDirectoryError, check_writable

    directory = Path(args.directory)
    if directory.is_dir():  # a missing one is write_report's FileNotFoundError below
        try:  # before loading the results: a read-only directory is one line, not a failure after the work
            check_writable(directory, "DIRECTORY")
        except OutputDirectoryError as e:
            print(f"error: report {e}", file=sys.stderr)
            return 2
    try:
        files = write_report(directory)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if not args.quiet:
        print("wrote " + ", ".join(str(f) for f in files))
    return 0


def kernel_warm_up_scenario():
    """A 50 ms run through every compiled kernel (``observers.kernels``; the sensors' and controllers' in
    ``diagrams.systems``) with the argument types of a real run.

    Both observers and estimates from all and decoupled residuals in both
    coordinates and a force-only one, with the paper's sensors and both
    filters: what a first run of the shipped scenarios compiles
    (``tests/test_kernels.py`` checks it on the comparison).
    """
    import dataclasses

    from diagrams.config.scenario import EstimateConfig
    from diagrams.systems.sensors import SENSOR_PRESETS

    smoke = load_scenario(Path(__file__).resolve().parent / "scenarios" / "smoke.yaml")
    estimates = [EstimateConfig(name=f"{observer[0]}j_{residuals}", observer=observer, residuals=residuals)
                 for observer in ("base_joints", "centroid_joints") for residuals in ("all", "decoupled")]
    estimates.append(EstimateConfig(name="cj_force", observer="centroid_joints", force_only=True))
    return dataclasses.replace(smoke, duration=0.05, contacts=[], estimates=estimates, sensors="paper",
                               sensor_parameters=SENSOR_PRESETS["paper"](), base_velocity="kalman",
                               attitude="mekf")


def _warm_up_one_by_one(scenario) -> None:
    """The kernels that a sample's single ``stack_terms`` call fuses, called one by one as blocks
    without a shared workspace (and the isolator) call them: ``M`` asked for before ``dM/dq``, then
    ``configuration_terms``, the centroidal terms, contact maps and their pseudo-inverses (the run
    compiles only the fused one)."""
    import numpy as np

    import observers.kernels as kernels
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import make_orbital_plant
    from observers import FreeFloatingDynamics
    from observers.dynamics import contact_map
    from observers.momentum.wrench_estimator import ROUND_OFF

    dynamics = FreeFloatingDynamics(*make_orbital_plant(robot_description(scenario)))
    workspace, q = dynamics.new_workspace(), np.zeros(dynamics.n)
    dynamics.mass_matrix(q, workspace)
    dynamics.mass_matrix_and_derivatives(q, workspace)
    workspace, body = dynamics.new_workspace(), dynamics.robot.joints[-1].child_body()
    dynamics.centroidal(q, True, workspace)
    for coordinates in ("base_joints", "centroid_joints"):
        kernels.pseudo_inverse(contact_map(dynamics, q, body, np.zeros(3), coordinates, workspace), 3, 6, ROUND_OFF)


def _warm_up_mesh_queries() -> None:
    """A closest-point query on a triangle mesh (``kernels.closest_faces``): what isolation on a
    model file's collision meshes compiles."""
    import numpy as np

    from observers.contacts.geometry import Shape, TriangleMesh, closest_surface_point

    vertices = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    closest_surface_point(np.full((1, 3), 2.0), Shape("mesh", mesh=TriangleMesh(vertices, faces, "warm-up cube")))


def _warm_up_isolation(scenario) -> None:
    """One surface search with a known contact held and one two-at-once fit, on the primitives of the
    scenario's robot: the compiled body search, grid scoring, pair descent and pair line seeds
    (``observers.contacts.isolation_kernels``)."""
    import numpy as np

    from diagrams.campaigns.surface_contacts import study_locator
    from diagrams.config.resolve import robot_description
    from observers.contacts.isolation import KnownContact
    from observers.dynamics import contact_map

    locator = study_locator(robot_description(scenario))
    q = np.zeros(locator.dynamics.n)
    body = len(locator.bodies) - 1
    residuals = contact_map(locator.dynamics, q, locator.bodies[body], np.zeros(3), locator.coordinates) @ \
        np.r_[1.0, 2.0, 3.0, 0.0, 0.0, 0.0]
    locator.isolate(residuals, q, 1e-4 * np.eye(locator.m), known=(KnownContact(body, np.zeros(3)),))
    locator.isolate_pair(residuals, q, 1e-4 * np.eye(locator.rows_count("all")))  # the pair descent, line seeds


def _compile_kernels(args) -> int:
    import time

    import observers.kernels as kernels
    from diagrams.build import simulate

    if not kernels.compiled():
        print(f"kernels: ORBITAL_CONTACT_KERNELS={kernels.BACKEND}, nothing to compile")
        return 0
    start = time.perf_counter()
    scenario = kernel_warm_up_scenario()
    simulate(scenario)
    _warm_up_one_by_one(scenario)
    _warm_up_mesh_queries()
    _warm_up_isolation(scenario)
    if not args.quiet:
        print(f"kernels compiled and cached (numba, {time.perf_counter() - start:.1f} s; "
              f"once per installation and change of a kernel)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="orbital-contact",
        description="Contact observers for free-floating orbital robots (Cavenago et al. 2021).")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="simulate a scenario and write its time series, metrics and plot")
    run.add_argument("scenario", help="scenario YAML file")
    run.add_argument("--out", required=True, help="output directory")
    run.add_argument("--quiet", action="store_true", help="print nothing on success, and no progress bar")
    run.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                     help="override a scenario field, checked like the file: --set random_seed=3 "
                          "--set 'observers[1].gains.joints=50' (repeatable; VALUE in YAML)")
    run.add_argument("--scenario-text", default=None, metavar="YAML",
                     help="a YAML mapping merged over the file before --set, as Drake's hardware_sim: "
                          "--scenario-text '{random_seed: 3, sensors: paper}' (mappings merge, lists replace)")
    run.add_argument("--html", action="store_true",
                     help="also write DIR/replay.html, a self-contained 3D replay; to record it, a Meshcat server "
                          "listens on a free local TCP port (localhost, or --host) while the run goes, and "
                          "closes when it ends")
    run.add_argument("--meshcat", action="store_true",
                     help="serve a live 3D view while the run goes (real time); prints the URL")
    run.add_argument("--host", default=None,
                     help="interface the Meshcat server of --meshcat or --html binds to (default: localhost "
                          "only; '*' for every interface: open to the network, the URLs of this machine's "
                          "addresses are printed)")
    run.add_argument("--record", default=None, metavar="FILE",
                     help="also write the sampled measurements the observer stack read to FILE (.csv, or .mcap "
                          "with the [logs] extra) and the run's truth to FILE's stem + .truth.csv, for "
                          "`orbital-contact estimate`")
    run.set_defaults(handler=_run)
    estimate = commands.add_parser(
        "estimate", help="run a scenario's filters, observers, estimates, detector and isolator on a recorded log",
        description="Run the scenario's filters, observers, wrench estimates, contact detector and isolator on the "
                    "measurements of a recorded log instead of a simulated plant, and write the same timeseries.csv, "
                    "metrics.json and forces.png as `run`. The log is CSV (a time column `t [s]` and columns "
                    "`<channel>.<component> [<unit>]`) or MCAP of ROS 2 messages (sensor_msgs/JointState, "
                    "sensor_msgs/Imu, geometry_msgs/PoseStamped, geometry_msgs/WrenchStamped, geometry_msgs/TwistStamped; "
                    "topics from the "
                    "scenario's recorded_log.topics; needs the [logs] extra). The channels the scenario reads, their "
                    "units and the policies for messy logs (jitter, drops, duplicates, rates, gaps, NaN) are in the "
                    "docstrings of diagrams.logs.channels and diagrams.logs.policies. A log that cannot be used "
                    "exits 2 with one line naming the channel and the time, and writes nothing.")
    estimate.add_argument("scenario", help="scenario YAML file (the robot, sensors, filters and observer stack)")
    estimate.add_argument("--log", required=True, metavar="FILE", help="the recorded log (.csv or .mcap)")
    estimate.add_argument("--out", required=True, help="output directory")
    estimate.add_argument("--truth", default=None, metavar="FILE",
                          help="a recorded run's truth (default: the log's stem + .truth.csv if it exists): "
                               "the truth-based errors of `run` in metrics.json")
    estimate.add_argument("--no-truth", action="store_true", help="ignore a truth file beside the log")
    estimate.add_argument("--html", action="store_true",
                          help="also write DIR/replay.html: the robot as measured, the estimates and the isolation in "
                               "3D (a Meshcat server listens on a free local TCP port while it runs)")
    estimate.add_argument("--quiet", action="store_true", help="print nothing on success")
    estimate.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="as for run")
    estimate.add_argument("--scenario-text", default=None, metavar="YAML", help="as for run")
    estimate.set_defaults(handler=_estimate)
    diagram = commands.add_parser("diagram", help="draw the scenario's block diagram (needs Graphviz)")
    diagram.add_argument("scenario", help="scenario YAML file")
    diagram.add_argument("--out", required=True, help="picture file, format from its suffix (.svg, .png, .pdf)")
    diagram.add_argument("--quiet", action="store_true")
    diagram.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="as for run")
    diagram.add_argument("--scenario-text", default=None, metavar="YAML", help="as for run")
    diagram.set_defaults(handler=_diagram)
    inspect = commands.add_parser("inspect", help="the robot, and the rank and condition of the isolation and "
                                                  "estimate maps at the initial angles: what a run can observe")
    inspect.add_argument("scenario", help="scenario YAML file")
    inspect.add_argument("--json", default=None, metavar="FILE", help="also write the report as JSON")
    inspect.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="as for run")
    inspect.add_argument("--scenario-text", default=None, metavar="YAML", help="as for run")
    inspect.set_defaults(handler=_inspect)
    study = commands.add_parser("isolation-study", help="isolation accuracy over random contacts (Sect. 5.2)")
    study.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO",
                       help="a scenario whose robot and set-up (sensors, filters, observer, detector, isolator, "
                            "its contacts' timing and force magnitude) the study uses (default: the paper robot's)")
    study.add_argument("--cases", type=int, required=True, help="number of cases (random contacts, or sets of them)")
    study.add_argument("--contacts", default="1", metavar="1|2|3",
                       help="contacts per case, each on a body of its own (default 1)")
    study.add_argument("--arrival", default=None, metavar="sequential|simultaneous",
                       help="several contacts: one every 0.8 s while the earlier ones go on, or all at once "
                            "(default sequential)")
    study.add_argument("--noise-scale", default="1", metavar="X",
                       help="multiplies every sensor noise standard deviation (> 0; default 1: the paper's)")
    study.add_argument("--seed", type=int, default=0, help="seed of the whole study")
    study.add_argument("--out", required=True, help="output directory (cases.csv, summary.json, histogram.png)")
    study.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    study.add_argument("--quiet", action="store_true", help="no progress line or summary")
    study.add_argument("--keep-old-cases", action="store_true",
                       help="resume even if stored cases were computed by another code version")
    study.set_defaults(handler=_isolation_study)
    campaign = commands.add_parser("campaign", help="run a campaign of many cases; results in DIR/results.sqlite")
    campaign.add_argument("campaign", help="campaign YAML file")
    campaign.add_argument("--out", required=True, help="output directory (results.sqlite; rerun to resume)")
    campaign.add_argument("--executor", choices=("local", "dask"), default=None,
                          help="override the campaign file's executor")
    campaign.add_argument("--workers", type=int, default=None, help="local processes (default: every core)")
    campaign.add_argument("--address", default=None, help="dask scheduler address, e.g. tcp://127.0.0.1:8786")
    campaign.add_argument("--retry-errors", action="store_true", help="run again the stored cases that raised")
    campaign.add_argument("--keep-old-cases", action="store_true",
                          help="resume even if stored cases were computed by another code version")
    campaign.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    campaign.set_defaults(handler=_campaign)
    report = commands.add_parser("report", help="summary tables (CSV, JSON) and plots (PNG) of a campaign's results")
    report.add_argument("directory", help="the campaign's --out directory")
    report.add_argument("--quiet", action="store_true")
    report.set_defaults(handler=_report)
    warm = commands.add_parser("compile-kernels", help="compile the numba kernels into their cache "
                                                      "(make does it; else the first run does, once)")
    warm.add_argument("--quiet", action="store_true")
    warm.set_defaults(handler=_compile_kernels)
    parser.add_argument("--debug", action="store_true", help="a failure prints its Python traceback")
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command, recorded in an output's marker
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a failure while running: one line, unless asked for the traceback
        if args.debug:
            raise
        print(f"error: {args.command} failed: {type(e).__name__}: {e} (--debug for the traceback)", file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
