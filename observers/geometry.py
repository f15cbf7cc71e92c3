"""Collision shapes of a robot's links as primitives, and line-shape intersections.

Contact isolation (paper Sect. 5) intersects a line of action with the
links' geometry. The shapes are read from the plant's collision geometry
(``SceneGraph``), so any model works without extra configuration:
``Sphere``, ``Cylinder``, ``Capsule`` and ``Box`` are supported; a link
with another shape is reported, not skipped silently.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Sphere


@dataclasses.dataclass(frozen=True)
class Primitive:
    """A convex shape in its geometry frame G (centred, axis z for cylinders/capsules)."""

    kind: str  # sphere | cylinder | capsule | box
    radius: float = 0.0
    length: float = 0.0  # cylinder/capsule length along z
    size: tuple = (0.0, 0.0, 0.0)  # box edges
    R_LG: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))  # pose in the link frame L
    p_LG: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))


def link_primitives(plant, scene_graph, body) -> list[Primitive]:
    """The collision shapes of ``body`` as primitives (pose in the body frame)."""
    inspector = scene_graph.model_inspector()
    out = []
    for geometry in plant.GetCollisionGeometriesForBody(body):
        shape = inspector.GetShape(geometry)
        X = inspector.GetPoseInFrame(geometry)
        pose = dict(R_LG=X.rotation().matrix(), p_LG=X.translation())
        if isinstance(shape, Sphere):
            out.append(Primitive("sphere", radius=shape.radius(), **pose))
        elif isinstance(shape, Cylinder):
            out.append(Primitive("cylinder", radius=shape.radius(), length=shape.length(), **pose))
        elif isinstance(shape, Capsule):
            out.append(Primitive("capsule", radius=shape.radius(), length=shape.length(), **pose))
        elif isinstance(shape, Box):
            out.append(Primitive("box", size=tuple(shape.size()), **pose))
        else:
            raise ValueError(f"body {body.name()!r}: collision shape {type(shape).__name__} is not supported "
                             "for contact isolation (use sphere, cylinder, capsule or box)")
    return out


def _sphere(p, u, centre, r):
    """Parameters d where |p + d u - centre| = r (u unit)."""
    w = p - centre
    b = w @ u
    disc = b * b - (w @ w - r * r)
    if disc < 0:
        return []
    s = np.sqrt(disc)
    return [-b - s, -b + s]


def _side(p, u, r, half):
    """Infinite-cylinder side hits about z within |z| <= half."""
    a = u[0] ** 2 + u[1] ** 2
    if a < 1e-14:
        return []
    b = p[0] * u[0] + p[1] * u[1]
    c = p[0] ** 2 + p[1] ** 2 - r * r
    disc = b * b - a * c
    if disc < 0:
        return []
    s = np.sqrt(disc)
    return [d for d in ((-b - s) / a, (-b + s) / a) if abs(p[2] + d * u[2]) <= half + 1e-12]


def intersect(p, u, shape: Primitive) -> list[float]:
    """Sorted parameters ``d`` at which the line ``p + d u`` (in G) crosses ``shape``'s surface."""
    if shape.kind == "sphere":
        hits = _sphere(p, u, np.zeros(3), shape.radius)
    elif shape.kind == "cylinder":
        half, r = shape.length / 2, shape.radius
        hits = _side(p, u, r, half)
        if abs(u[2]) > 1e-14:
            for z in (-half, half):
                d = (z - p[2]) / u[2]
                q = p + d * u
                if q[0] ** 2 + q[1] ** 2 <= r * r + 1e-12:
                    hits.append(d)
    elif shape.kind == "capsule":
        half, r = shape.length / 2, shape.radius
        hits = _side(p, u, r, half)
        for z in (-half, half):
            centre = np.array([0.0, 0.0, z])
            hits += [d for d in _sphere(p, u, centre, r) if (p[2] + d * u[2] - z) * z >= 0]
    elif shape.kind == "box":
        lo, hi = -np.inf, np.inf
        for k in range(3):
            h = shape.size[k] / 2
            if abs(u[k]) < 1e-14:
                if abs(p[k]) > h:
                    return []
                continue
            a, b = (-h - p[k]) / u[k], (h - p[k]) / u[k]
            lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
        hits = [lo, hi] if lo <= hi else []
    else:  # pragma: no cover - link_primitives only makes the kinds above
        raise ValueError(shape.kind)
    return sorted(hits)


def entry_point(p_L, u_L, shapes: list[Primitive]):
    """Where a line, travelling along ``u_L`` (its force direction), enters the link.

    ``p_L``, ``u_L``: a point of the line and its unit direction in the link
    frame L. The entry point is the one where a force along ``u_L`` pushes
    into the surface; the exit point (where it would pull) is not used.
    Returns the point in L, or None.
    """
    best = None
    for shape in shapes:
        p_G = shape.R_LG.T @ (p_L - shape.p_LG)
        u_G = shape.R_LG.T @ u_L
        hits = intersect(p_G, u_G, shape)
        if hits and (best is None or hits[0] < best):
            best = hits[0]
    return None if best is None else p_L + best * u_L
