"""Campaigns: many runs of one base scenario with some of its fields varied.

A campaign file (YAML, checked by the same schema walker as scenarios, so
a mistake is a ``CampaignError`` naming the field) gives

- ``scenario``: the base scenario file, relative to the campaign file;
- ``parameters``: scenario fields to vary, each by a dotted path
  (``observers[0].gains.force``, ``random_seed``, ``contacts[0].body``;
  ``paths`` sets several fields to the same value; ``scale: true``
  multiplies the base's value instead, e.g. noise scale factors). A
  parameter with ``values`` or ``range`` is a grid axis; one with
  ``distribution`` is drawn at random for every sample;
- ``samples``: random samples per grid point (default 1);
- ``seed``: the campaign seed, 0 to ``SEED_MAX`` (2**32 - 1, the range of a
  scenario's ``random_seed`` too); ``metrics``: paths into the metrics of
  ``diagrams.views.outputs.compute_metrics`` to keep; ``executor``; ``plots``.

Cases are the grid (first parameter slowest) times the samples (fastest).
Sample ``k`` draws its random values, and the scenario's ``random_seed``
unless that is a parameter, from ``SeedSequence(seed, spawn_key=(k,))``:
every grid point sees the same ``samples`` draws, so comparisons across the
grid are paired (common random numbers), and each case is a deterministic
function of the campaign file. A case is identified by the hash of its
scenario and its metric list (``Case.case_id``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import typing
from pathlib import Path

import numpy as np

from diagrams.config.data import build_data, check_data
from diagrams.config.loading import load_scenario, read_scenario_data, read_yaml, scenario_from_data
from diagrams.config.scenario import SEED_MAX, ContactConfig, Scenario, ScenarioError
from diagrams.config.paths import check_scenario_path, format_path, parse_path, set_path
from diagrams.config.resolve import robot_description


class CampaignError(ScenarioError):
    """A campaign that cannot be run; the message names the field."""


@dataclasses.dataclass
class RangeConfig:
    """``num`` grid values from ``start`` to ``stop`` (both included), evenly or log spaced."""

    start: float = 0.0
    stop: float = 0.0
    num: int = 0
    scale: str = "linear"  # linear | log


@dataclasses.dataclass
class DistributionConfig:
    """A random draw per sample.

    ``uniform {low, high}``, ``log_uniform {low, high}`` (log of the value
    uniform), ``normal {mean, std}`` (``mean`` a number or a list: a vector
    with independent components), ``choice {values}``, ``integer {low, high}``
    (both included), ``surface_contact {links, force_low, force_high,
    max_tilt_deg}``: a contact mapping (a body of ``links``, which may name
    the base, a point on its exposed collision surface at the sample's joint
    angles, world-frame force of norm in ``[force_low, force_high]`` pushing
    into the surface), the isolation study's contact
    (``diagrams.campaigns.surface_contacts.surface_contact``); ``distinct_from``: paths of
    contacts of the same case (``contacts[0]``, set by earlier parameters or the base) whose
    bodies the draw avoids, so that several random contacts of a case are on distinct bodies;
    ``object_impact {links, mass_low, mass_high, speed_low, speed_high, arrival_s, max_tilt_deg}``:
    an object mapping for ``objects[i]`` (the base scenario's first object, moved): aimed at a
    point drawn as ``surface_contact`` draws it, on a line within ``max_tilt_deg`` of the inward
    normal, starting so that it reaches the surface at about ``arrival_s``, with a uniform mass
    and speed and a slow random tumble (``diagrams.campaigns.surface_contacts.object_impact``).
    """

    kind: str = ""
    low: typing.Optional[float] = None
    high: typing.Optional[float] = None
    mean: typing.Any = None
    std: typing.Optional[float] = None
    values: typing.List[typing.Any] = dataclasses.field(default_factory=list)
    links: typing.List[str] = dataclasses.field(default_factory=list)
    force_low: float = 5.0  # N
    force_high: float = 20.0  # N
    max_tilt_deg: float = 60.0
    # surface_contact: contacts of the case (paths, e.g. contacts[0]) whose bodies it must not draw
    distinct_from: typing.List[str] = dataclasses.field(default_factory=list)
    # object_impact: mass (kg), speed (m/s), and when it reaches the surface (s: the start's gap
    # is the speed times this)
    mass_low: float = 10.0
    mass_high: float = 20.0
    speed_low: float = 0.05
    speed_high: float = 0.15
    arrival_s: float = 2.5


@dataclasses.dataclass
class ParameterConfig:
    name: str = ""  # column name in the results and plots; default the first path
    path: str = ""
    paths: typing.List[str] = dataclasses.field(default_factory=list)  # several fields, one value
    values: typing.Optional[typing.List[typing.Any]] = None
    range: typing.Optional[RangeConfig] = None
    distribution: typing.Optional[DistributionConfig] = None
    # true: the value multiplies the base scenario's value at each path (a
    # number or a list of numbers), e.g. noise scale factors on sensor sigmas
    scale: bool = False

    def targets(self) -> list[str]:
        return ([self.path] if self.path else []) + list(self.paths)

    @property
    def column(self) -> str:
        """The column name of this parameter: ``name``, or its first path."""
        return self.name or self.targets()[0]

    @property
    def is_grid(self) -> bool:
        return self.distribution is None


@dataclasses.dataclass
class ExecutorConfig:
    kind: str = "local"  # local | dask
    workers: int = 0  # local: processes; 0 = every core
    address: str = ""  # dask: the scheduler, e.g. tcp://127.0.0.1:8786


@dataclasses.dataclass
class PlotConfig:
    """A figure of ``orbital-contact report`` (``diagrams.campaigns.plots``).

    ``versus``: the mean (and standard deviation) of each metric in ``y``
    against the parameter ``x``, one line per value of the parameter
    ``group``. ``roc``: detection rate (metric ``detected`` not null) and
    false-alarm rate (metric ``false_alarms`` > 0) over the values of the
    parameter ``x`` (the threshold), one curve per ``group``.
    ``isolation``: the isolation study's histograms and scatter.
    ``scatter``: each metric of ``y`` against the metric ``x``, one point per
    grid point (mean, with standard-deviation bars), a marker per value of
    the parameter ``group``; ``x_span`` ``[low, high]`` shades a range of ``x``
    (labelled ``x_span_label``). ``cases``: the same with one point per case
    (a Monte Carlo campaign's cloud).
    """

    kind: str = ""
    name: str = ""  # file name without .png
    x: str = ""
    y: typing.List[str] = dataclasses.field(default_factory=list)
    group: str = ""
    log_x: bool = False
    log_y: bool = False
    detected: str = ""
    false_alarms: str = ""
    title: str = ""
    x_span: typing.List[float] = dataclasses.field(default_factory=list)
    x_span_label: str = ""


@dataclasses.dataclass
class Campaign:
    """A campaign file. ``seed``: 0 to ``SEED_MAX`` (2**32 - 1), the one range of seeds, the
    scenario's ``random_seed`` too (a parameter that sets it is held to it at load); sample
    ``k`` draws from ``SeedSequence(seed, spawn_key=(k,))``, and its scenario's seed from that
    below 2**31 - 1."""

    name: str = ""
    description: str = ""
    scenario: str = ""  # base scenario file, relative to the campaign file
    seed: int = 0
    samples: int = 1
    parameters: typing.List[ParameterConfig] = dataclasses.field(default_factory=list)
    metrics: typing.List[str] = dataclasses.field(default_factory=list)
    executor: ExecutorConfig = dataclasses.field(default_factory=ExecutorConfig)
    plots: typing.List[PlotConfig] = dataclasses.field(default_factory=list)


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of a campaign: the scenario (as JSON text, what crosses processes)
    and the values of the varied parameters."""

    index: int
    sample: int
    parameters: dict  # parameter name -> value
    scenario_json: str
    metrics: tuple
    seed: int  # the scenario's random_seed

    @property
    def case_id(self) -> str:
        """Stable id: hash of the case's scenario and metric list."""
        text = json.dumps({"scenario": json.loads(self.scenario_json), "metrics": list(self.metrics)},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def payload(self) -> dict:
        """What a worker needs: plain data only."""
        return {"case_id": self.case_id, "scenario_json": self.scenario_json, "metrics": list(self.metrics)}


MAX_CASES = 20_000  # a campaign larger than this is more likely a typo than a plan
DISTRIBUTIONS = ("uniform", "log_uniform", "normal", "choice", "integer", "surface_contact", "object_impact")
PLOT_KINDS = ("versus", "roc", "isolation", "scatter", "cases")
EXECUTORS = ("local", "dask")
ISOLATION_METRICS = tuple(f"isolation.contacts[0].{k}" for k in (
    "true_body", "body", "status", "candidates", "margin", "noiseless_margin", "identifiable", "point_error_m",
    "point_sigma_m", "force_error_relative", "stability")) + ("detection.contacts[0].delay_s",)


# -- paths -----------------------------------------------------------------------

def base_value(base: Scenario, tokens):
    """The base scenario's value at ``tokens`` (a checked path)."""
    obj = base
    for token in tokens:
        obj = getattr(obj, token) if isinstance(token, str) else obj[token]
    return obj


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def scaled(factor, value, where: str):
    """``factor`` times a number or each number of a list; ``CampaignError`` at ``where`` otherwise."""
    if not _is_number(factor) or not math.isfinite(factor):
        raise CampaignError(f"{where}: scale needs a finite number as the value, got {factor!r}")
    if _is_number(value):
        return factor * value
    if isinstance(value, list) and value and all(_is_number(v) for v in value):
        return [factor * v for v in value]
    raise CampaignError(f"{where}: scale needs a number or a list of numbers in the base scenario, "
                        f"which has {value!r}")


def get_metric(metrics: dict, tokens):
    """The value at ``tokens`` in a metrics dict, or None where it is absent."""
    node = metrics
    for token in tokens:
        if isinstance(token, int):
            if not isinstance(node, list) or token >= len(node):
                return None
        elif not isinstance(node, dict) or token not in node:
            return None
        node = node[token]
    return node


# What compute_metrics can return: leaves are None; "*" a name from the scenario.
_ESTIMATE = {k: None for k in ("observer", "residuals", "settling_time_s", "samples_in_contact",
                                "samples_outside_contact", "max_condition_number", "samples_not_valid",
                                "force_rms_norm", "peak_force_outside_contact", "peak_moment_outside_contact")}
_ESTIMATE |= {k: {c: None for c in ("fx", "fy", "fz", "mx", "my", "mz")} for k in ("rms", "max_abs")}
METRICS_SCHEMA = {
    "duration": None,
    "estimates": {"*": _ESTIMATE},
    "comparison": {r: {"base_joints": None, "centroid_joints": None, "force_rms_ratio": None}
                   for r in ("all", "decoupled")},
    "detection": {"observer": None, "false_alarms": None, "false_alarm_times": None,
                  "contacts": [{"start": None, "detected_at": None, "delay_s": None}]},
    # extra_isolated (isolated answers that match no true contact) and count_reported (the
    # contacts the isolator reported): a run's; None in results of code that has no such count
    "isolation": {"method": None, "extra_isolated": None, "count_reported": None, "contacts": [{k: None for k in (
        "start", "end", "true_body", "status", "body", "candidates", "margin", "chi2", "point_sigma_m", "window_s",
        "correct_body", "wrong_isolated", "true_body_in_candidates", "stability", "noiseless_margin",
        "identifiable", "noiseless_point_sigma_m", "point_within_probability", "point_error_m",
        "point_error_world_m", "force_error_N", "force_error_relative", "own_force_error_N",
        "own_force_error_relative")}]},
    # Drake's contact solver's events (objects); "+": an observer or estimate name of the scenario
    "impacts": [{**{k: None for k in ("start", "end", "duration_s", "peak_force_n", "peak_time", "impulse_ns", "body")},
                 "observers": {"+": {k: None for k in ("integrated_force_ns", "impulse_ratio", "angular_impulse_nms",
                                                       "integrated_moment_nms", "angular_impulse_ratio", "complete")}},
                 "estimates": {"*": {"integrated_force_ns": None, "impulse_ratio": None}},
                 "isolation": {k: None for k in ("status", "body", "true_body", "answer_time", "point_error_m")}}],
    "filters": {"kalman_filter": {k: None for k in (
        "model", "initialization", "from_time_s", "velocity_error_rms_m_s", "velocity_sigma_m_s", "nees_mean",
        "camera_updates", "jump_median_m_s", "jump_p95_m_s", "jump_max_m_s")},
        "attitude_filter": {k: None for k in (
            "initialization", "from_time_s", "attitude_error_rms_rad", "attitude_sigma_rad", "nees_mean")}},
}


def check_metric_path(tokens, base: Scenario, where: str) -> None:
    """Check a metric path against what ``compute_metrics`` returns for the base scenario."""
    node = METRICS_SCHEMA
    for k, token in enumerate(tokens):
        here = format_path(tokens[:k]) or "metrics"
        if k == 0 and token == "detection" and base.detector is None:
            raise CampaignError(f"{where}: detection metrics need a detector in the base scenario")
        if k == 0 and token == "isolation" and base.isolator is None:
            raise CampaignError(f"{where}: isolation metrics need an isolator in the base scenario")
        if k == 1 and tokens[0] == "filters" and token == "kalman_filter" and base.base_velocity != "kalman":
            raise CampaignError(f"{where}: velocity-filter metrics need base_velocity: kalman in the base scenario")
        if k == 1 and tokens[0] == "filters" and token == "attitude_filter" and base.attitude != "mekf":
            raise CampaignError(f"{where}: attitude-filter metrics need attitude: mekf in the base scenario")
        if k == 0 and token == "impacts" and not base.objects:
            raise CampaignError(f"{where}: impact metrics need objects in the base scenario")
        if isinstance(node, list):
            if not isinstance(token, int):
                raise CampaignError(f"{where}: {here} is a list (one entry per contact); index it, e.g. {here}[0]")
            # the solver's events are known only after the run (a missing one is None)
            if token >= len(base.contacts) and not base.objects:
                raise CampaignError(f"{where}: {here}[{token}]: the base scenario has {len(base.contacts)} contacts")
            node = node[0]
            continue
        if not isinstance(node, dict) or isinstance(token, int):
            raise CampaignError(f"{where}: {here} has no entry {token!r}")
        wildcard = next((w for w in ("+", "*") if w in node), None)
        if wildcard is not None:  # a name of the scenario's observers (+) or estimates (*)
            kind, entries = ("observer", base.observers) if wildcard == "+" else ("estimate", base.estimates)
            names = [e.name for e in entries]
            if token not in names:
                raise CampaignError(f"{where}: unknown {kind} {token!r}; {kind}s of the base scenario: "
                                    f"{', '.join(names) or '(none)'}")
            node = node[wildcard]
        elif token not in node:
            raise CampaignError(f"{where}: unknown metric {token!r} in {here}; allowed: {', '.join(node)}")
        else:
            node = node[token]
    if node is not None:
        raise CampaignError(f"{where}: {format_path(tokens)} is a group of metrics; name one of its entries")


# -- values ------------------------------------------------------------------------

def _number(value, where: str) -> float:
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise CampaignError(f"{where}: expected a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CampaignError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def grid_values(p: ParameterConfig, where: str) -> list:
    """The grid values of parameter ``p``."""
    if p.values is not None:
        if not p.values:
            raise CampaignError(f"{where}.values: empty; give at least one value")
        return list(p.values)
    r = p.range
    start, stop = _number(r.start, f"{where}.range.start"), _number(r.stop, f"{where}.range.stop")
    if r.num < 1:
        raise CampaignError(f"{where}.range.num: must be at least 1, got {r.num}")
    if r.num > 1 and start == stop:
        raise CampaignError(f"{where}.range: empty range (start == stop == {start}) with num {r.num}")
    if r.scale == "linear":
        return [float(v) for v in np.linspace(start, stop, r.num)]
    if r.scale == "log":
        if start <= 0 or stop <= 0:
            raise CampaignError(f"{where}.range: a log range needs start and stop > 0, got {start} and {stop}")
        return [float(v) for v in np.geomspace(start, stop, r.num)]
    raise CampaignError(f"{where}.range.scale: must be one of linear, log; got {r.scale!r}")


def _sampleable(model, body: str) -> bool:
    """Whether ``surface_contact`` can sample ``body`` (it has collision shapes)."""
    from diagrams.campaigns.surface_contacts import study_locator

    locator = study_locator(model)
    return bool(locator.surfaces[locator.body_names.index(body)].shapes)


def check_distribution(d: DistributionConfig, where: str, model) -> None:
    """Reject a distribution whose kind or parameters are wrong, naming the field. ``model``: the
    base scenario's robot (``robot_description``: a shipped name, or a file with its mount)."""
    from diagrams.systems.robot import robot_summary

    model_bodies = robot_summary(model).body_names
    if d.kind not in DISTRIBUTIONS:
        raise CampaignError(f"{where}.kind: must be one of {', '.join(DISTRIBUTIONS)}; got {d.kind!r}")
    if d.distinct_from and d.kind != "surface_contact":
        raise CampaignError(f"{where}.distinct_from: only kind surface_contact takes it (it draws a contact's "
                            f"body); got kind {d.kind}")
    if d.kind in ("uniform", "log_uniform", "integer"):
        for name in ("low", "high"):
            if getattr(d, name) is None:
                raise CampaignError(f"{where}.{name}: {d.kind} needs low and high")
            _number(getattr(d, name), f"{where}.{name}")
        if not d.low < d.high and not (d.kind == "integer" and d.low == d.high):
            raise CampaignError(f"{where}.high: must be above low ({d.low}), got {d.high}")
        if d.kind == "log_uniform" and d.low <= 0:
            raise CampaignError(f"{where}.low: log_uniform needs low > 0, got {d.low}")
        if d.kind == "integer" and (d.low != int(d.low) or d.high != int(d.high)):
            raise CampaignError(f"{where}.low: integer needs whole low and high, got {d.low} and {d.high}")
        if d.kind == "integer" and not -2**62 <= d.low <= d.high <= 2**62:
            raise CampaignError(f"{where}.high: integer needs low and high within +-2^62, got {d.low} and {d.high}")
    elif d.kind == "normal":
        if d.mean is None:
            raise CampaignError(f"{where}.mean: normal needs a mean (a number or a list of numbers)")
        means = d.mean if isinstance(d.mean, list) else [d.mean]
        if not means:
            raise CampaignError(f"{where}.mean: empty list")
        for i, m in enumerate(means):
            _number(m, f"{where}.mean" + (f"[{i}]" if isinstance(d.mean, list) else ""))
        if d.std is None or not _number(d.std, f"{where}.std") > 0:
            raise CampaignError(f"{where}.std: normal needs a standard deviation > 0, got {d.std!r}")
    elif d.kind == "choice":
        if not d.values:
            raise CampaignError(f"{where}.values: choice needs at least one value")
    elif d.kind in ("surface_contact", "object_impact"):
        if not d.links:
            raise CampaignError(f"{where}.links: surface_contact needs at least one link")
        for i, link in enumerate(d.links):
            if link not in model_bodies:
                raise CampaignError(f"{where}.links[{i}]: unknown body {link!r}; bodies: {', '.join(model_bodies)}")
            if not _sampleable(model, link):
                raise CampaignError(f"{where}.links[{i}]: {link} has no collision shape to sample a surface point on")
        if not 0 < d.force_low <= d.force_high or not math.isfinite(d.force_high):
            raise CampaignError(f"{where}.force_high: need 0 < force_low <= force_high, got "
                                f"{d.force_low} and {d.force_high}")
        if not 0 <= d.max_tilt_deg < 90:
            raise CampaignError(f"{where}.max_tilt_deg: must be in [0, 90), got {d.max_tilt_deg}")
        if d.distinct_from and len(set(d.links)) <= len(d.distinct_from):
            raise CampaignError(f"{where}.links: too few bodies ({len(set(d.links))}) for a contact on a body "
                                f"distinct from the {len(d.distinct_from)} contacts of distinct_from; list more")
        if d.kind == "object_impact":
            for low, high, unit in (("mass_low", "mass_high", "kg"), ("speed_low", "speed_high", "m/s")):
                a, b = getattr(d, low), getattr(d, high)
                if not (0 < a <= b and math.isfinite(b)):
                    raise CampaignError(f"{where}.{high}: need 0 < {low} <= {high} ({unit}), got {a} and {b}")
            if not (d.arrival_s > 0 and math.isfinite(d.arrival_s)):
                raise CampaignError(f"{where}.arrival_s: must be a positive time (s), got {d.arrival_s}")


def _check_seed_distribution(p: ParameterConfig, where: str) -> None:
    """A drawn ``random_seed`` must lie in the seed range whatever is drawn: a bad bound is
    refused at load rather than in the one case that happens to draw past it. (Grid values
    are in every case, so the check of each case's scenario names them; a distribution of
    floats fails that check in its first case.)"""
    if "random_seed" not in p.targets():
        return
    d = p.distribution
    if d.kind == "integer":
        bounds = {"low": d.low, "high": d.high}
    elif d.kind == "choice":
        bounds = {f"values[{j}]": v for j, v in enumerate(d.values) if isinstance(v, int) and not isinstance(v, bool)}
    else:
        return
    for name, value in bounds.items():
        if not 0 <= value <= SEED_MAX:
            shown = int(value) if float(value).is_integer() else value  # integer bounds are read as floats
            raise CampaignError(f"{where}.distribution.{name}: random_seed must be from 0 to {SEED_MAX} "
                                f"(2**32 - 1), got {shown}")


def _overlap(a, b) -> bool:
    """Whether token paths ``a`` and ``b`` name the same field, or one holds the other."""
    n = min(len(a), len(b))
    return a[:n] == b[:n]


def check_distinct_from(c: Campaign, i: int, base: Scenario) -> None:
    """Reject ``distinct_from`` paths of parameter ``i`` that do not name a contact of the case
    as it stands when parameter ``i`` draws (the base's, or set by an earlier parameter)."""
    d = c.parameters[i].distribution
    own = [parse_path(t, t, CampaignError) for t in c.parameters[i].targets()]
    seen = set()
    for j, path in enumerate(d.distinct_from):
        field = f"parameters[{i}].distribution.distinct_from[{j}]"
        tokens = parse_path(path, field, CampaignError)
        if len(tokens) != 2 or tokens[0] != "contacts" or not isinstance(tokens[1], int):
            raise CampaignError(f"{field}: must name a contact of the case, e.g. contacts[0]; got {path!r}")
        check_scenario_path(tokens, base, field, CampaignError)
        if tokens[1] in seen:
            raise CampaignError(f"{field}: {path} is listed twice")
        seen.add(tokens[1])
        if any(_overlap(tokens, t) for t in own):
            raise CampaignError(f"{field}: {path} is the contact this parameter draws; name the other contacts")
        for k in range(i + 1, len(c.parameters)):
            if any(_overlap(tokens, parse_path(t, t, CampaignError)) for t in c.parameters[k].targets()):
                raise CampaignError(f"{field}: {path} is set by parameters[{k}], after this one; "
                                    f"list that parameter first")


def _contact_bodies(paths, raw: dict, locator) -> set:
    """The bodies the isolation answers for the contacts at ``paths`` (``contacts[i]``) of the
    raw case ``raw``: a body welded to a link counts as that link."""
    bodies = set()
    for path in paths:
        index = parse_path(path, path, CampaignError)[1]
        body = raw["contacts"][index].get("body", ContactConfig().body)
        try:
            body = locator.body_names[locator.isolation_body(body)[0]]
        except ValueError:  # not a body of the model: the case's scenario check names it
            pass
        bodies.add(body)
    return bodies


def draw(d: DistributionConfig, rng: np.random.Generator, raw: dict, robot="paper_robot"):
    """One value of ``d`` (``raw``: the sample's scenario so far, for surface_contact; ``robot``:
    the base scenario's ``robot_description``, whose geometry surface_contact and object_impact
    draw on: a model file's robot is the arm with its mount, not the file alone)."""
    if d.kind == "uniform":
        return float(rng.uniform(d.low, d.high))
    if d.kind == "log_uniform":
        return float(np.exp(rng.uniform(np.log(d.low), np.log(d.high))))
    if d.kind == "integer":
        return int(rng.integers(int(d.low), int(d.high), endpoint=True))
    if d.kind == "normal":
        if isinstance(d.mean, list):
            return [float(v) for v in rng.normal(np.array(d.mean, float), d.std)]
        return float(rng.normal(float(d.mean), d.std))
    if d.kind == "choice":
        return d.values[int(rng.integers(len(d.values)))]
    if d.kind == "object_impact":
        return _object_impact(d, rng, raw, robot)
    return _surface_contact(d, rng, raw, robot)


def _object_impact(d: DistributionConfig, rng, raw: dict, model) -> dict:
    from diagrams.campaigns.surface_contacts import object_impact, study_locator

    q_deg = raw.get("initial_joint_positions_deg") or Scenario().initial_joint_positions_deg
    base = (raw.get("objects") or [{}])[0]
    body = d.links[int(rng.integers(len(d.links)))]
    return object_impact(rng, study_locator(model), body, np.radians(q_deg), base, d)


def _surface_contact(d: DistributionConfig, rng, raw: dict, model) -> dict:
    from diagrams.campaigns.surface_contacts import body_rotation_in_world, study_locator, surface_contact

    locator = study_locator(model)
    # Without distinct_from this is the draw of before (the same bodies for the same seeds).
    taken = _contact_bodies(d.distinct_from, raw, locator)
    links = [link for link in d.links if link not in taken]
    if not links:  # check_distribution makes this impossible for the bodies it knows
        raise CampaignError(f"distinct_from: the contacts {', '.join(d.distinct_from)} take every body of links")
    body = links[int(rng.integers(len(links)))]
    q_deg = raw.get("initial_joint_positions_deg") or Scenario().initial_joint_positions_deg
    if (not isinstance(q_deg, list) or len(q_deg) != locator.dynamics.n  # drawn at these angles: check first
            or not all(_is_number(v) and math.isfinite(v) for v in q_deg)):
        raise CampaignError(f"initial_joint_positions_deg: model {model!r} has {locator.dynamics.n} joints, "
                            f"got {q_deg!r}")
    point_L, direction_L = surface_contact(rng, locator, body, np.radians(q_deg), d.max_tilt_deg)
    force_W = rng.uniform(d.force_low, d.force_high) * (body_rotation_in_world(body, q_deg, model) @ direction_L)
    return {"body": body, "point": point_L.tolist(), "force": force_W.tolist()}


# -- loading -------------------------------------------------------------------------

@dataclasses.dataclass
class LoadedCampaign:
    """A validated campaign, its base scenario and every case."""

    campaign: Campaign
    path: Path | None
    base_dir: Path  # where the scenario path is relative to
    text: str  # the campaign file as given
    base: Scenario
    base_raw: dict
    cases: list


def load_campaign(filename: str | Path | None = None, *, data: str | None = None,
                  base_dir: str | Path | None = None, overrides: dict | None = None) -> LoadedCampaign:
    """Load a campaign, check every field, and expand and validate every case.

    Raises ``CampaignError`` (a ``ScenarioError``) naming the field before
    any case runs. ``base_dir``: where a campaign given as ``data`` finds
    its scenario file (default: the working directory). ``overrides``:
    top-level fields that replace the file's (e.g. ``samples``, ``seed``).
    """
    data, raw = read_yaml(filename, data, "campaign", CampaignError)
    if filename is not None:
        base_dir = Path(filename).resolve().parent
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    if not isinstance(raw, dict):
        raise CampaignError(f"campaign: expected a mapping with fields "
                            f"{', '.join(f.name for f in dataclasses.fields(Campaign))}, got {raw!r}")
    if overrides:
        raw = raw | overrides
        # The store keeps the campaign as text: keep the overridden one.
        data = json.dumps(raw)
    check_data(raw, Campaign, "", CampaignError)
    campaign = build_data(Campaign, raw)
    base, base_raw = _load_base(campaign, base_dir)
    _validate(campaign, base)
    cases = expand(campaign, base, base_raw)
    return LoadedCampaign(campaign, Path(filename) if filename is not None else None, base_dir.resolve(), data,
                          base, base_raw, cases)


def _load_base(campaign: Campaign, base_dir: Path):
    if not campaign.scenario:
        raise CampaignError("scenario: every campaign needs a base scenario file")
    path = (base_dir / campaign.scenario) if not Path(campaign.scenario).is_absolute() else Path(campaign.scenario)
    try:
        base = load_scenario(path)
        base_raw = read_scenario_data(path) or {}
    except ScenarioError as e:
        raise CampaignError(f"scenario: {campaign.scenario}: {e}") from None
    return base, base_raw


def _validate(c: Campaign, base: Scenario) -> None:
    if not 0 <= c.seed <= SEED_MAX:  # the scenarios' range: one documented range for every seed
        raise CampaignError(f"seed: must be an integer from 0 to {SEED_MAX} (2**32 - 1), got {c.seed}")
    if c.samples < 1:
        raise CampaignError(f"samples: must be at least 1, got {c.samples}")
    if c.executor.kind not in EXECUTORS:
        raise CampaignError(f"executor.kind: must be one of {', '.join(EXECUTORS)}; got {c.executor.kind!r}")
    if c.executor.workers < 0:
        raise CampaignError(f"executor.workers: must be >= 0 (0: every core), got {c.executor.workers}")
    if c.executor.kind == "dask" and not c.executor.address:
        raise CampaignError("executor.address: the dask executor needs the scheduler's address")
    seen, seen_names = set(), set()
    for i, p in enumerate(c.parameters):
        where = f"parameters[{i}]"
        if not p.targets():
            raise CampaignError(f"{where}.path: every parameter needs a path (or paths)")
        for j, path in enumerate(p.targets()):
            field = f"{where}.path" if (p.path and j == 0) else f"{where}.paths[{j - bool(p.path)}]"
            tokens = parse_path(path, field, CampaignError)
            check_scenario_path(tokens, base, field, CampaignError)
            if p.scale:
                scaled(1.0, base_value(base, tokens), field)
            if path in seen:
                raise CampaignError(f"{field}: {path} is varied twice")
            seen.add(path)
        if p.column in seen_names:
            raise CampaignError(f"{where}.name: {p.column!r} names two parameters")
        seen_names.add(p.column)
        given = [k for k in ("values", "range", "distribution") if getattr(p, k) is not None]
        if len(given) != 1:
            raise CampaignError(f"{where}: give exactly one of values, range, distribution; got "
                                f"{', '.join(given) or 'none'}")
        if p.distribution is not None:
            check_distribution(p.distribution, f"{where}.distribution", robot_description(base))
            check_distinct_from(c, i, base)
            _check_seed_distribution(p, where)
        else:
            grid_values(p, where)
    if not c.metrics:
        raise CampaignError("metrics: name at least one metric to keep, e.g. estimates.<name>.force_rms_norm")
    for i, m in enumerate(c.metrics):
        check_metric_path(parse_path(m, f"metrics[{i}]", CampaignError), base, f"metrics[{i}]")
    if len(set(c.metrics)) != len(c.metrics):
        raise CampaignError("metrics: a metric is listed twice")
    total = c.samples * math.prod(len(grid_values(p, f"parameters[{i}]"))
                                  for i, p in enumerate(c.parameters) if p.is_grid)
    if total > MAX_CASES:
        raise CampaignError(f"samples: the campaign has {total} cases (grid points times samples); "
                            f"at most {MAX_CASES}")
    names = [p.column for p in c.parameters]
    for i, plot in enumerate(c.plots):
        where = f"plots[{i}]"
        if plot.kind not in PLOT_KINDS:
            raise CampaignError(f"{where}.kind: must be one of {', '.join(PLOT_KINDS)}; got {plot.kind!r}")
        if plot.kind in ("versus", "roc") and plot.x not in names:
            raise CampaignError(f"{where}.x: must name a parameter (its name, or its first path); parameters: {', '.join(names)}")
        if plot.group and plot.group not in names:
            raise CampaignError(f"{where}.group: must name a parameter; parameters: {', '.join(names)}")
        needed = {"versus": plot.y, "roc": [plot.detected, plot.false_alarms], "isolation": ISOLATION_METRICS,
                  "scatter": [plot.x] + list(plot.y), "cases": [plot.x] + list(plot.y)}
        if plot.kind in ("versus", "scatter", "cases") and not plot.y:
            raise CampaignError(f"{where}.y: name at least one metric")
        if plot.x_span and not (len(plot.x_span) == 2 and plot.x_span[0] < plot.x_span[1]):
            raise CampaignError(f"{where}.x_span: must be [low, high] with low < high, got {plot.x_span!r}")
        for m in needed[plot.kind]:
            if m not in c.metrics:
                raise CampaignError(f"{where}: uses metric {m!r}, which is not in metrics")


def expand(c: Campaign, base: Scenario, base_raw: dict) -> list[Case]:
    """Every case: grid points (first parameter slowest) times samples."""
    grid = [p for p in c.parameters if p.is_grid]
    axes = [grid_values(p, f"parameters[{c.parameters.index(p)}]") for p in grid]
    seeded = any(t == "random_seed" for p in c.parameters for t in p.targets())
    robot = robot_description(base)
    hints = {}
    for p in c.parameters:
        for path in p.targets():
            hints[path] = check_scenario_path(parse_path(path, path, CampaignError), base, path, CampaignError)
    cases = []
    for point in itertools.product(*axes):
        for sample in range(c.samples):
            raw = json.loads(json.dumps(base_raw))
            values = {p.column: value for p, value in zip(grid, point)}
            # A fresh generator per case from the sample's seed sequence: every
            # grid point gets the same draws (and scenario seed) for sample k.
            rng = np.random.default_rng(np.random.SeedSequence(c.seed, spawn_key=(sample,)))
            seed = int(rng.integers(2**31 - 1))
            if not seeded:
                raw["random_seed"] = seed
            for i, p in enumerate(c.parameters):
                if p.is_grid:
                    value = values[p.column]
                else:
                    value = draw(p.distribution, rng, raw, robot)
                    values[p.column] = value
                for path in p.targets():
                    tokens = parse_path(path, path, CampaignError)
                    if p.scale:
                        target = scaled(value, base_value(base, tokens), f"parameters[{i}]")
                    else:
                        target = _coerce(value, hints[path])
                    set_path(raw, base, tokens, target)
            text = json.dumps(raw, sort_keys=True)
            index = len(cases)
            try:
                scenario = scenario_from_data(json.loads(text))
            except ScenarioError as e:
                shown = ", ".join(f"{k}={v!r}" for k, v in values.items())
                raise CampaignError(f"parameters: case {index} ({shown}) is not a valid scenario: {e}") from None
            cases.append(Case(index=index, sample=sample, parameters=values, scenario_json=text,
                              metrics=tuple(c.metrics), seed=scenario.random_seed))
    return cases


def _coerce(value, t):
    """A whole float on an int field becomes an int (a range of seeds)."""
    if t is int and isinstance(value, float) and value.is_integer():
        return int(value)
    return value
