"""Measurement logs as CSV: one time column and named channels.

::

    # orbital-contact measurement log
    # attitude_filter_random_start: 0.12 -1.3 ...      (optional metadata, "# key: numbers")
    # initial.gyro: 1e-6 2e-6 0.0                      (optional: a channel's initial sample)
    t [s],joint_positions.joint_1 [rad],...,gyro.x [rad/s],...,star_tracker.w [1],...
    0.0,0.0,...
    0.005,...

- ``t [s]``: the sample time stamp, s (time zero: ``diagrams.logs.policies``);
- every other column is ``<channel>.<component> [<unit>]``: the channels, components and units
  of ``diagrams.logs.channels`` (joint components are the robot's joint names, in the robot's
  order; a unit other than the channel's is refused, naming the column);
- a row holds the channels sampled at its time: a channel's cells are all filled (``nan``
  allowed: held and flagged) or all empty (not sampled then; the star tracker and the camera
  have rows of their own at their rate). Half a channel filled is refused;
- a last line that does not end (a truncated file) or a row with fewer fields is refused,
  naming the line and its time;
- columns of channels the scenario does not read are ignored;
- metadata ``initial.<channel>``: the value the channel's sensor held before its update of
  t = 0 (``MeasurementLog.initial``); a recorded run writes them, and the converged filters'
  start draws (``*_random_start``).

The truth of a recorded run (``diagrams.logs.truth``) is a CSV of the same form without units:
``t`` and ``<signal>.<i>``.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from diagrams.logs.channels import ChannelSamples, LogError, MeasurementLog
from diagrams.logs.files import atomic_write

MAGIC = "# orbital-contact measurement log"


def write_csv_log(path, log: MeasurementLog, channels: list) -> None:
    """Write ``log``'s ``channels`` (``Channel``s, in this column order) to ``path`` (module doc)."""
    stamps = sorted({float(t) for c in channels for t in log.channels[c.name].stamps})
    row_of = {t: i for i, t in enumerate(stamps)}
    cells = [[repr(t)] + [""] * sum(c.size for c in channels) for t in stamps]
    column = 1
    header = ["t [s]"]
    for c in channels:
        samples = log.channels[c.name]
        header += [f"{c.name}.{component} [{c.unit}]" for component in c.components]
        for t, value in zip(samples.stamps, samples.values):
            cells[row_of[float(t)]][column:column + c.size] = [repr(float(v)) for v in value]
        column += c.size
    text = io.StringIO()
    text.write(MAGIC + "\n")
    for key, values in list(log.metadata.items()) + [(f"initial.{k}", v) for k, v in log.initial.items()]:
        text.write(f"# {key}: {' '.join(repr(float(v)) for v in values)}\n")
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(cells)
    atomic_write(path, text.getvalue())


def _parse_header(name: str, path) -> tuple[str, str, str]:
    """``<channel>.<component> [<unit>]`` -> (channel, component, unit)."""
    text = name.strip()
    unit = None
    if text.endswith("]") and "[" in text:
        text, unit = text[:text.rindex("[")].strip(), text[text.rindex("[") + 1:-1].strip()
    if "." not in text:
        raise LogError(f"{path}: column {name!r} is not <channel>.<component> [<unit>]")
    channel, component = text.split(".", 1)
    return channel, component, unit


def read_csv_raw(path) -> tuple[dict, dict]:
    """``({channel: (components, units, ChannelSamples)}, metadata)`` of a CSV log (module doc)."""
    try:
        text = open(path, newline="").read()
    except OSError as e:
        raise LogError(f"--log {path}: cannot be read ({e.strerror})") from None
    if not text.endswith("\n"):
        last = text.rsplit("\n", 1)[-1]
        raise LogError(f"{path}: its last line ({len(text.splitlines())}, t = {last.split(',')[0] or '?'} s) does "
                       f"not end: a truncated file")
    lines = text.split("\n")[:-1]
    metadata, start = {}, 0
    while start < len(lines) and lines[start].startswith("#"):
        if ":" in lines[start]:
            key, value = lines[start][1:].split(":", 1)
            try:
                metadata[key.strip()] = [float(v) for v in value.split()]
            except ValueError:
                pass  # a comment, not numbers
        start += 1
    rows = list(csv.reader(lines[start:]))
    if not rows:
        raise LogError(f"{path}: no header line (t [s], <channel>.<component> [<unit>], ...)")
    header = rows[0]
    if _parse_time_header(header[0]) is None:
        raise LogError(f"{path}: the first column is {header[0]!r}; a log's is 't [s]'")
    columns = {}  # channel -> [(component, unit, column)]
    for k, name in enumerate(header[1:], start=1):
        channel, component, unit = _parse_header(name, path)
        columns.setdefault(channel, []).append((component, unit, k))
    data = rows[1:]
    for i, row in enumerate(data):
        if len(row) != len(header):
            t = row[0] if row else "?"
            cut = header[len(row)] if len(row) < len(header) else None
            raise LogError(f"{path}: line {start + i + 2} (t = {t} s) has {len(row)} of {len(header)} fields"
                           + (f"; {_parse_header(cut, path)[0]} and the channels after it have no value" if cut
                              else "") + " (a truncated or corrupt file)")
    filled = np.array([[cell != "" and not cell.isspace() for cell in row] for row in data], dtype=bool)
    filled = filled.reshape(len(data), len(header))
    try:  # Python's float, as numpy's string arrays parse, at half their cost; no value is NaN
        numbers = np.array([[float(cell) if cell and not cell.isspace() else math.nan for cell in row]
                            for row in data], dtype=float).reshape(filled.shape)
    except ValueError:  # name the first cell that is not a number
        for i, row in enumerate(data):
            t = _number(row[0], "t", "?", path)
            for k, cell in enumerate(row[1:], start=1):
                if cell.strip():
                    _number(cell, header[k], t, path)
        raise
    if not filled[:, 0].all():
        i = int(np.flatnonzero(~filled[:, 0])[0])
        raise LogError(f"{path}: line {start + i + 2} has no time stamp")
    times = numbers[:, 0]
    out = {}
    for channel, cols in columns.items():
        idx = [k for _, _, k in cols]
        sampled, complete = filled[:, idx].any(axis=1), filled[:, idx].all(axis=1)
        partial = np.flatnonzero(sampled & ~complete)
        if len(partial):
            i = int(partial[0])
            empty = cols[int(np.flatnonzero(~filled[i, idx])[0])][0]
            raise LogError(f"{channel}.{empty}: no value at t = {times[i]:.9g} s while the channel's other "
                           f"components have one (a partial sample)")
        out[channel] = ([c for c, _, _ in cols], [u for _, u, _ in cols],
                        ChannelSamples(times[complete].copy(), numbers[np.ix_(complete, idx)]))
    return out, metadata


def _parse_time_header(name: str):
    text = name.replace(" ", "")
    return "s" if text in ("t[s]", "t") else None


def _number(cell: str, column: str, t, path) -> float:
    try:
        return float(cell)
    except ValueError:
        where = f"t = {t:.9g} s" if isinstance(t, float) and math.isfinite(t) else "its row"
        raise LogError(f"{column}: {cell!r} at {where} is not a number ({path})") from None


def read_csv_log(path, channels: list) -> MeasurementLog:
    """The ``channels`` (``Channel``s) of the CSV log at ``path``, checked against them
    (``diagrams.logs.reading.select_channels``)."""
    from diagrams.logs.reading import select_channels

    raw, metadata = read_csv_raw(path)
    return select_channels(str(path), raw, metadata, channels)
