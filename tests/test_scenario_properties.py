"""Property tests: random mutations of valid scenario files either load or fail with
``ScenarioError`` naming a field; never another exception."""

import ast
import copy
import math
import re
import typing
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.common.yaml import yaml_dump, yaml_load_data

from diagrams.config.data import fields_of, is_list, unwrap_optional
from diagrams.config.paths import parse_path
from diagrams.config.loading import load_scenario
from diagrams.config.scenario import Scenario, ScenarioError

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "diagrams" / "scenarios").glob("*.yaml")) + sorted(
    (Path(__file__).resolve().parents[1] / "diagrams" / "campaigns" / "scenarios").glob("*.yaml"))
BASES = [yaml_load_data(p.read_text()) for p in SCENARIOS]

values = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(-1e3, 1e3), max_size=8), st.dictionaries(st.text(max_size=5), st.integers(), max_size=3))


def paths(node, prefix=()):
    """Every key/index path of a nested YAML structure."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, prefix + (i,))


def mutate(data, path, action, value, key):
    data = copy.deepcopy(data)
    if not path:
        return value if action == "replace" else data
    parent = data
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    if action == "replace":
        parent[last] = value
    elif action == "delete":
        del parent[last]
    elif action == "add_key" and isinstance(parent[last], dict):
        parent[last][key] = value
    return data


def _is_shown_key(key: str) -> bool:
    """How the loader shows a key it does not know: the name itself, or the string's repr."""
    if key.isidentifier():
        return True
    try:
        return isinstance(ast.literal_eval(key), str) and repr(ast.literal_eval(key)) == key
    except (ValueError, SyntaxError):
        return False


def names_a_field(message: str, root=Scenario, document: str = "scenario") -> bool:
    """The message starts with a path of the schema ``root`` (``contacts[0].end: ...``), or
    ``document`` (the file itself); its last name may be a key the file made up if the message
    says it is an unknown field."""
    marker = ": unknown field; allowed fields: "
    if marker in message:  # the last name is the key the file made up: a name, or its repr
        where = message.split(marker)[0]
        for head, _, key in [("", "", where)] + [
                (where[:i], ".", where[i + 1:]) for i, c in enumerate(where) if c == "."]:
            if _is_shown_key(key) and (not head or names_a_field(f"{head}: x", root, document)):
                return True
        return False
    path = message.split(":")[0].strip()
    if path == document:  # the document itself
        return True
    try:
        tokens = parse_path(path, "message")
    except Exception:
        return False
    t = root
    for token in tokens:
        t = unwrap_optional(t)
        if t is typing.Any:  # a field of any shape (a distribution's mean: a number or a list)
            return True
        if typing.get_origin(t) is typing.Union:  # a number or a list of numbers: the list, by index
            t = next((a for a in typing.get_args(t) if is_list(a) == isinstance(token, int)), t)
        if isinstance(token, int):
            if not is_list(t):
                return False
            t = typing.get_args(t)[0]
            continue
        fields = fields_of(t) or {}
        if token not in fields:
            return False
        t = fields[token]
    return True


def names_the_allowed_values(message: str) -> bool:
    """Where the message refuses a value for not being one of a set, or outside a range, it says
    which values are allowed: ``must be one of a, b, c``, ``unknown field; allowed fields: ...``,
    ``unknown body 'x'; bodies: ...``, ``must be >= 0``, ``from 0 to 4294967295``."""
    text = message.split(":", 1)[1] if ":" in message else message
    for marker in ("must be one of ", "allowed fields: ", "; bodies: ", "; observers: ", "; choose from "):
        if marker in text:
            allowed = text.split(marker, 1)[1]
            return bool(re.match(r"\s*[\[(]?'?[\w.<>*-]+", allowed))  # one value or more: a name, a path
    if re.search(r"\b(unknown|not one of|invalid choice)\b", text):  # then a list of what is known
        return bool(re.search(r"(;[^:;]*:|one of|choose from)\s*\S", text))
    return True  # not a refusal of a value from a set


