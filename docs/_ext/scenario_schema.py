"""The scenario schema reference, generated from the dataclasses when the docs are built.

The ``scenario-schema`` directive walks :class:`diagrams.config.scenario.Scenario`'s fields
recursively (``dataclasses.fields`` and ``typing.get_type_hints``; Drake's bound config structs,
such as ``SimulatorConfig``, through their ``__fields__``) and emits one section per config
class: the YAML paths where it appears, its docstring, and a table of every field with its type,
default and description, one line per field. Descriptions are the field's ``metadata["doc"]`` when given, else the
comments written beside and above the field in the class's source. Nothing about the layout is
hard-coded: a class moved to another module, or a field added, shows up on the next build.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import inspect
import io
import textwrap
import tokenize
import types
import typing

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective

NoneType = type(None)


@dataclasses.dataclass
class FieldDoc:
    name: str
    type: str
    default: str
    description: str


@dataclasses.dataclass
class ClassDoc:
    cls: type
    paths: list[str]
    doc: str
    fields: list[FieldDoc]


def is_config_class(t) -> bool:
    """A dataclass, or one of Drake's bound config structs (``__fields__``, as yaml_load_typed
    reads them)."""
    return isinstance(t, type) and (dataclasses.is_dataclass(t) or hasattr(t, "__fields__"))


def config_fields(cls) -> list[tuple[str, object]]:
    """(name, type) of every field, in declaration order."""
    if dataclasses.is_dataclass(cls):
        hints = typing.get_type_hints(cls)
        return [(f.name, hints.get(f.name, f.type)) for f in dataclasses.fields(cls) if f.init]
    return [(f.name, f.type) for f in cls.__fields__]


def nested_classes(t) -> list[type]:
    """The config classes a field's type holds (inside Optional, List, Dict, Union)."""
    if is_config_class(t):
        return [t]
    return [c for a in typing.get_args(t) for c in nested_classes(a)]


def type_name(t) -> str:
    origin = typing.get_origin(t)
    args = typing.get_args(t)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not NoneType]
        inner = " | ".join(type_name(a) for a in rest)
        return f"{inner} or null" if len(rest) < len(args) else inner
    if origin in (list, tuple, set):
        return f"list of {type_name(args[0])}" if args else "list"
    if origin is dict:
        return f"mapping {type_name(args[0])} to {type_name(args[1])}" if args else "mapping"
    if is_config_class(t):
        return t.__name__
    if isinstance(t, type) and issubclass(t, enum.Enum):
        return " | ".join(m.name for m in t)
    return getattr(t, "__name__", str(t).replace("typing.", ""))


def format_value(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, enum.Enum):
        return v.name
    if isinstance(v, str):
        return repr(v) if v == "" else v
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {format_value(x)}" for k, x in v.items()) + "}"
    if is_config_class(type(v)):
        return f"({type(v).__name__} defaults)"
    return repr(v)


def field_comments(cls) -> dict[str, str]:
    """For each field of ``cls``, the comments beside it and in the block just above it, read
    from the class's source (empty where the source cannot be read, as for compiled classes)."""
    try:
        lines, first = inspect.getsourcelines(cls)
    except (OSError, TypeError):
        return {}
    source = textwrap.dedent("".join(lines))
    comments = {}  # line number (1-based in source) -> comment text
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = (tok.string.lstrip("#").strip(), tok.line.strip().startswith("#"))
    (class_node,) = [n for n in ast.parse(source).body if isinstance(n, ast.ClassDef)][:1]
    out = {}
    previous_end = class_node.lineno
    for stmt in class_node.body:
        if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
            above = []
            line = stmt.lineno - 1
            while line > previous_end and line in comments and comments[line][1]:
                above.insert(0, comments[line][0])
                line -= 1
            beside = [comments[n][0] for n in range(stmt.lineno, stmt.end_lineno + 1)
                      if n in comments and not comments[n][1]]
            out[stmt.target.id] = " ".join(above + beside)
        previous_end = stmt.end_lineno
    return out


def default_instance(cls, given=None):
    """The instance whose values are the defaults shown: the parent field's default when it
    holds one (a scenario's own simulator defaults), else the class's."""
    if given is not None and isinstance(given, cls):
        return given
    try:
        return cls()
    except TypeError:
        return None


