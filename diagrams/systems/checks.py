"""What the config nodes' ``check(path, ...)`` methods share: ``ScenarioError`` and the
range checks, each message starting with the full YAML path of the field
(``contacts[0].end: ...``) and saying what is allowed there.

Every config dataclass of a subsystem lives next to the function that applies it
(``diagrams.systems.control``, ``measurement_chain``, ``observer_stack``, ...) and checks
itself there; ``diagrams.config.resolve.resolve_scenario`` calls the checks once, with the
values from elsewhere (the robot's joints and bodies, the duration, the sample rate) as
explicit arguments.
"""

from __future__ import annotations

import math


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the field."""


def positive(value, path: str, unit: str) -> None:
    if not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{path}: must be a positive number ({unit}), got {value!r}")


def non_negative(value, path: str) -> None:
    if not math.isfinite(value) or value < 0:
        raise ScenarioError(f"{path}: must be >= 0, got {value!r}")


def vector3(value, path: str) -> None:
    if len(value) != 3:
        raise ScenarioError(f"{path}: expected 3 numbers, got {len(value)}")


def one_of(value, allowed, path: str) -> None:
    if value not in allowed:
        raise ScenarioError(f"{path}: must be one of {', '.join(allowed)}; got {value!r}")


def known_body(name: str, bodies, label: str, path: str) -> None:
    if name not in bodies:
        raise ScenarioError(f"{path}: unknown body {name!r}; bodies of {label!r}: {', '.join(bodies)}")
