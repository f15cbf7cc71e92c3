"""Command line: ``orbital-contact run SCENARIO.yaml --out DIR``.

Exit codes: 0 done, 2 bad scenario or arguments (nothing is written).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

from diagrams.scenario import ScenarioError, load_scenario


def _run(args) -> int:
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from diagrams.build import simulate
    from diagrams.outputs import compute_metrics, write_outputs

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"error: --out {out} exists and is not a directory", file=sys.stderr)
        return 2
    result = simulate(scenario)
    # Write everything next to the target, then move it in: an interrupted
    # run leaves no half-written files in DIR.
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        files = write_outputs(result, staging)
        out.mkdir(exist_ok=True)
        for f in files:
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    metrics = compute_metrics(result)
    if not args.quiet:
        for contact in metrics.get("detection", {}).get("contacts", []):
            delay = contact["delay_s"]
            print(f"  contact at {contact['start']:g} s: " + (f"detected after {1e3 * delay:.0f} ms" if delay is not None
                                                           else "not detected"))
        for contact in metrics.get("isolation", {}).get("contacts", []):
            if contact["status"] == "isolated":
                print(f"  isolated on {contact['link']} (true {contact['true_link']}), point error "
                      f"{100 * contact['point_error_m']:.1f} cm, force error {100 * contact['force_error_relative']:.1f}%")
            else:
                print(f"  isolation: {contact['status']}")
        print(f"simulated {scenario.duration:g} s in {result.wall_time:.2f} s wall "
              f"({scenario.duration / result.wall_time:.1f}x real time); wrote {out}/")
        for name, m in metrics["estimates"].items():
            if "force_rms_norm" in m:
                print(f"  {name:>24s}: force error RMS {m['force_rms_norm']:.4f} N during contact"
                      + (f", peak {m['peak_force_outside_contact']:.4f} N outside" if "peak_force_outside_contact" in m else ""))
    return 0


def _isolation_study(args) -> int:
    if args.cases < 1:
        print(f"error: --cases must be at least 1, got {args.cases}", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"error: --workers must be at least 1, got {args.workers}", file=sys.stderr)
        return 2
    from diagrams.isolation_study import run_study

    summary = run_study(args.cases, args.seed, Path(args.out), workers=args.workers, progress=not args.quiet)
    if not args.quiet:
        print(json.dumps(summary, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="orbital-contact",
        description="Contact observers for free-floating orbital robots (Cavenago et al. 2021).")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="simulate a scenario and write its time series, metrics and plot")
    run.add_argument("scenario", help="scenario YAML file")
    run.add_argument("--out", required=True, help="output directory")
    run.add_argument("--quiet", action="store_true", help="print nothing on success")
    run.set_defaults(handler=_run)
    study = commands.add_parser("isolation-study", help="isolation accuracy over random contacts (Sect. 5.2)")
    study.add_argument("--cases", type=int, required=True, help="number of random contacts")
    study.add_argument("--seed", type=int, default=0, help="seed of the whole study")
    study.add_argument("--out", required=True, help="output directory (cases.csv, summary.json, histogram.png)")
    study.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    study.add_argument("--quiet", action="store_true", help="no progress line or summary")
    study.set_defaults(handler=_isolation_study)
    args = parser.parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
