"""Every logged signal of three scenarios, dumped from one checkout and compared on another.

    PYTHONPATH=BEFORE python benchmarks/signals_diff.py dump before.npz
    PYTHONPATH=AFTER python benchmarks/signals_diff.py compare before.npz

For performance work that must not change a number: the scenarios are
``paper_fig3_fig4.yaml``, its regression variant (``tests/test_regression.py``:
the bias-estimating velocity filter, cold starts) and ``paper_fig5.yaml``.
``compare`` prints each signal whose largest difference exceeds 1e-13 of its
peak magnitude, any difference in where the NaNs are, and the largest
relative change over all signals; it exits 1 when a signal is missing or
differs in shape or NaN pattern. Run it from a directory outside the
checkouts: ``python`` puts the working directory first on the path.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np


def scenarios():
    import diagrams
    from diagrams.config.loading import load_scenario

    root = Path(diagrams.__file__).resolve().parents[1] / "diagrams" / "scenarios"
    comparison = load_scenario(root / "paper_fig3_fig4.yaml")
    regression = dataclasses.replace(
        comparison,
        kalman_filter=dataclasses.replace(comparison.kalman_filter, model="bias_estimating", initialization="cold"),
        attitude_filter=dataclasses.replace(comparison.attitude_filter, initialization="cold"))
    return {"fig34": comparison, "regression": regression, "fig5": load_scenario(root / "paper_fig5.yaml")}


def signals() -> dict:
    from diagrams.build import simulate

    out = {}
    for tag, scenario in scenarios().items():
        result = simulate(scenario)
        out[f"{tag}/t"] = result.t
        out.update({f"{tag}/{name}": values for name, values in result.signals.items()})
    return out


def compare(reference: dict, signals_now: dict) -> bool:
    """Print the differences; False if a signal is missing or differs in shape or NaN pattern."""
    worst, same_layout = 0.0, True
    for name, expected in reference.items():
        got = signals_now.get(name)
        if got is None or got.shape != expected.shape:
            print(f"{name}: missing or of shape {None if got is None else got.shape}, expected {expected.shape}")
            same_layout = False
            continue
        if not np.array_equal(np.isnan(expected), np.isnan(got)):
            print(f"{name}: NaN at other samples")
            same_layout = False
        if expected.size == 0:
            continue
        peak = np.nanmax(np.abs(expected))
        change = np.nanmax(np.abs(expected - got))
        relative = change / peak if peak > 0 else change
        worst = max(worst, relative)
        if relative > 1e-13:
            print(f"{relative:.2e}  {name}")
    new = sorted(set(signals_now) - set(reference))
    if new:
        print("signals not in the reference:", ", ".join(new))
    print(f"largest relative change {worst:.3g}")
    return same_layout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("dump", "compare"))
    parser.add_argument("file", type=Path, help="the .npz to write (dump) or to compare with")
    args = parser.parse_args()
    if args.action == "compare" and not args.file.is_file():
        parser.error(f"file: no such reference {str(args.file)!r}")
    now = signals()
    if args.action == "dump":
        np.savez(args.file, **now)
        print(f"wrote {len(now)} signals to {args.file}")
        return
    with np.load(args.file) as stored:
        reference = {name: stored[name] for name in stored.files}
    sys.exit(0 if compare(reference, now) else 1)


if __name__ == "__main__":
    main()
