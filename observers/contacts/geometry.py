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


# -- surfaces: sample grids, signed distances, closest points (all vectorized over points) ------

def _fibonacci(count: int, upper_only: bool = False) -> np.ndarray:
    """``count`` unit vectors spread evenly over the sphere (or its z >= 0 half)."""
    k = np.arange(count) + 0.5
    z = 1.0 - k / count if upper_only else 1.0 - 2.0 * k / count
    rho = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def _disk(radius: float, spacing: float) -> np.ndarray:
    """(x, y) points covering a disk in rings about ``spacing`` apart."""
    rings = max(1, int(np.ceil(radius / spacing)))
    out = [np.zeros((1, 2))]
    for i in range(1, rings + 1):
        rho = radius * (i - 0.5) / rings if i < rings else radius * (rings - 0.5) / rings
        count = max(6, int(np.ceil(2 * np.pi * rho / spacing)))
        a = 2 * np.pi * (np.arange(count) + 0.5 * (i % 2)) / count
        out.append(rho * np.column_stack([np.cos(a), np.sin(a)]))
    return np.vstack(out)


def surface_grid(shape: Primitive, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points about ``spacing`` apart on ``shape``'s surface and their outward normals, in G."""
    if shape.kind == "sphere":
        n = _fibonacci(max(12, int(np.ceil(4 * np.pi * shape.radius ** 2 / spacing ** 2))))
        return shape.radius * n, n
    if shape.kind in ("cylinder", "capsule"):
        r, half = shape.radius, shape.length / 2
        around = max(8, int(np.ceil(2 * np.pi * r / spacing)))
        along = max(1, int(np.ceil(shape.length / spacing)))
        a = 2 * np.pi * np.arange(around) / around
        z = -half + shape.length * (np.arange(along) + 0.5) / along
        A, Z = np.meshgrid(a, z)
        normals = [np.column_stack([np.cos(A.ravel()), np.sin(A.ravel()), np.zeros(A.size)])]
        points = [np.column_stack([r * normals[0][:, :2], Z.ravel()])]
        for sign in (-1.0, 1.0):
            if shape.kind == "cylinder":
                xy = _disk(r, spacing)
                points.append(np.column_stack([xy, np.full(len(xy), sign * half)]))
                normals.append(np.tile([0.0, 0.0, sign], (len(xy), 1)))
            else:
                n = _fibonacci(max(6, int(np.ceil(2 * np.pi * r * r / spacing ** 2))), upper_only=True)
                n[:, 2] *= sign
                points.append(r * n + [0.0, 0.0, sign * half])
                normals.append(n)
        return np.vstack(points), np.vstack(normals)
    if shape.kind == "box":
        points, normals = [], []
        size = np.asarray(shape.size, float)
        for k in range(3):
            u, v = [j for j in range(3) if j != k]
            nu, nv = (max(1, int(np.ceil(size[j] / spacing))) for j in (u, v))
            U, V = np.meshgrid(size[u] * ((np.arange(nu) + 0.5) / nu - 0.5), size[v] * ((np.arange(nv) + 0.5) / nv - 0.5))
            for sign in (-1.0, 1.0):
                p = np.zeros((U.size, 3))
                p[:, u], p[:, v], p[:, k] = U.ravel(), V.ravel(), sign * size[k] / 2
                n = np.zeros((U.size, 3))
                n[:, k] = sign
                points.append(p)
                normals.append(n)
        return np.vstack(points), np.vstack(normals)
    raise ValueError(shape.kind)  # pragma: no cover - link_primitives only makes the kinds above


def signed_distance(p: np.ndarray, shape: Primitive) -> np.ndarray:
    """Signed distance (m, negative inside) from points ``p`` (N x 3, in G) to ``shape``."""
    if shape.kind == "sphere":
        return np.linalg.norm(p, axis=1) - shape.radius
    if shape.kind == "cylinder":
        dr = np.hypot(p[:, 0], p[:, 1]) - shape.radius
        dz = np.abs(p[:, 2]) - shape.length / 2
        return np.minimum(np.maximum(dr, dz), 0.0) + np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
    if shape.kind == "capsule":
        z = np.clip(p[:, 2], -shape.length / 2, shape.length / 2)
        return np.linalg.norm(p - np.column_stack([np.zeros((len(p), 2)), z]), axis=1) - shape.radius
    if shape.kind == "box":
        d = np.abs(p) - np.asarray(shape.size, float) / 2
        return np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(axis=1), 0.0)
    raise ValueError(shape.kind)  # pragma: no cover


def _unit_xy(p: np.ndarray) -> np.ndarray:
    rho = np.hypot(p[:, 0], p[:, 1])
    u = np.column_stack([p[:, 0], p[:, 1]]) / np.maximum(rho, 1e-300)[:, None]
    u[rho < 1e-12] = [1.0, 0.0]
    return u