def test_names_a_field_knows_the_schema():
    assert names_a_field("contacts[0].end: 3.5 s is after the end of the run")
    assert names_a_field("kalman_filter.initialization: must be one of converged, cold")
    assert names_a_field("sensor_parameters.camera.sigma: must be >= 0")
    assert names_a_field("foo: unknown field; allowed fields: ...")
    assert not names_a_field("foo: must be >= 0")
    assert not names_a_field("contacts.end: must be finite")  # a list needs an index
    assert not names_a_field("the scenario is wrong: somewhere")
    assert names_a_field("joint_motions[0].'0': unknown field; allowed fields: joint, start")
    assert names_a_field("simulator.max_step_size: must be > 0")  # a Drake config struct's field
    assert not names_a_field("simulator.max_step: must be > 0")
    assert names_a_field("estimates[0].'.': unknown field; allowed fields: name, observer")  # CI, Dec 2026
    assert names_a_field("estimates[0].'a:b': unknown field; allowed fields: name, observer")
    assert not names_a_field("estimates[0].a b: unknown field; allowed fields: name")  # not how a key is shown
    assert not names_a_field("estimatez[0].x: unknown field; allowed fields: name")
    import diagrams.campaigns.campaign as campaign
    assert names_a_field("parameters[0].distribution.mean[0]: expected a finite number", campaign.Campaign,
                         "campaign")  # a field of any shape, indexed
    assert names_a_field("campaign: expected a mapping", campaign.Campaign, "campaign")
    assert not names_a_field("parameters[0].mean: x", campaign.Campaign, "campaign")


def test_names_the_allowed_values_knows_a_set_from_its_absence():
    assert names_the_allowed_values("kalman_filter.model: must be one of paper, bias_estimating; got 'x'")
    assert not names_the_allowed_values("kalman_filter.model: must be one of ; got 'x'")
    assert names_the_allowed_values("detector.observer: unknown observer ''; observers: centroid_joints")
    assert names_the_allowed_values("contacts[0].body: unknown body 'x'; bodies: base, link1, link2")
    assert not names_the_allowed_values("contacts[0].body: unknown body 'x'")
    assert names_the_allowed_values("estimates[1].body: unknown body ''; bodies of 'paper_robot': base, link1")
    assert names_the_allowed_values("duration: must be > 0 s, got -1")  # a bound is its own range


@st.composite
def mutated_scenarios(draw):
    base = draw(st.sampled_from(BASES))
    data = base
    for _ in range(draw(st.integers(1, 3))):
        all_paths = list(paths(data))
        path = draw(st.sampled_from(all_paths))
        action = draw(st.sampled_from(["replace", "delete", "add_key"]))
        data = mutate(data, path, action, draw(values), draw(st.text(min_size=1, max_size=6)))
    return data


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_scenarios())
def test_mutated_scenarios_load_or_fail_with_a_named_field(data):
    try:
        text = yaml_dump(data)
    except Exception:  # not representable as YAML at all (e.g. a non-string key): nothing to load
        return
    try:
        scenario = load_scenario(data=text)
    except ScenarioError as e:
        assert names_a_field(str(e)), str(e)
        assert names_the_allowed_values(str(e)), str(e)
        return
    assert isinstance(scenario, Scenario)
    assert math.isfinite(scenario.duration) and scenario.duration > 0


# -- campaign files ------------------------------------------------------------------

CAMPAIGN_DIR = Path(__file__).resolve().parents[1] / "diagrams" / "campaigns"
CAMPAIGN_FILES = sorted(CAMPAIGN_DIR.glob("*.yaml"))


def _small(path):
    """A shipped campaign with 2 samples, so an example expands a few dozen cases, not hundreds."""
    data = yaml_load_data(path.read_text())
    data["samples"] = 2
    return data


CAMPAIGN_BASES = [_small(p) for p in CAMPAIGN_FILES]


@st.composite
def mutated_campaigns(draw):
    data = draw(st.sampled_from(CAMPAIGN_BASES))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(list(paths(data))))
        action = draw(st.sampled_from(["replace", "delete", "add_key"]))
        data = mutate(data, path, action, draw(values), draw(st.text(min_size=1, max_size=6)))
    return data


def test_there_are_campaign_files():
    assert {p.stem for p in CAMPAIGN_FILES} >= {"gain_tradeoff", "detection_roc", "isolation_accuracy"}


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_campaigns())
def test_mutated_campaigns_load_or_fail_with_a_named_field(data):
    """Random mutations of every shipped campaign file load, or raise the project's
    ``ScenarioError`` (``CampaignError`` is one) with a message that starts with a field."""
    import diagrams.campaigns.campaign as campaign

    try:
        text = yaml_dump(data)
    except Exception:  # not representable as YAML at all: nothing to load
        return
    limit, campaign.MAX_CASES = campaign.MAX_CASES, 200  # a mutated grid must not expand thousands of cases
    try:
        loaded = campaign.load_campaign(data=text, base_dir=CAMPAIGN_DIR)
    except ScenarioError as e:
        message = str(e)
        # a field of the campaign file, or of the scenario of a case that the scenario's checks refuse
        assert names_a_field(message, campaign.Campaign, "campaign") or names_a_field(message), message
        assert names_the_allowed_values(message), message
        return
    finally:
        campaign.MAX_CASES = limit
    assert loaded.cases and all(isinstance(c.case_id, str) for c in loaded.cases)
