"""A clean recorded log made messy on purpose, as real logs are: for tests, notebooks, benchmarks.

``perturb_log(log, rng, jitter_s=..., drop_fraction=..., dropout=(start, end))``: Gaussian
jitter added to every stamp, a fraction of each channel's samples dropped (never its first),
and every channel's samples removed in a dropout window (s). Every random number comes from
``rng`` (seed it from the scenario's ``random_seed``). Returns the new log and, per channel,
the number of samples removed.
"""

from __future__ import annotations

import numpy as np

from diagrams.logs.channels import ChannelSamples, MeasurementLog


def perturb_log(log: MeasurementLog, rng: np.random.Generator, *, jitter_s: float = 0.0,
                drop_fraction: float = 0.0, dropout: tuple | None = None) -> tuple[MeasurementLog, dict]:
    out, removed = {}, {}
    for name, c in log.channels.items():
        keep = rng.random(len(c.stamps)) >= drop_fraction
        keep[0] = True
        if dropout is not None:
            keep &= ~((c.stamps >= dropout[0]) & (c.stamps < dropout[1]))
        out[name] = ChannelSamples(c.stamps[keep] + jitter_s * rng.standard_normal(int(keep.sum())), c.values[keep])
        removed[name] = int((~keep).sum())
    return MeasurementLog(log.path, out, dict(log.metadata), dict(log.initial)), removed
