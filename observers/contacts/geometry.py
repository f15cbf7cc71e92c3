"""Collision shapes of a robot's links, and the geometry queries of contact isolation.

Contact isolation (paper Sect. 5) intersects a line of action with the
links' geometry. The shapes are read from the plant's collision geometry
(``SceneGraph``), so any model works without extra configuration:
``Sphere``, ``Cylinder``, ``Capsule`` and ``Box`` are handled analytically;
``Mesh`` and ``Convex`` as triangle meshes (``TriangleMesh``, loaded with
``trimesh``: OBJ, STL, and DAE where ``pycollada`` is installed; a
``Convex`` is the convex hull of its file, as Drake treats it). A link with
another shape, or a mesh file that cannot be read, is reported, not skipped
silently.

A link's surface is its own collision geometry and that of every body
welded to it (``WeldJoint``, any depth: a hand on a flange on the last
link), posed in the link's frame: a weld moves with the link, so a contact
on the hand is a contact on the link for the residuals. ``isolation_body``
says which link a body belongs to.

Every query works on a shape in its geometry frame G (m); ``Shape.R_LG``,
``Shape.p_LG`` pose G in the link frame L.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Capsule, Convex, Cylinder, Mesh, Sphere

import observers.kernels as kernels

MESH_SUFFIXES = (".obj", ".stl", ".dae")  # what ``load_mesh`` reads (.dae needs pycollada)
# A closed mesh with more faces is simplified for isolation: the fit's closest-point and ray queries grow
# with the faces (measured: ``benchmarks/mesh_isolation.py``).
MAX_SURFACE_FACES = 8000
ERROR_SAMPLE_POINTS = 500  # original vertices the simplification's surface error is measured on
GRID_SEED = 20210301  # the fixed seed of a mesh's sampling grid: the same grid in every process


class TriangleMesh:
    """A triangle mesh in its geometry frame G (m), faces wound counter-clockwise seen from outside.

    ``closed``: every edge is shared by exactly two faces with opposite
    orientations (an oriented closed surface): a point is inside when it is
    behind the pseudonormal of its closest feature, exactly. An open mesh has no inside of its own: its inside
    is taken to be its convex hull's (which is also what Drake's proximity
    queries use for a ``Mesh``), so points in the hull count as covered.
    ``has_interior``: False for a flat mesh (a hull of zero volume).
    ``note``: what loading did to the file's surface (``load_mesh``), or empty.
    """

    note = ""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, source: str, hull=None):
        vertices = np.asarray(vertices, float)
        faces = np.asarray(faces, np.int64).reshape(-1, 3)
        a, b, c = (vertices[faces[:, k]] for k in range(3))
        twice_area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        extent = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) if len(vertices) else 0.0
        faces = faces[twice_area > 1e-12 * extent ** 2]  # zero-area faces have no normal and no area
        if len(faces) == 0:
            raise ValueError(f"{source}: no triangle of nonzero area")
        self.source, self.vertices, self.faces = source, vertices, faces
        self.closed = _closed(faces)
        if _signed_volume(vertices, faces) < 0:  # wound inside out: outward normals need the other winding
            faces = self.faces = faces[:, ::-1].copy()
        self.a, b, c = (vertices[faces[:, k]] for k in range(3))
        self.e1, self.e2 = b - self.a, c - self.a
        cross = np.cross(self.e1, self.e2)
        self.twice_area = np.linalg.norm(cross, axis=1)
        self.normals = cross / self.twice_area[:, None]
        self.areas = 0.5 * self.twice_area
        self.cumulative_area = np.cumsum(self.areas)
        self.area = float(self.cumulative_area[-1])
        used = vertices[np.unique(faces)]
        self.lo, self.hi = used.min(axis=0), used.max(axis=0)
        self.extent = float(np.linalg.norm(self.hi - self.lo))
        self.centre = 0.5 * (self.lo + self.hi)
        self.radius = float(np.max(np.linalg.norm(used - self.centre, axis=1)))
        # For the closest-point queries, as matrix products: w . e = p . e - a . e for w = p - a.
        self.d00 = np.sum(self.e1 * self.e1, axis=1)
        self.d01 = np.sum(self.e1 * self.e2, axis=1)
        self.d11 = np.sum(self.e2 * self.e2, axis=1)
        e3 = self.e2 - self.e1
        self.d33 = np.sum(e3 * e3, axis=1)
        self.inv_den = 1.0 / (self.d00 * self.d11 - self.d01 ** 2)
        # Each face's bounding sphere: the closest-point search skips the faces it proves too far.
        self.centroids = self.a + (self.e1 + self.e2) / 3.0
        self.face_radius = np.sqrt(np.max([np.sum((self.a - self.centroids) ** 2, axis=1),
                                           np.sum((self.a + self.e1 - self.centroids) ** 2, axis=1),
                                           np.sum((self.a + self.e2 - self.centroids) ** 2, axis=1)], axis=0))
        self.leaf_faces, self.leaf_centres, self.leaf_radius = _leaves(self.centroids, self.face_radius)
        self.node_leaves, self.node_centres, self.node_radius = _nodes(self.leaf_centres, self.leaf_radius)
        if self.closed:
            self.vertex_normals, self.edge_normals = _pseudonormals(vertices, faces, self.normals)
        # The convex hull as half-spaces n . x <= offset (for the inside of an open mesh).
        self.hull_normals, self.hull_offsets = hull if hull is not None else (np.zeros((0, 3)), np.zeros(0))
        self.has_interior = self.closed or len(self.hull_offsets) >= 4


LEAF_FACES = 32  # faces per leaf of a mesh's bounding-sphere tree (one level: sqrt-like cost per query)


def _leaves(centroids: np.ndarray, radius: np.ndarray):
    """Faces split into leaves of at most ``LEAF_FACES`` by recursive median cuts of their centroids
    along the widest axis; each leaf with a sphere holding its faces' spheres. Returns (leaf x
    LEAF_FACES face indices, -1 padded; leaf centres; leaf radii)."""
    groups, leaves = [np.arange(len(centroids))], []
    while groups:
        g = groups.pop()
        if len(g) <= LEAF_FACES:
            leaves.append(g)
            continue
        c = centroids[g]
        order = g[np.argsort(c[:, np.argmax(c.max(axis=0) - c.min(axis=0))], kind="stable")]
        groups += [order[:len(order) // 2], order[len(order) // 2:]]
    faces = np.full((len(leaves), LEAF_FACES), -1, np.int64)
    centres, radii = np.zeros((len(leaves), 3)), np.zeros(len(leaves))
    for k, g in enumerate(leaves):
        faces[k, :len(g)] = g
        centres[k] = 0.5 * (centroids[g].min(axis=0) + centroids[g].max(axis=0))
        radii[k] = np.max(np.linalg.norm(centroids[g] - centres[k], axis=1) + radius[g])
    return faces, centres, radii


def _nodes(leaf_centres: np.ndarray, leaf_radius: np.ndarray):
    """The leaves grouped into about sqrt(leaves) nodes of consecutive leaves (``_leaves`` makes
    neighbours consecutive), each with a sphere holding its leaves' spheres: a second level of the
    tree, so that a query of a large mesh measures about 2 sqrt(leaves) spheres, not every leaf.
    Returns (node x size leaf indices, -1 padded; node centres; node radii)."""
    size = max(1, int(np.ceil(np.sqrt(len(leaf_centres)))))
    groups = [np.arange(k, min(k + size, len(leaf_centres))) for k in range(0, len(leaf_centres), size)]
    leaves = np.full((len(groups), size), -1, np.int64)
    centres, radii = np.zeros((len(groups), 3)), np.zeros(len(groups))
    for k, g in enumerate(groups):
        leaves[k, :len(g)] = g
        lo, hi = (leaf_centres[g] - leaf_radius[g, None]).min(axis=0), (leaf_centres[g] + leaf_radius[g, None]).max(axis=0)
        centres[k] = 0.5 * (lo + hi)
        radii[k] = np.max(np.linalg.norm(leaf_centres[g] - centres[k], axis=1) + leaf_radius[g])
    return leaves, centres, radii


def _closed(faces: np.ndarray) -> bool:
    """Whether every directed edge occurs once and its reverse once: a closed, consistently wound surface."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = edges[:, 0] * (faces.max() + 1) + edges[:, 1]
    reverse = edges[:, 1] * (faces.max() + 1) + edges[:, 0]
    unique = np.unique(key)
    return len(unique) == len(key) and np.array_equal(unique, np.unique(reverse))


