"""The one walker of our schemas: parsed YAML data checked and built against a typed tree.

A schema is a tree of Python dataclasses and Drake's serializable config
structs (``SimulatorConfig``: a class with ``__fields__``, as
``yaml_load_typed`` reads them), with fields of type ``float``, ``int``,
``bool``, ``str``, ``List[...]``, ``Dict[str, ...]``, ``Optional[...]`` and ``Any`` (a free
value that its target field checks later: campaign grids).

- ``fields_of(t)``: the field names and types of a schema node, or ``None``
  for a leaf.
- ``check_data(value, t, path, error)``: raises ``error`` whose message
  starts with the path of the offending field (``contacts[0].force: ...``,
  ``scenario`` for the document) and says what is allowed there. Scenarios
  (``diagrams.config.scenario``), campaigns (``diagrams.campaigns.campaign``)
  and ``--set`` overrides use it, so every file gets the same messages.
- ``build_data(t, value)``: the instance of checked data. Campaign files use
  it; scenarios are built by Drake's ``yaml_load_typed`` (their sensor
  preset defaults are merged field by field there), which takes no ``Any``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing


def unwrap_optional(t):
    """``X`` of ``Optional[X]``; any other type as it is."""
    if typing.get_origin(t) is typing.Union:
        (t,) = [a for a in typing.get_args(t) if a is not type(None)]
    return t


@functools.lru_cache(maxsize=None)
def fields_of(t) -> dict | None:
    """``{name: type}`` of a dataclass or a Drake config struct (in declaration order); ``None``
    for a leaf type."""
    if dataclasses.is_dataclass(t):
        hints = typing.get_type_hints(t)
        return {f.name: hints[f.name] for f in dataclasses.fields(t)}
    if isinstance(t, type) and isinstance(getattr(t, "__fields__", None), tuple):  # pydrake's Serialize
        return {f.name: f.type for f in t.__fields__}
    return None


def is_list(t) -> bool:
    return typing.get_origin(t) in (list, typing.List)


def is_dict(t) -> bool:
    return typing.get_origin(t) in (dict, typing.Dict)


def type_name(t) -> str:
    """How a message names what a field takes."""
    names = {float: "a number", int: "an integer", str: "a string", bool: "a boolean"}
    if t in names:
        return names[t]
    if is_list(t):
        return f"a list of {type_name(typing.get_args(t)[0]).split(' ', 1)[1]}s"
    if is_dict(t):
        return f"a mapping of names to {type_name(typing.get_args(t)[1]).split(' ', 1)[1]}s"
    return "a mapping"


def _join(path: str, key) -> str:
    return f"{path}.{key}" if path else f"{key}"


def check_data(value, t, path: str, error) -> None:
    """Raise ``error`` naming the field if ``value`` (parsed YAML) does not fit schema ``t``."""
    if t is typing.Any:
        return
    if typing.get_origin(t) is typing.Union:
        if value is None:
            return
        t = unwrap_optional(t)
    fields = fields_of(t)
    if fields is not None:
        if not isinstance(value, dict):
            raise error(f"{path or 'scenario'}: expected a mapping with fields {list(fields)}, got {value!r}")
        for key, item in value.items():
            if key not in fields:
                shown = key if isinstance(key, str) and key.isidentifier() else repr(key)  # e.g. '' or 'a b'
                raise error(f"{_join(path, shown)}: unknown field; allowed fields: {', '.join(fields)}")
            check_data(item, fields[key], _join(path, key), error)
    elif is_list(t):
        if not isinstance(value, list):
            raise error(f"{path}: expected {type_name(t)}, got {value!r}")
        (inner,) = typing.get_args(t)
        for i, item in enumerate(value):
            check_data(item, inner, f"{path}[{i}]", error)
    elif is_dict(t):
        if not isinstance(value, dict):
            raise error(f"{path}: expected {type_name(t)}, got {value!r}")
        _, inner = typing.get_args(t)
        for key, item in value.items():
            if not isinstance(key, str) or not key:
                raise error(f"{path}: keys must be non-empty names, got {key!r}")
            check_data(item, inner, _join(path, key), error)
    elif t is float:
        if isinstance(value, str):  # YAML 1.1 reads 1e-4 (no dot) as a string; so does Drake's loader
            try:
                value = float(value)
            except ValueError:
                raise error(f"{path}: expected a number, got {value!r}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise error(f"{path}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise error(f"{path}: must be finite, got {value!r}")
    elif t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise error(f"{path}: expected an integer, got {value!r}")
    elif t is bool:
        if not isinstance(value, bool):
            raise error(f"{path}: expected true or false, got {value!r}")
    elif t is str:
        if not isinstance(value, str):
            raise error(f"{path}: expected a string, got {value!r}")
    else:  # pragma: no cover - a schema type this walker does not know
        raise TypeError(f"unsupported schema type {t!r} at {path}")


def build_data(t, value):
    """The instance of schema ``t`` from data that ``check_data`` accepted; a field the data
    leaves out keeps its default."""
    t = unwrap_optional(t)
    if value is None:
        return None
    fields = fields_of(t)
    if fields is not None:
        return t(**{k: build_data(fields[k], v) for k, v in value.items()})
    if is_list(t):
        (inner,) = typing.get_args(t)
        return [build_data(inner, v) for v in value]
    if is_dict(t):
        _, inner = typing.get_args(t)
        return {k: build_data(inner, v) for k, v in value.items()}
    if t is float:
        return float(value)
    return value


def to_data(value):
    """A schema instance as plain YAML data (the inverse of ``build_data``)."""
    fields = fields_of(type(value))
    if fields is not None:
        return {k: to_data(getattr(value, k)) for k in fields}
    if isinstance(value, list):
        return [to_data(v) for v in value]
    if isinstance(value, dict):
        return {k: to_data(v) for k, v in value.items()}
    return value