def field_default(cls, instance, name: str) -> str:
    if dataclasses.is_dataclass(cls):
        f = {f.name: f for f in dataclasses.fields(cls)}[name]
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            return "(required)"
    if instance is None:
        return ""
    return format_value(getattr(instance, name))


def field_description(cls, name: str, comments: dict[str, str]) -> str:
    if dataclasses.is_dataclass(cls):
        meta = {f.name: f.metadata for f in dataclasses.fields(cls)}[name]
        for key in ("doc", "description", "help"):
            if key in meta:
                unit = meta.get("unit")
                return f"{unit}; {meta[key]}" if unit else str(meta[key])
    if name in comments:
        return comments[name]
    attribute = getattr(cls, name, None)  # a bound config struct's property documents itself
    if isinstance(attribute, property) or type(attribute).__name__ == "property":
        return inspect.cleandoc(attribute.__doc__ or "").split("\n\n")[0].replace("\n", " ")
    return ""


def class_docstring(cls) -> str:
    doc = cls.__doc__ or ""
    if dataclasses.is_dataclass(cls) and doc.startswith(cls.__name__ + "("):
        return ""  # the signature dataclasses writes when a class has no docstring
    return inspect.cleandoc(doc)


def walk_schema(root) -> list[ClassDoc]:
    """Every config class reachable from ``root``, breadth first, with the YAML paths where it
    appears."""
    found: dict[type, ClassDoc] = {}
    queue = [(root, "", default_instance(root))]
    while queue:
        cls, path, instance = queue.pop(0)
        if cls in found:
            found[cls].paths.append(path)
            continue
        comments = field_comments(cls)
        docs = []
        for name, t in config_fields(cls):
            docs.append(FieldDoc(name, type_name(t), field_default(cls, instance, name),
                                 field_description(cls, name, comments)))
            for child in nested_classes(t):
                many = typing.get_origin(t) in (list, tuple) or any(
                    typing.get_origin(a) in (list, tuple) for a in typing.get_args(t))
                child_path = f"{path}.{name}" if path else name
                child_value = getattr(instance, name, None) if instance is not None else None
                queue.append((child, child_path + ("[]" if many else ""),
                              default_instance(child, child_value)))
        found[cls] = ClassDoc(cls, [path], class_docstring(cls), docs)
    return list(found.values())


def rst_text(s: str) -> str:
    """Plain text made safe inside reStructuredText: no markup is interpreted."""
    for c in "\\*`|_[]":
        s = s.replace(c, "\\" + c)
    return s


def rst_literal(s: str) -> str:
    return f"``{s}``" if s else ""


def schema_rst(root) -> list[str]:
    classes = walk_schema(root)
    anchors = {c.cls: f"schema-{c.cls.__name__.lower()}" for c in classes}
    lines = []
    for c in classes:
        title = c.cls.__name__
        lines += [f".. _{anchors[c.cls]}:", "", title, "-" * len(title), ""]
        where = ", ".join(rst_literal(p) for p in c.paths if p) or "the top level of a scenario file"
        lines += [f"Module ``{c.cls.__module__}``; in a scenario at {where}.", ""]
        if c.doc:
            lines += [rst_text(line) for line in c.doc.splitlines()] + [""]
        for f in c.fields:
            type_text = rst_literal(f.type)
            for child in classes:
                if child.cls.__name__ in f.type.split():
                    type_text = f":ref:`{f.type} <{anchors[child.cls]}>`"
            default = f", default {rst_literal(f.default)}" if f.default else ""
            description = f": {rst_text(f.description)}" if f.description else ""
            lines.append(f"- ``{f.name}`` ({type_text}{default}){description}")
        lines.append("")
    return lines


class ScenarioSchemaDirective(SphinxDirective):
    """``.. scenario-schema::`` in a reStructuredText page: the generated reference (its
    sections need the reStructuredText parser, hence the page is ``.rst``)."""

    def run(self):
        from diagrams.config.scenario import Scenario

        container = nodes.container()
        self.state.nested_parse(StringList(schema_rst(Scenario), "<scenario-schema>"),
                                self.content_offset, container, match_titles=True)
        return container.children


def setup(app):
    app.add_directive("scenario-schema", ScenarioSchemaDirective)
    return {"version": "1", "parallel_read_safe": True}