def _pseudonormals(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray):
    """Angle-weighted vertex normals (V x 3) and edge normals (F x 3 x 3: per face, edges v0v1, v1v2,
    v2v0; the sum of the two faces' normals) of a closed mesh. Behind the pseudonormal of a point's
    closest feature (face, edge or vertex) is inside (Baerentzen and Aanaes 2005), exactly."""
    corners = vertices[faces]  # F x 3 x 3
    vertex_normals = np.zeros_like(vertices)
    for k in range(3):
        u, v = corners[:, (k + 1) % 3] - corners[:, k], corners[:, (k + 2) % 3] - corners[:, k]
        cosine = np.sum(u * v, axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        np.add.at(vertex_normals, faces[:, k], np.arccos(np.clip(cosine, -1.0, 1.0))[:, None] * normals)
    edges = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1)  # F x 3 x 2
    key = np.sort(edges, axis=2).reshape(-1, 2)
    _, group = np.unique(key, axis=0, return_inverse=True)
    sums = np.zeros((group.max() + 1, 3))
    np.add.at(sums, group.ravel(), np.repeat(normals, 3, axis=0))
    return vertex_normals, sums[group.ravel()].reshape(-1, 3, 3)


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume enclosed by the faces (m^3), negative when they are wound inside out (about the centroid
    of the vertices, so an open mesh's value is still a fair sign of its winding)."""
    centre = vertices.mean(axis=0)
    a, b, c = (vertices[faces[:, k]] - centre for k in range(3))
    return float(np.sum(a * np.cross(b, c)) / 6.0)


def _drake_hull(vertices: np.ndarray, faces: np.ndarray, description: str):
    """The convex hull of the vertices, from Drake (the hull its proximity engine uses), as
    (vertices, triangles, (unit outward normals, offsets)); None when it has no volume."""
    from pydrake.common import MemoryFile
    from pydrake.geometry import InMemoryMesh

    text = "".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in vertices) + \
        "".join(f"f {i + 1} {j + 1} {k + 1}\n" for i, j, k in faces)
    try:
        hull = Mesh(InMemoryMesh(mesh_file=MemoryFile(text, ".obj", description)), 1.0).GetConvexHull()
    except RuntimeError:  # too few or collinear points: Drake finds no hull
        return None
    points = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    extent = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    data, triangles, normals, offsets, k = hull.face_data(), [], [], [], 0
    for face in range(hull.num_faces()):
        count = data[k]
        polygon = data[k + 1:k + 1 + count]
        triangles += [(polygon[0], polygon[j], polygon[j + 1]) for j in range(1, count - 1)]
        n = np.asarray(hull.face_normal(face), float)
        normals.append(n)
        offsets.append(float(n @ points[polygon[0]]))
        k += 1 + count
    triangles = np.array(triangles)
    if abs(_signed_volume(points, triangles)) <= 1e-9 * extent ** 3:  # flat input: Drake returns a flat "hull"
        return None
    return points, triangles, (np.array(normals), np.array(offsets))