def closest_surface_point(p: np.ndarray, shape: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """The points of ``shape``'s surface closest to ``p`` (N x 3, in G) and the outward normals there."""
    if shape.kind == "sphere":
        n = p / np.maximum(np.linalg.norm(p, axis=1), 1e-300)[:, None]
        n[np.linalg.norm(p, axis=1) < 1e-12] = [0.0, 0.0, 1.0]
        return shape.radius * n, n
    if shape.kind == "capsule":
        half = shape.length / 2
        axis = np.column_stack([np.zeros((len(p), 2)), np.clip(p[:, 2], -half, half)])
        w = p - axis
        norm = np.linalg.norm(w, axis=1)
        n = w / np.maximum(norm, 1e-300)[:, None]
        n[norm < 1e-12] = np.column_stack([_unit_xy(p), np.zeros(len(p))])[norm < 1e-12]
        return axis + shape.radius * n, n
    if shape.kind == "cylinder":
        r, half = shape.radius, shape.length / 2
        u = _unit_xy(p)
        rho = np.hypot(p[:, 0], p[:, 1])
        side = np.column_stack([r * u, np.clip(p[:, 2], -half, half)])
        side_n = np.column_stack([u, np.zeros(len(p))])
        sign = np.where(p[:, 2] >= 0, 1.0, -1.0)
        cap = np.column_stack([np.minimum(rho, r)[:, None] * u, sign * half])
        cap_n = np.column_stack([np.zeros((len(p), 2)), sign])
        use_cap = (np.linalg.norm(p - cap, axis=1) < np.linalg.norm(p - side, axis=1))[:, None]
        return np.where(use_cap, cap, side), np.where(use_cap, cap_n, side_n)
    if shape.kind == "box":
        half = np.asarray(shape.size, float) / 2
        inside = np.clip(p, -half, half)
        best, best_n, best_d = None, None, None
        for k in range(3):
            for sign in (-1.0, 1.0):
                q = inside.copy()
                q[:, k] = sign * half[k]
                d = np.linalg.norm(p - q, axis=1)
                n = np.zeros_like(p)
                n[:, k] = sign
                if best is None:
                    best, best_n, best_d = q, n, d
                else:
                    closer = (d < best_d)[:, None]
                    best, best_n, best_d = np.where(closer, q, best), np.where(closer, n, best_n), np.minimum(d, best_d)
        return best, best_n
    raise ValueError(shape.kind)  # pragma: no cover


def bounding_sphere(shape: Primitive) -> tuple[np.ndarray, float]:
    """Centre (in the link frame) and radius of a sphere that contains ``shape``."""
    if shape.kind == "sphere":
        radius = shape.radius
    elif shape.kind in ("cylinder", "capsule"):
        radius = np.hypot(shape.radius, shape.length / 2) + (shape.radius if shape.kind == "capsule" else 0.0)
    else:
        radius = float(np.linalg.norm(shape.size)) / 2
    return np.asarray(shape.p_LG, float), float(radius)


def surface_area(shape: Primitive) -> float:
    """Area of ``shape``'s surface, m^2."""
    if shape.kind == "sphere":
        return 4 * np.pi * shape.radius ** 2
    if shape.kind == "cylinder":
        return 2 * np.pi * shape.radius * (shape.length + shape.radius)
    if shape.kind == "capsule":
        return 2 * np.pi * shape.radius * (shape.length + 2 * shape.radius)
    a, b, c = shape.size
    return 2 * (a * b + b * c + a * c)


def random_surface_point(rng: np.random.Generator, shape: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """A point drawn uniformly on ``shape``'s surface and the outward normal there, in G."""
    def direction():
        v = rng.normal(size=3)
        return v / np.linalg.norm(v)

    if shape.kind == "sphere":
        n = direction()
        return shape.radius * n, n
    if shape.kind in ("cylinder", "capsule"):
        r, half = shape.radius, shape.length / 2
        side = 2 * np.pi * r * shape.length
        ends = np.pi * r * r if shape.kind == "cylinder" else 2 * np.pi * r * r
        pick = rng.uniform(0, side + 2 * ends)
        if pick < side:
            a = rng.uniform(0, 2 * np.pi)
            n = np.array([np.cos(a), np.sin(a), 0.0])
            return np.array([r * n[0], r * n[1], rng.uniform(-half, half)]), n
        sign = 1.0 if pick < side + ends else -1.0
        if shape.kind == "cylinder":
            rho, a = r * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
            return np.array([rho * np.cos(a), rho * np.sin(a), sign * half]), np.array([0.0, 0.0, sign])
        n = direction()
        n[2] = sign * abs(n[2])
        return np.array([0.0, 0.0, sign * half]) + r * n, n
    size = np.asarray(shape.size, float)
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]])
    k = int(rng.choice(3, p=areas / areas.sum()))
    sign = 1.0 if rng.uniform() < 0.5 else -1.0
    point = rng.uniform(-size / 2, size / 2)
    point[k] = sign * size[k] / 2
    n = np.zeros(3)
    n[k] = sign
    return point, n
