"""The truth of a recorded run, in a file of its own: what a test bed's log does not have.

``run --record FILE`` writes it beside the log as ``<FILE stem>.truth.csv``: ``t`` (s, the
run's log times) and ``<signal>.<i>`` columns of the run's truth signals (``TRUTH_SIGNALS``:
the prescribed contact wrenches, the robot's state, the commanded and applied joint torques,
the true base velocity and attitude, the gyro's bias, the contact solver's forces). With it,
``estimate --truth`` writes the same truth-based errors as ``run``; without it none.
"""

from __future__ import annotations

import csv
import io

import numpy as np

from diagrams.logs.channels import LogError
from diagrams.logs.files import atomic_write

TRUTH_SIGNALS = ("true_wrench", "contact_wrenches", "robot_state", "joint_torques", "applied_joint_torques",
                 "true_base_linear_velocity", "true_base_attitude", "gyro_bias", "solver_wrench",
                 "solver_contact_point", "solver_impulse")


def truth_signals(result) -> dict:
    """The truth signals of a ``SimulationResult`` (``TRUTH_SIGNALS``, and the observers' ideal
    residuals ``*_truth`` / ``*_filtered_truth`` of a ground-truth run)."""
    return {name: value for name, value in result.signals.items()
            if name in TRUTH_SIGNALS or name.endswith("_truth")}


def truth_path(log_path) -> str:
    from pathlib import Path

    p = Path(log_path)
    return str(p.with_name(p.stem + ".truth.csv"))


def write_truth(path, t: np.ndarray, signals: dict) -> None:
    header = ["t"] + [f"{name}.{i}" for name, v in signals.items() for i in range(v.shape[1])]
    data = np.hstack([t[:, None]] + list(signals.values()))
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[repr(float(v)) for v in row] for row in data])
    atomic_write(path, text.getvalue())


def read_truth(path, t: np.ndarray) -> dict:
    """The truth signals at ``path``, which must be on the log times ``t`` of the estimate."""
    try:
        text = open(path, newline="").read()
    except OSError as e:
        raise LogError(f"--truth {path}: cannot be read ({e.strerror})") from None
    if not text.endswith("\n"):
        raise LogError(f"--truth {path}: its last line does not end: a truncated file")
    rows = list(csv.reader(text.splitlines()))
    header, data = rows[0], rows[1:]
    if header[0] != "t" or any(len(r) != len(header) for r in data):
        bad = next((i for i, r in enumerate(data) if len(r) != len(header)), None)
        raise LogError(f"--truth {path}: " + ("the first column is not t" if header[0] != "t" else
                                              f"line {bad + 2} has {len(data[bad])} of {len(header)} fields"))
    values = np.array(data, float)
    if values.shape[0] != len(t) or not np.array_equal(values[:, 0], t):
        k = next((i for i in range(min(len(t), len(values))) if values[i, 0] != t[i]), min(len(t), len(values)))
        at = f"t = {t[k]:.9g} s" if k < len(t) else "the end"
        raise LogError(f"--truth {path}: its times differ from the estimate's log times (every log_period "
                       f"from 0 to the duration) at {at}")
    out = {}
    for k, name in enumerate(header[1:], start=1):
        signal = name.rsplit(".", 1)[0]
        out.setdefault(signal, []).append(values[:, k])
    return {name: np.column_stack(cols) for name, cols in out.items()}