@functools.lru_cache(maxsize=None)
def load_mesh(path: str, scale: tuple, convex: bool = False) -> TriangleMesh:
    """The triangle mesh of file ``path`` scaled by ``scale`` (3 factors), in its geometry frame (m).

    ``convex``: the convex hull of the file instead (a Drake ``Convex``).
    An open mesh (not a closed, consistently wound surface: its face normals do not say which
    side is out) is its convex hull too, which is what Drake's contact queries use for it. A
    closed mesh of more than ``MAX_SURFACE_FACES`` faces is simplified to about that many
    (quadric decimation, ``fast_simplification``), which bounds the fit's cost; its ``note`` says
    how far the simplified surface is from the file's vertices (the largest distance over
    ``ERROR_SAMPLE_POINTS`` of them). Loaded once per process per (path, scale, convex). Raises
    ValueError when the file cannot be read or holds no triangles.
    """
    import trimesh

    suffix = Path(path).suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise ValueError(f"mesh file {path!r}: format {suffix or '(none)'} is not supported for contact isolation "
                         f"(use {', '.join(MESH_SUFFIXES)})")
    if not Path(path).is_file():
        raise ValueError(f"mesh file {path!r} does not exist")
    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as error:  # trimesh raises what its readers raise; the caller needs to know the file
        raise ValueError(f"mesh file {path!r} cannot be read: {type(error).__name__}: {error}") from error
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), float) * np.asarray(scale, float)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), np.int64)
    if len(faces) == 0:
        raise ValueError(f"mesh file {path!r} holds no triangles")
    source = f"{path} (scale {', '.join(f'{s:g}' for s in scale)})"
    hull = _drake_hull(vertices, faces, source)
    if convex:
        if hull is None:
            raise ValueError(f"mesh file {path!r}: its convex hull has no volume")
        hull_vertices, hull_faces, planes = hull
        return TriangleMesh(hull_vertices, hull_faces, f"convex hull of {source}", planes)
    mesh = TriangleMesh(vertices, faces, source, None if hull is None else hull[2])
    if not mesh.closed and hull is not None:
        hull_vertices, hull_faces, planes = hull
        out = TriangleMesh(hull_vertices, hull_faces, f"convex hull of {source}", planes)
        out.note = (f"{Path(path).name}: an open mesh ({len(mesh.faces)} faces, no consistent outside): its convex "
                    f"hull ({len(out.faces)} faces) is the isolation surface, as in Drake's contact queries")
        return out
    if mesh.closed and len(mesh.faces) > MAX_SURFACE_FACES:
        return _simplified(mesh, path, source, hull)
    return mesh


