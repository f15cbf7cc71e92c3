"""The path language of scenario fields: ``observers[0].gains.force``, ``contacts[1].end``.

``parse_path`` turns a path into tokens, ``check_scenario_path`` checks them
against the ``Scenario`` schema and a loaded scenario's list lengths,
``set_path`` sets a value in raw scenario data. Campaigns use them for
their parameters (``diagrams.campaigns.campaign``), the command line for its
``--set PATH=VALUE`` overrides (``apply_overrides``).
"""

from __future__ import annotations

import copy
import re
import typing

from diagrams.config.data import fields_of, is_list, to_data, unwrap_optional
from diagrams.config.loading import scenario_from_data
from diagrams.config.scenario import Scenario, ScenarioError

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_INDEX = re.compile(r"\[(\d+)\]")


def parse_path(path: str, where: str, error=ScenarioError) -> list:
    """``a.b[0].c`` -> ``['a', 'b', 0, 'c']``; ``error`` (a ``ScenarioError``) at ``where`` if malformed."""
    if not isinstance(path, str) or not path:
        raise error(f"{where}: expected a field path such as observers[0].gains.force, got {path!r}")
    tokens, pos = [], 0
    while pos < len(path):
        m = None
        if tokens and path[pos] == "[":
            m = _INDEX.match(path, pos)
        elif not tokens or path[pos] == ".":
            m = _NAME.match(path, pos + bool(tokens))  # after the dot
        if m is None:
            raise error(f"{where}: malformed path {path!r} at character {pos}; "
                                "expected names joined by dots with [index] on lists")
        tokens.append(int(m.group(1)) if m.re is _INDEX else m.group(0))
        pos = m.end()
    return tokens


def format_path(tokens) -> str:
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def check_scenario_path(tokens, base: Scenario, where: str, error=ScenarioError):
    """Check a path against the Scenario dataclasses and the base scenario's list
    lengths; return the field's type. ``error`` (a ``ScenarioError``) at ``where`` if not."""
    t, obj = Scenario, base
    for k, token in enumerate(tokens):
        t = unwrap_optional(t)
        here = format_path(tokens[:k]) or "scenario"
        if isinstance(token, str):
            fields = fields_of(t)
            if fields is None:
                raise error(f"{where}: {here} is not a mapping; it has no field {token!r}")
            if token not in fields:
                raise error(f"{where}: unknown field {token!r} in {here}; allowed: {', '.join(fields)}")
            t = fields[token]
            obj = getattr(obj, token) if obj is not None else None
        else:
            if not is_list(t):
                raise error(f"{where}: {here} is not a list; it cannot take index [{token}]")
            size = len(obj) if obj is not None else 0
            if token >= size:
                raise error(f"{where}: index [{token}] is out of range: {here} of the base scenario "
                                    f"has {size} entries")
            (t,) = typing.get_args(t)
            obj = obj[token]
    return unwrap_optional(t)


def set_path(raw: dict, base: Scenario, tokens, value) -> None:
    """Set the field at ``tokens`` in the raw scenario data ``raw``.

    Nodes the file left out are filled from the loaded base scenario first,
    so ``contacts[0].force`` works whether or not the file spelt out every
    field. A mapping value on a mapping field is merged into it.
    """
    node, obj = raw, base
    for token in tokens[:-1]:
        child_obj = (getattr(obj, token) if isinstance(token, str) else obj[token]) if obj is not None else None
        if isinstance(token, str) and (token not in node or node[token] is None):
            node[token] = to_data(child_obj) if child_obj is not None else {}
        node, obj = node[token], child_obj
    last = tokens[-1]
    current = node.get(last) if isinstance(last, str) else node[last]
    node[last] = current | value if isinstance(value, dict) and isinstance(current, dict) else value


def merge_scenario_text(raw, text: str) -> dict:
    """Raw scenario data ``raw`` with a YAML snippet merged over it, as Drake's
    ``hardware_sim --scenario_text``: a mapping field merges key by key (recursively), any
    other value (a list, a number) replaces the file's. The caller's data is left as it was;
    the result is checked when it is loaded, like a file."""
    from pydrake.common.yaml import yaml_load_data

    try:
        snippet = yaml_load_data(text)
    except Exception as e:
        raise ScenarioError(f"--scenario-text: not valid YAML: {e}") from None
    if snippet is None:
        snippet = {}
    if not isinstance(snippet, dict):
        raise ScenarioError(f"--scenario-text: expected a mapping of scenario fields, e.g. "
                            f"'{{random_seed: 3, duration: 2.0}}', got {snippet!r}")

    def merge(node, over):
        out = dict(node)
        for key, value in over.items():
            out[key] = merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
        return out

    return merge({} if raw is None else raw, snippet)


def apply_overrides(raw, overrides) -> Scenario:
    """The scenario of raw data ``raw`` with ``overrides`` (``"path=value"`` strings, the
    value in YAML) set, loaded and checked exactly like a file. ``ScenarioError`` naming
    the override if one is malformed or its path is not a field."""
    from pydrake.common.yaml import yaml_load_data

    base = scenario_from_data(raw)
    raw = {} if raw is None else copy.deepcopy(raw)  # the caller's data stays as it was
    for text in overrides:
        path, sep, value = text.partition("=")
        where = f"--set {text}"
        if not sep or not value.strip():
            raise ScenarioError(f"{where}: expected PATH=VALUE, e.g. random_seed=3 or 'observers[1].gains.joints=50'")
        tokens = parse_path(path.strip(), where)
        check_scenario_path(tokens, base, where)
        try:
            parsed = yaml_load_data(value)
        except Exception as e:
            raise ScenarioError(f"{where}: the value is not YAML: {e}") from None
        set_path(raw, base, tokens, parsed)
    return scenario_from_data(raw)
