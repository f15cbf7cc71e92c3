"""What a messy log is made into: one value per sample instant of each channel, or a refusal.

The observer stack runs on the scenario's sample grid ``t_k = k T`` (``T`` the channel's
nominal period: the sample period, or the star tracker's and camera's own). Each channel's
samples are put on its grid, defect by defect; the counts go into its health entry and every
refusal (``LogError``) is one line naming the channel and the time:

- time zero: the earliest stamp of the log, moved to the mean grid phase of the stamps of the
  fastest channels (so one early or late first stamp does not shift the grid);
- out-of-order stamps: **reordered** (sorted by stamp, counted as ``reordered``);
- duplicate stamps: the same values twice are **dropped** (``duplicates``); two different
  samples with one stamp are **refused**;
- jitter: each stamp is **resampled** to the nearest grid instant; two samples that land on one
  instant are spread to free neighbours (the nearer one keeps it). A jitter RMS above
  ``max_jitter_fraction`` of the period is **refused** (the stamps or the rate are wrong);
- a faster channel (median interval below 2/3 of the period): **resampled**, each instant
  takes the sample nearest to it (the rest counted as ``decimated``); a slower one (above 3/2
  of the period) is **refused**, naming its rate and the scenario's;
- dropped samples and NaN samples: **held and flagged** (``held``: the last good value is held,
  as a sampled sensor holds; the star tracker's and camera's sample time does not move, so the
  filters only predict, as in an outage); more than ``max_held_samples`` in a row is
  **refused**, naming the gap;
- the start: a first sample missing (up to ``max_held_samples``) takes the first good one;
- the end: a channel that stops more than ``max_held_samples`` before the scenario's
  ``duration`` is **refused** as truncated.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from diagrams.logs.channels import Channel, ChannelSamples, LogError


@dataclasses.dataclass
class ChannelGrid:
    """A channel on its grid: ``values`` (K, size) per instant ``k T``, ``fresh`` (K,) true where
    a sample of the log is new at that instant (false: held), its ``health`` counts, and
    ``initial`` (size): the value held before the update of t = 0 (the log's, else the first)."""

    channel: Channel
    values: np.ndarray
    fresh: np.ndarray
    health: dict
    initial: np.ndarray | None = None

    def __post_init__(self):
        if self.initial is None:
            self.initial = self.values[0]


def time_origin(channels: dict, specs: dict) -> float:
    """The log's time zero: its earliest stamp, moved to the median phase of all its stamps
    against each channel's grid (module doc)."""
    stamps = [s.stamps[np.isfinite(s.stamps)] for s in channels.values() if len(s.stamps)]
    if not stamps:
        raise LogError("the log holds no samples")
    t0 = min(float(s.min()) for s in stamps)
    # The mean grid phase, on the circle of each channel's period (a phase near half a period
    # must not average to zero), in units of the fastest period.
    T = min(specs[name].period for name in channels)
    d = np.concatenate([s.stamps[np.isfinite(s.stamps)] - t0 for name, s in channels.items()
                        if specs[name].period == T])
    phase = float(np.angle(np.mean(np.exp(2j * np.pi * d / T)))) * T / (2 * np.pi)
    return t0 + phase if abs(phase) > 1e-9 * T else t0


def grid_channel(channel: Channel, samples: ChannelSamples, t0: float, duration: float, max_held: int,
                 max_jitter_fraction: float, initial=None) -> ChannelGrid:
    """``samples`` of ``channel`` on its grid ``k T < duration`` (module doc; an update at the
    duration itself is not made by a run that ends there)."""
    name, T = channel.name, channel.period
    K = int(np.ceil(duration / T - 1e-9))  # the instants before the duration: the last update of a run
    stamps = np.asarray(samples.stamps, float) - t0
    values = np.asarray(samples.values, float).reshape(len(stamps), channel.size)
    if not np.isfinite(stamps).all():
        i = int(np.flatnonzero(~np.isfinite(stamps))[0])
        raise LogError(f"{name}: sample {i + 1} has no finite time stamp (after t = "
                       f"{stamps[:i][np.isfinite(stamps[:i])].max(initial=0.0):.6g} s)")
    health = {"samples": int(len(stamps)), "period_s": T, "reordered": int(np.count_nonzero(np.diff(stamps) < 0))}
    order = np.argsort(stamps, kind="stable")
    stamps, values = stamps[order], values[order]
    same = np.flatnonzero(np.diff(stamps) == 0)
    for i in same:
        a, b = values[i], values[i + 1]
        if not np.array_equal(a, b, equal_nan=True):
            raise LogError(f"{name}: two different samples stamped t = {stamps[i]:.9g} s")
    keep = np.ones(len(stamps), bool)
    keep[same + 1] = False
    health["duplicates"] = int(len(same))
    stamps, values = stamps[keep], values[keep]
    if len(stamps) < 2:
        raise LogError(f"{name}: {len(stamps)} sample(s) in the log; the scenario runs {duration:g} s at "
                       f"{1 / T:g} Hz")
    interval = float(np.median(np.diff(stamps)))
    health["rate_hz"] = 1.0 / interval if interval > 0 else None
    if interval > 1.5 * T:
        raise LogError(f"{name}: logged every {interval:.6g} s ({1 / interval:.4g} Hz) from t = {stamps[0]:.6g} s; "
                       f"the scenario samples it every {T:.6g} s ({1 / T:.4g} Hz): set the scenario's rate to the log's")
    good = np.isfinite(values).all(axis=1)
    health["nan_samples"] = int(np.count_nonzero(~good))
    slot = _assign_slots(stamps, T, faster=interval < T / 1.5)
    inside = (slot >= 0) & (slot < K)
    jitter = stamps[inside] - slot[inside] * T
    health["jitter_rms_s"] = float(np.sqrt(np.mean(jitter ** 2))) if len(jitter) else 0.0
    if health["jitter_rms_s"] > max_jitter_fraction * T:
        raise LogError(f"{name}: its stamps jitter {1e3 * health['jitter_rms_s']:.3g} ms RMS about the "
                       f"{1e3 * T:.4g} ms grid (more than {max_jitter_fraction:g} of a period) from t = "
                       f"{stamps[0]:.6g} s: wrong stamps, or a rate that is not the scenario's")
    health["decimated"] = int(np.count_nonzero(slot == -2))  # faster than the grid: not used
    use = inside & good
    grid = np.full((K, channel.size), np.nan)
    fresh = np.zeros(K, bool)
    grid[slot[use]] = values[use]
    fresh[slot[use]] = True
    _hold(name, grid, fresh, T, duration, max_held, health)
    if initial is not None and not np.isfinite(initial).all():
        initial = None  # a NaN initial sample: the first good one is held from the start
    return ChannelGrid(channel, grid, fresh, health, None if initial is None else np.asarray(initial, float))


def _assign_slots(stamps: np.ndarray, T: float, faster: bool) -> np.ndarray:
    """The grid instant of each (sorted) stamp; -2: not used (another sample is nearer to it)."""
    slot = np.rint(stamps / T).astype(np.int64)
    residual = lambda i, k: abs(stamps[i] - k * T)  # noqa: E731
    if faster:  # per instant, the nearest sample
        out = np.full(len(slot), -2, np.int64)
        best = {}
        for i, k in enumerate(slot):
            if k not in best or residual(i, k) < residual(best[k], k):
                best[k] = i
        for k, i in best.items():
            out[i] = k
        return out
    kept = []  # samples on the grid, in order
    for i in range(len(slot)):
        if not kept or slot[i] > slot[kept[-1]]:
            kept.append(i)
            continue
        p, k = kept[-1], slot[kept[-1]]
        # the previous sample back to k-1 if that is free, or this one on to k+1 (within a
        # period of its stamp): the move that costs the less
        back = len(kept) < 2 or slot[kept[-2]] < k - 1
        cost_back = residual(p, k - 1) - residual(p, k) if back else np.inf
        cost_on = residual(i, k + 1) - residual(i, slot[i]) if residual(i, k + 1) < T else np.inf
        if not (np.isfinite(cost_back) or np.isfinite(cost_on)):
            slot[i] = -2
            continue
        if cost_back <= cost_on:
            slot[p] = k - 1
            slot[i] = k
        else:
            slot[i] = k + 1
        kept.append(i)
    return slot


def _hold(name: str, grid: np.ndarray, fresh: np.ndarray, T: float, duration: float, max_held: int,
          health: dict) -> None:
    """Fill the instants without a sample with the last good one (the first good one before it),
    refusing a run of more than ``max_held`` of them (module doc)."""
    K = len(fresh)
    good = np.flatnonzero(fresh)
    if not len(good):
        raise LogError(f"{name}: no usable sample in [0, {duration:g}] s (all NaN, or stamped outside the run)")
    if good[0] > max_held:
        raise LogError(f"{name}: its first usable sample is at t = {good[0] * T:.6g} s; at most {max_held} "
                       f"missing samples are held (from t = 0)")
    if K - 1 - good[-1] > max_held:
        raise LogError(f"{name}: the log ends at t = {good[-1] * T:.6g} s, before the scenario's duration "
                       f"{duration:g} s (a truncated log?)")
    gaps = np.diff(good) - 1
    if len(gaps) and gaps.max() > max_held:
        j = int(np.argmax(gaps))
        raise LogError(f"{name}: no usable sample from t = {(good[j] + 1) * T:.6g} s to t = "
                       f"{(good[j + 1] - 1) * T:.6g} s ({int(gaps[j])} samples; at most {max_held} are held)")
    last = np.maximum.accumulate(np.where(fresh, np.arange(K), -1))
    last[last < 0] = good[0]
    grid[:] = grid[last]
    held = ~fresh
    health.update(slots=int(K), held=int(np.count_nonzero(held)),
                  max_consecutive_held=int(max(gaps.max(initial=0), good[0], K - 1 - good[-1])),
                  first_held_s=float(np.flatnonzero(held)[0] * T) if held.any() else None)