def _simplified(mesh: TriangleMesh, path: str, source: str, hull) -> TriangleMesh:
    """``mesh`` decimated to about ``MAX_SURFACE_FACES`` faces, with its surface error in ``note``;
    ``mesh`` itself when the decimation does not give a closed surface."""
    import fast_simplification

    used = np.unique(mesh.faces)
    vertices, faces = fast_simplification.simplify(mesh.vertices[used].astype(np.float64),
                                                   np.searchsorted(used, mesh.faces).astype(np.int64),
                                                   target_reduction=1.0 - MAX_SURFACE_FACES / len(mesh.faces))
    try:
        out = TriangleMesh(vertices, faces, f"{source}, simplified", None if hull is None else hull[2])
    except ValueError:
        out = None
    if out is None or not out.closed:
        mesh.note = (f"{Path(path).name}: {len(mesh.faces)} faces kept (their simplification is not a closed "
                     f"surface): isolation on it is slow")
        return mesh
    # Both ways: the file's vertices to the simplified surface, and (fewer: each costs a pass over the
    # file's faces) the simplified vertices to the file's surface.
    step = max(1, len(used) // ERROR_SAMPLE_POINTS)
    kept = np.unique(out.faces)
    error = max(float(np.max(_mesh_closest(mesh.vertices[used[::step]], out)[2])),
                float(np.max(_mesh_closest(out.vertices[kept[::max(1, 5 * len(kept) // ERROR_SAMPLE_POINTS)]],
                                           mesh)[2])))
    out.note = (f"{Path(path).name}: simplified from {len(mesh.faces)} to {len(out.faces)} faces for isolation, "
                f"the surfaces within {1e3 * error:.2g} mm of each other (largest over sampled vertices)")
    out.simplification_error = error
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class Shape:
    """A collision shape in its geometry frame G (centred, axis z for cylinders/capsules; a mesh as in its file)."""

    kind: str  # sphere | cylinder | capsule | box | mesh
    radius: float = 0.0
    length: float = 0.0  # cylinder/capsule length along z
    size: tuple = (0.0, 0.0, 0.0)  # box edges
    R_LG: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))  # pose in the link frame L
    p_LG: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    mesh: TriangleMesh | None = None  # kind mesh
    body: str = ""  # the body whose geometry it is (the link, or a body welded to it)


def _mesh_file(shape) -> tuple[str, tuple]:
    """File path and 3 scale factors of a Drake ``Mesh`` or ``Convex``."""
    source = shape.source() if hasattr(shape, "source") else None
    if source is not None and not source.is_path():
        raise ValueError(f"an in-memory {type(shape).__name__} ({source.description()}) is not supported; "
                         "give the mesh as a file")
    path = str(source.path()) if source is not None else shape.filename()
    scale = tuple(float(s) for s in shape.scale3()) if hasattr(shape, "scale3") else (float(shape.scale()),) * 3
    return path, scale


def _welded_bodies(plant, body) -> list:
    """``body`` and the bodies welded to it (any depth), ``body`` first, then by index; never the world."""
    world = plant.world_body().index()
    others = sorted((b for b in plant.GetBodiesWeldedTo(body) if b.index() not in (body.index(), world)),
                    key=lambda b: b.index())
    return [body] + others


def link_shapes(plant, scene_graph, body) -> list[Shape]:
    """The collision shapes of ``body`` and of every body welded to it, posed in ``body``'s frame L.

    ``plant`` must be finalized and registered with ``scene_graph``. A
    welded body's pose in L is the plant's default-context one (a weld's
    is constant). ``body``'s own shapes come first. Raises ValueError, naming
    the body and the shape or file, for a shape that is not supported.
    """
    inspector = scene_graph.model_inspector()
    context = None
    out = []
    for other in _welded_bodies(plant, body):
        if other.index() == body.index():
            R_LO, p_LO = np.eye(3), np.zeros(3)
        else:
            context = context or plant.CreateDefaultContext()
            X = plant.CalcRelativeTransform(context, body.body_frame(), other.body_frame())
            R_LO, p_LO = X.rotation().matrix(), X.translation()
        for geometry in plant.GetCollisionGeometriesForBody(other):
            shape = inspector.GetShape(geometry)
            X = inspector.GetPoseInFrame(geometry)
            pose = dict(R_LG=R_LO @ X.rotation().matrix(), p_LG=R_LO @ X.translation() + p_LO, body=other.name())
            where = f"body {other.name()!r}" + (f" (welded to {body.name()!r})" if other.index() != body.index() else "")
            if isinstance(shape, Sphere):
                out.append(Shape("sphere", radius=shape.radius(), **pose))
            elif isinstance(shape, Cylinder):
                out.append(Shape("cylinder", radius=shape.radius(), length=shape.length(), **pose))
            elif isinstance(shape, Capsule):
                out.append(Shape("capsule", radius=shape.radius(), length=shape.length(), **pose))
            elif isinstance(shape, Box):
                out.append(Shape("box", size=tuple(shape.size()), **pose))
            elif isinstance(shape, (Mesh, Convex)):
                try:
                    path, scale = _mesh_file(shape)
                    mesh = load_mesh(path, scale, isinstance(shape, Convex))
                except ValueError as error:
                    raise ValueError(f"{where}: collision {type(shape).__name__}: {error}") from error
                out.append(Shape("mesh", mesh=mesh, **pose))
            else:
                raise ValueError(f"{where}: collision shape {type(shape).__name__} is not supported for contact "
                                 "isolation (use sphere, cylinder, capsule, box, mesh or convex)")
    return out


def isolation_body(plant, body, bodies) -> tuple[int, np.ndarray, np.ndarray]:
    """Which of ``bodies`` (the isolation's: base and links) ``body`` belongs to, and its pose there.

    A body belongs to the one of ``bodies`` it is, or is welded to (any
    depth). Returns (index into ``bodies``, ``R_LB``, ``p_LB``): a point
    ``p_B`` of ``body`` is ``R_LB p_B + p_LB`` in that body's frame L (m).
    Raises ValueError when it belongs to none.
    """
    for i, candidate in enumerate(bodies):
        if body.index() == candidate.index():
            return i, np.eye(3), np.zeros(3)
    welded = {b.index() for b in plant.GetBodiesWeldedTo(body)}
    for i, candidate in enumerate(bodies):
        if candidate.index() in welded:
            X = plant.CalcRelativeTransform(plant.CreateDefaultContext(), candidate.body_frame(), body.body_frame())
            return i, X.rotation().matrix(), X.translation()
    raise ValueError(f"body {body.name()!r} is neither one of the isolation's bodies "
                     f"({', '.join(b.name() for b in bodies)}) nor welded to one")


# -- line intersections ------------------------------------------------------------------------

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


def _cross_with(u: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Row-wise ``u x B[k]`` for one vector ``u`` and rows ``B`` (N, 3)."""
    return np.column_stack([u[1] * B[:, 2] - u[2] * B[:, 1], u[2] * B[:, 0] - u[0] * B[:, 2],
                            u[0] * B[:, 1] - u[1] * B[:, 0]])


def _mesh_hits(p, u, m: TriangleMesh) -> list[float]:
    """Parameters d where the line ``p + d u`` crosses the triangles of ``m`` (Moller-Trumbore, all faces).

    A crossing through an edge or vertex shared by several faces is counted
    once: hits within 1e-10 of the mesh's size that cross the same way (in
    or out) are one. A tangent touch (in and out at one d) stays two.
    """
    pvec = _cross_with(u, m.e2)
    det = np.sum(m.e1 * pvec, axis=1)  # = -2 area (u . n): > 0 where the line enters
    ok = np.abs(det) > 1e-12 * m.twice_area
    inv = 1.0 / np.where(ok, det, 1.0)
    t = p - m.a
    bu = np.sum(t * pvec, axis=1) * inv
    q = np.cross(t, m.e1)
    bv = (q @ u) * inv
    tol = 1e-12  # barycentric: a line through an edge hits both faces rather than neither
    hit = ok & (bu >= -tol) & (bv >= -tol) & (bu + bv <= 1.0 + tol)
    if not hit.any():
        return []
    d = np.sum(m.e2[hit] * q[hit], axis=1) * inv[hit]
    entering = det[hit] > 0
    order = np.argsort(d, kind="stable")
    d, entering = d[order], entering[order]
    keep = np.r_[True, (np.diff(d) > 1e-10 * m.extent) | (entering[1:] != entering[:-1])]
    return list(d[keep])


def intersect(p, u, shape: Shape) -> list[float]:
    """Sorted parameters ``d`` at which the line ``p + d u`` (in G, u unit) crosses ``shape``'s surface."""
    if shape.kind == "mesh":
        return _mesh_hits(np.asarray(p, float), np.asarray(u, float), shape.mesh)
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
    else:  # pragma: no cover - link_shapes only makes the kinds above
        raise ValueError(shape.kind)
    return sorted(hits)


def entry_points(p_L, u_L, shapes: list[Shape]) -> list:
    """Every point where a line travelling along ``u_L`` enters the link (``entry_point``'s, and
    the later entries where a non-convex shape takes the line in again after it left), in the
    order along ``u_L``: a pushing force along the line gives the same residuals at each."""
    found = []
    for shape in shapes:
        p_G = shape.R_LG.T @ (p_L - shape.p_LG)
        hits = intersect(p_G, shape.R_LG.T @ u_L, shape)
        found += hits[0::2] if len(hits) % 2 == 0 else hits[:1]  # in, out, in, out...; odd: grazing
    return [p_L + d * u_L for d in sorted(found)]


def entry_point(p_L, u_L, shapes: list[Shape]):
    """Where a line, travelling along ``u_L`` (its force direction), enters the link.

    ``p_L``, ``u_L``: a point of the line and its unit direction in the link
    frame L. The entry point is the one where a force along ``u_L`` pushes
    into the surface; the exit point (where it would pull) is not used.
    Returns the point in L, or None.
    """
    points = entry_points(p_L, u_L, shapes)
    return points[0] if points else None


# -- triangle meshes: closest points and inside ------------------------------------------------

_CHUNK = 200_000  # points x faces per block of the closest-point search (a few MB per temporary)


def _mesh_closest(p: np.ndarray, m: TriangleMesh):
    """Per point of ``p`` (N x 3, in G): the closest point of the mesh, its face, the distance, and
    (closed meshes; else None) the pseudonormal of the closest feature. Exact (no sampling).

    The faces a point can be closest to are those whose bounding sphere comes within the
    smallest upper bound (distance to a sphere's centre plus its radius) of it, found leaf by
    leaf (``_leaves``): the leaves' spheres first, then the faces of the leaves that can hold
    the closest one, and the exact distances only for those faces. Their squared distances round
    at about 1e-16 of ``|p|^2``; they only pick the face, and the point and distance are then
    computed directly on it.
    """
    p = np.ascontiguousarray(p, dtype=float)
    slack = 1e-7 + 1e-9 * m.extent  # the centre distances' rounding, far below any face's size
    if kernels.compiled():
        face = kernels.closest_faces(p, m.a, m.e1, m.e2, m.normals, m.d00, m.d01, m.d11, m.d33, m.inv_den,
                                     m.centroids, m.face_radius, m.leaf_faces, m.leaf_centres, m.leaf_radius,
                                     m.node_leaves, m.node_centres, m.node_radius, slack)
    else:
        face = _closest_faces_numpy(p, m, slack)
    points, distance, pseudonormals = _on_face(p, m, face)
    return points, face, distance, pseudonormals


def _closest_faces_numpy(p: np.ndarray, m: TriangleMesh, slack: float) -> np.ndarray:
    """The reference of ``kernels.closest_faces``: the same faces, by the same values, vectorized."""
    n = len(p)
    face = np.empty(n, np.int64)

    def distances(x, centres):
        return np.sqrt(np.maximum(np.sum(x * x, axis=1)[:, None] - 2.0 * (x @ centres.T)
                                  + np.sum(centres * centres, axis=1), 0.0))

    step = max(1, _CHUNK // (len(m.leaf_centres) * LEAF_FACES))
    for lo in range(0, n, step):
        x = p[lo:lo + step]
        dl = distances(x, m.leaf_centres)
        # An upper bound from the faces of the nearest leaf (tighter than any leaf sphere's), then every
        # leaf whose sphere comes within it.
        near = m.leaf_faces[np.argmin(dl, axis=1)]
        gap = np.linalg.norm(x[:, None] - m.centroids[near], axis=2) + m.face_radius[near]
        bound = np.min(np.where(near >= 0, gap, np.inf), axis=1)
        k, leaf = np.nonzero(dl - m.leaf_radius <= bound[:, None] + slack)
        k, f = np.repeat(k, LEAF_FACES), m.leaf_faces[leaf].ravel()
        k, f = k[f >= 0], f[f >= 0]
        dc = np.linalg.norm(x[k] - m.centroids[f], axis=1)
        upper = np.full(len(x), np.inf)
        np.minimum.at(upper, k, dc + m.face_radius[f])
        keep = dc - m.face_radius[f] <= upper[k] + slack
        k, f = k[keep], f[keep]
        w = x[k] - m.a[f]
        pe1, pe2 = np.sum(w * m.e1[f], axis=1), np.sum(w * m.e2[f], axis=1)
        ww, wn = np.sum(w * w, axis=1), np.sum(w * m.normals[f], axis=1)
        d00, d01, d11, d33 = m.d00[f], m.d01[f], m.d11[f], m.d33[f]
        s = (d11 * pe1 - d01 * pe2) * m.inv_den[f]
        t = (d00 * pe2 - d01 * pe1) * m.inv_den[f]
        inside = (s >= 0) & (t >= 0) & (s + t <= 1)
        s1 = np.clip(pe1 / d00, 0.0, 1.0)
        best = ww - 2 * s1 * pe1 + s1 * s1 * d00
        t2 = np.clip(pe2 / d11, 0.0, 1.0)
        best = np.minimum(best, ww - 2 * t2 * pe2 + t2 * t2 * d11)
        b3 = pe2 - pe1 - d01 + d00  # (w - e1) . (e2 - e1)
        s3 = np.clip(b3 / d33, 0.0, 1.0)
        best = np.minimum(best, ww - 2 * pe1 + d00 - 2 * s3 * b3 + s3 * s3 * d33)
        value = np.where(inside, wn * wn, best)
        # Per point its best candidate (ties: the lowest face index, as an argmin over every face).
        order = np.lexsort((f, value, k))
        first = order[np.r_[True, k[order][1:] != k[order][:-1]]]
        face[lo + k[first]] = f[first]
    return face


def _on_face(p: np.ndarray, m: TriangleMesh, face: np.ndarray):
    """Closest points of faces ``face`` to points ``p`` (N x 3, in G), the distances, and (closed
    meshes; else None) the pseudonormal of the feature (the face, an edge or a vertex) each lies on."""
    if kernels.compiled():  # the same arithmetic in one compiled call (kernels.on_faces)
        edge_normals = m.edge_normals if m.closed else np.zeros((1, 3, 3))
        vertex_normals = m.vertex_normals if m.closed else np.zeros((1, 3))
        points, distance, normal = kernels.on_faces(np.ascontiguousarray(p, float), np.asarray(face, np.int64), m.a,
                                                    m.e1, m.e2, m.d00, m.d01, m.d11, m.d33, m.inv_den, m.normals,
                                                    m.faces, edge_normals, vertex_normals, m.closed)
        return points, distance, normal if m.closed else None
    return _on_face_numpy(p, m, face)


def _on_face_numpy(p: np.ndarray, m: TriangleMesh, face: np.ndarray):
    """The reference of ``kernels.on_faces``: ``_on_face`` vectorized."""
    a, e1, e2 = m.a[face], m.e1[face], m.e2[face]
    w = p - a
    we1, we2 = np.sum(w * e1, axis=1), np.sum(w * e2, axis=1)
    d00, d01, d11 = m.d00[face], m.d01[face], m.d11[face]
    s = (d11 * we1 - d01 * we2) * m.inv_den[face]
    t = (d00 * we2 - d01 * we1) * m.inv_den[face]
    interior = (s >= 0) & (t >= 0) & (s + t <= 1)
    e3 = e2 - e1
    # Edges v0v1, v0v2, v1v2 by their parameter from the first vertex: 0 or 1 exactly at a vertex.
    params = [np.clip(we1 / d00, 0, 1), np.clip(we2 / d11, 0, 1),
              np.clip(np.sum((w - e1) * e3, axis=1) / m.d33[face], 0, 1)]
    candidates = [a + s[:, None] * e1 + t[:, None] * e2, a + params[0][:, None] * e1, a + params[1][:, None] * e2,
                  a + e1 + params[2][:, None] * e3]
    gaps = np.array([np.sum((p - c) ** 2, axis=1) for c in candidates])
    gaps[0] = np.where(interior, gaps[0], np.inf)
    pick = np.argmin(gaps, axis=0)
    points = candidates[0].copy()
    for k in (1, 2, 3):
        points[pick == k] = candidates[k][pick == k]
    distance = np.linalg.norm(p - points, axis=1)
    if not m.closed:
        return points, distance, None
    normal = m.normals[face].copy()
    corners = m.faces[face]
    for k, edge, (start, end) in ((1, 0, (0, 1)), (2, 2, (0, 2)), (3, 1, (1, 2))):
        on = pick == k
        if not on.any():
            continue
        u = params[k - 1]
        for mask, value in ((on & (u > 0) & (u < 1), m.edge_normals[face, edge]),
                            (on & (u == 0), m.vertex_normals[corners[:, start]]),
                            (on & (u == 1), m.vertex_normals[corners[:, end]])):
            normal[mask] = value[mask]
    return points, distance, normal


def _mesh_inside(p: np.ndarray, m: TriangleMesh, points=None, pseudonormals=None) -> np.ndarray:
    """Whether points (N x 3, in G) are inside the mesh.

    Closed: behind the pseudonormal of the closest feature (``points``,
    ``pseudonormals`` from ``_mesh_closest``; computed when not given),
    exactly. Open: inside its convex hull (see ``TriangleMesh``).
    """
    if not m.has_interior:
        return np.zeros(len(p), bool)
    if not m.closed:
        return np.all(p @ m.hull_normals.T <= m.hull_offsets, axis=1)
    if points is None:
        points, _, _, pseudonormals = _mesh_closest(p, m)
    return np.sum((p - points) * pseudonormals, axis=1) < 0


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


def _mesh_samples(m: TriangleMesh, rng: np.random.Generator, count: int):
    """``count`` points drawn uniformly by area on the mesh, and their faces."""
    face = np.minimum(np.searchsorted(m.cumulative_area, rng.uniform(0, m.area, count), side="right"), len(m.a) - 1)
    s, t = rng.uniform(size=count), rng.uniform(size=count)
    flip = s + t > 1  # fold the unit square onto the triangle: uniform on it
    s, t = np.where(flip, 1 - s, s), np.where(flip, 1 - t, t)
    return m.a[face] + s[:, None] * m.e1[face] + t[:, None] * m.e2[face], face


MAX_GRID_CANDIDATES = 6000  # thinning compares every pair of candidates (bits): beyond this, a plain area sample


def _mesh_grid(m: TriangleMesh, spacing: float):
    """Points on the mesh about ``spacing`` apart (none closer) and their face normals.

    Area-uniform candidates (8 per ``spacing^2``, from the fixed seed
    ``GRID_SEED``: the same grid in every process) thinned greedily so
    that no two kept points are closer than ``spacing`` and every candidate
    is within ``spacing`` of a kept one (Poisson-disk sampling by
    elimination). Past ``MAX_GRID_CANDIDATES`` candidates (a grid much finer
    than the isolation's), one area-uniform point per ``spacing^2``, not
    thinned.
    """
    rng = np.random.default_rng(GRID_SEED)
    count = max(1, int(np.ceil(8 * m.area / spacing ** 2)))
    if count > MAX_GRID_CANDIDATES:
        points, face = _mesh_samples(m, rng, max(1, count // 8))
        return points, m.normals[face]
    points, face = _mesh_samples(m, rng, count)
    square = np.sum(points * points, axis=1)
    close = np.empty((count, count), bool)
    for lo in range(0, count, 512):  # by blocks of rows: count^2 booleans, not count^2 x 3 floats
        block = points[lo:lo + 512]
        close[lo:lo + 512] = square[lo:lo + 512, None] + square[None] - 2.0 * block @ points.T < spacing ** 2
    removed = np.zeros(count, bool)
    keep = []
    for k in range(count):
        if not removed[k]:
            keep.append(k)
            removed |= close[k]
    return points[keep], m.normals[face[keep]]


def surface_grid(shape: Shape, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points about ``spacing`` apart on ``shape``'s surface and their outward normals, in G."""
    if shape.kind == "mesh":
        return _mesh_grid(shape.mesh, spacing)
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
    raise ValueError(shape.kind)  # pragma: no cover - link_shapes only makes the kinds above


def signed_distance(p: np.ndarray, shape: Shape) -> np.ndarray:
    """Signed distance (m, negative inside) from points ``p`` (N x 3, in G) to ``shape``.

    A mesh: the exact distance to its triangles, negative inside (a closed
    mesh: its own inside; an open one: inside its convex hull, see
    ``TriangleMesh``).
    """
    if shape.kind == "mesh":
        p = np.asarray(p, float)
        points, _, distance, pseudonormals = _mesh_closest(p, shape.mesh)
        return np.where(_mesh_inside(p, shape.mesh, points, pseudonormals), -distance, distance)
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


def within(p: np.ndarray, shape: Shape, tolerance: float) -> np.ndarray:
    """Mask of the points ``p`` (N x 3, in G) whose signed distance to ``shape`` is below ``tolerance`` (m).

    The same as ``signed_distance(p, shape) < tolerance``; on a mesh only
    the points within ``tolerance`` of its bounding box are measured.
    """
    if shape.kind != "mesh":
        return signed_distance(p, shape) < tolerance
    m = shape.mesh
    out = np.zeros(len(p), bool)
    near = np.flatnonzero(np.all((p >= m.lo - max(tolerance, 0.0)) & (p <= m.hi + max(tolerance, 0.0)), axis=1))
    if len(near):
        out[near] = signed_distance(p[near], shape) < tolerance
    return out


def _unit_xy(p: np.ndarray) -> np.ndarray:
    rho = np.hypot(p[:, 0], p[:, 1])
    u = np.column_stack([p[:, 0], p[:, 1]]) / np.maximum(rho, 1e-300)[:, None]
    u[rho < 1e-12] = [1.0, 0.0]
    return u


def closest_surface_point(p: np.ndarray, shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """The points of ``shape``'s surface closest to ``p`` (N x 3, in G) and the outward normals there.

    On a mesh the normal is that of the closest point's face (on an edge or
    vertex, one of the faces that share it).
    """
    if shape.kind == "mesh":
        points, face, _, _ = _mesh_closest(np.asarray(p, float), shape.mesh)
        return points, shape.mesh.normals[face]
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


def bounding_sphere(shape: Shape) -> tuple[np.ndarray, float]:
    """Centre (in the link frame) and radius of a sphere that contains ``shape``."""
    if shape.kind == "mesh":
        return shape.R_LG @ shape.mesh.centre + shape.p_LG, shape.mesh.radius
    if shape.kind == "sphere":
        radius = shape.radius
    elif shape.kind in ("cylinder", "capsule"):
        radius = np.hypot(shape.radius, shape.length / 2) + (shape.radius if shape.kind == "capsule" else 0.0)
    else:
        radius = float(np.linalg.norm(shape.size)) / 2
    return np.asarray(shape.p_LG, float), float(radius)


def surface_area(shape: Shape) -> float:
    """Area of ``shape``'s surface, m^2."""
    if shape.kind == "mesh":
        return shape.mesh.area
    if shape.kind == "sphere":
        return 4 * np.pi * shape.radius ** 2
    if shape.kind == "cylinder":
        return 2 * np.pi * shape.radius * (shape.length + shape.radius)
    if shape.kind == "capsule":
        return 2 * np.pi * shape.radius * (shape.length + 2 * shape.radius)
    a, b, c = shape.size
    return 2 * (a * b + b * c + a * c)


def random_surface_point(rng: np.random.Generator, shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """A point drawn uniformly on ``shape``'s surface and the outward normal there, in G."""
    if shape.kind == "mesh":
        points, face = _mesh_samples(shape.mesh, rng, 1)
        return points[0], shape.mesh.normals[face[0]].copy()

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
