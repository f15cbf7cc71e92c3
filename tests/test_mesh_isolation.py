"""Mesh collision shapes and welded bodies in contact isolation.

Oracles: a mesh box against the analytic ``Box`` (the same surface, so the
same answers to rounding); an icosphere and a torus against their analytic
surfaces within the mesh's own chord error, computed from its vertices; a
robot whose link shapes are OBJ boxes against the same robot with ``Box``
primitives; a contact on a welded body against residuals computed on that
body itself (Drake's kinematics, not our weld map).
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from models import model_path, robot_handles
from observers.contacts import geometry
from observers.contacts.geometry import Shape, load_mesh
from observers.contacts.isolation import ContactLocator
from observers.dynamics import contact_map
from test_isolation import Q0_DEG, TINY, pushing_residuals

SIZE = (0.3, 0.2, 0.5)


def _mesh_shape(path) -> Shape:
    return Shape("mesh", mesh=load_mesh(str(path), (1.0, 1.0, 1.0)))


@pytest.fixture(scope="module")
def box_pair(tmp_path_factory):
    path = tmp_path_factory.mktemp("box") / "box.obj"
    trimesh.creation.box(SIZE).export(path)
    return _mesh_shape(path), Shape("box", size=SIZE)


def test_box_mesh_intersections_distances_closest_points_and_area_match_the_box(box_pair):
    mesh, box = box_pair
    assert mesh.mesh.closed and len(mesh.mesh.a) == 12
    rng = np.random.default_rng(0)
    lines = [(rng.normal(0, 0.3, 3), rng.normal(size=3)) for _ in range(400)]
    lines += [(np.r_[-1.0, rng.uniform(-0.09, 0.09), rng.uniform(-0.24, 0.24)], np.array([1.0, 0, 0])) for _ in range(20)]
    crossed = 0
    for p, u in lines:
        u = u / np.linalg.norm(u)
        a, b = geometry.intersect(p, u, mesh), geometry.intersect(p, u, box)
        assert len(a) == len(b), (p, u, a, b)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        crossed += bool(b)
    assert crossed > 100
    points = rng.uniform(-0.4, 0.4, (3000, 3))
    np.testing.assert_allclose(geometry.signed_distance(points, mesh), geometry.signed_distance(points, box), atol=1e-12)
    assert np.any(geometry.signed_distance(points, box) < 0) and np.any(geometry.signed_distance(points, box) > 0)
    c_mesh, n_mesh = geometry.closest_surface_point(points, mesh)
    c_box, n_box = geometry.closest_surface_point(points, box)
    np.testing.assert_allclose(c_mesh, c_box, atol=1e-12)
    # Normals agree wherever the closest point is inside a face (on an edge either face's is right).
    on_face = np.sum(np.isclose(np.abs(c_box), np.array(SIZE) / 2, rtol=0, atol=1e-12), axis=1) == 1
    assert on_face.sum() > 1000
    np.testing.assert_allclose(n_mesh[on_face], n_box[on_face], atol=1e-12)
    assert geometry.surface_area(mesh) == pytest.approx(geometry.surface_area(box), abs=1e-12)
    centre, radius = geometry.bounding_sphere(mesh)
    assert radius == pytest.approx(np.linalg.norm(SIZE) / 2, abs=1e-12) and np.allclose(centre, 0, atol=1e-12)
    # Entry point: the first crossing along the force, as with the primitive.
    p, u = np.array([-1.0, 0.03, -0.1]), np.array([1.0, 0.05, 0.1]) / np.linalg.norm([1.0, 0.05, 0.1])
    entry = geometry.entry_point(p, u, [box])
    assert entry is not None and entry[0] == pytest.approx(-SIZE[0] / 2, abs=1e-12)
    np.testing.assert_allclose(geometry.entry_point(p, u, [mesh]), entry, atol=1e-12)


def test_box_mesh_samples_are_on_the_surface_area_uniform_and_reproducible(box_pair):
    mesh, box = box_pair
    draws = [geometry.random_surface_point(np.random.default_rng(5), mesh) for _ in range(2)]
    np.testing.assert_array_equal(draws[0][0], draws[1][0])
    rng = np.random.default_rng(1)
    samples = [geometry.random_surface_point(rng, mesh) for _ in range(6000)]
    points, normals = np.array([s[0] for s in samples]), np.array([s[1] for s in samples])
    np.testing.assert_allclose(geometry.signed_distance(points, box), 0, atol=1e-12)
    np.testing.assert_allclose(normals, geometry.closest_surface_point(points, box)[1], atol=1e-12)
    # Per axis, the share of points on its two faces is its share of the area (5 binomial sigmas).
    a, b, c = SIZE
    share = np.array([b * c, a * c, a * b]) / (a * b + b * c + a * c)
    counts = np.array([np.sum(np.abs(normals[:, k]) > 0.5) for k in range(3)])
    assert np.all(np.abs(counts - share * len(samples)) < 5 * np.sqrt(len(samples) * share * (1 - share))), counts
    spacing = 0.03
    grid, grid_normals = geometry.surface_grid(mesh, spacing)
    again = geometry.surface_grid(mesh, spacing)[0]
    np.testing.assert_array_equal(grid, again)
    np.testing.assert_allclose(geometry.signed_distance(grid, box), 0, atol=1e-12)
    np.testing.assert_allclose(grid_normals, geometry.closest_surface_point(grid, box)[1], atol=1e-12)
    gaps = np.linalg.norm(grid[:, None] - grid[None], axis=2) + np.eye(len(grid))
    assert gaps.min() >= spacing - 1e-12
    # Every surface point is near the grid: within the spacing of a candidate, which is within the spacing of a kept one.
    assert np.linalg.norm(points[:, None] - grid[None], axis=2).min(axis=1).max() < 2 * spacing


def _chord_error(m) -> float:
    """How far inside the sphere through its vertices a mesh's faces reach: r - the nearest face plane."""
    radius = np.linalg.norm(m.vertices, axis=1).max()
    return float(radius - np.min(np.abs(np.sum(m.a * m.normals, axis=1))))


def test_icosphere_agrees_with_the_sphere_within_its_chord_error(tmp_path):
    r = 0.1
    path = tmp_path / "ico.obj"
    trimesh.creation.icosphere(subdivisions=3, radius=r).export(path)
    mesh = _mesh_shape(path)
    err = _chord_error(mesh.mesh)
    assert mesh.mesh.closed and 0 < err < 1e-3
    sphere = Shape("sphere", radius=r)
    rng = np.random.default_rng(2)
    points = rng.uniform(-0.2, 0.2, (3000, 3))
    sd = geometry.signed_distance(points, mesh)
    # The mesh lies between the spheres of radius r - err and r, so its distances are within err.
    assert np.max(np.abs(sd - geometry.signed_distance(points, sphere))) <= err + 1e-15
    norm = np.linalg.norm(points, axis=1)
    assert np.all(sd[norm < r - err] < 0) and np.all(sd[norm > r] > 0)
    closest = geometry.closest_surface_point(points, mesh)[0]
    assert np.all(np.abs(np.linalg.norm(closest, axis=1) - r) <= err + 1e-15)
    for _ in range(50):  # lines through the centre cross at distances r - err .. r from it
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        hits = geometry.intersect(-0.5 * u, u, mesh)
        assert len(hits) == 2
        assert np.all(np.abs(np.abs(np.array(hits) - 0.5) - r) <= err + 1e-15)
    area = geometry.surface_area(mesh)
    assert 4 * np.pi * (r - err) ** 2 <= area <= 4 * np.pi * r ** 2  # convex bodies nested: areas nested


def test_torus_inside_is_its_own_not_its_hull(tmp_path):
    """A closed non-convex mesh (6400 faces: below the simplification bound, the file's own): the hole
    is outside (the convex hull would bury it)."""
    R, r = 0.1, 0.03
    path = tmp_path / "torus.obj"
    trimesh.creation.torus(R, r, major_sections=80, minor_sections=40).export(path)
    mesh = _mesh_shape(path)
    assert mesh.mesh.closed
    # Vertices lie on the torus; faces reach inside the tube by at most this (the tube's chord over a face).
    rho = np.hypot(mesh.mesh.vertices[:, 0], mesh.mesh.vertices[:, 1])
    assert np.allclose(np.hypot(rho - R, mesh.mesh.vertices[:, 2]), r, atol=1e-12)
    centroids = mesh.mesh.a + (mesh.mesh.e1 + mesh.mesh.e2) / 3
    sag = np.max(r - np.hypot(np.hypot(centroids[:, 0], centroids[:, 1]) - R, centroids[:, 2])) * 2
    rng = np.random.default_rng(4)
    points = rng.uniform([-0.15, -0.15, -0.05], [0.15, 0.15, 0.05], (4000, 3))
    tube = np.hypot(np.hypot(points[:, 0], points[:, 1]) - R, points[:, 2]) - r  # analytic signed distance
    clear = np.abs(tube) > sag
    inside = geometry.signed_distance(points[clear], mesh) < 0
    np.testing.assert_array_equal(inside, tube[clear] < 0)
    assert np.sum(tube[clear] < 0) > 100 and np.sum(np.hypot(points[clear, 0], points[clear, 1]) < R - r) > 100
    np.testing.assert_array_equal(geometry.within(points[clear], mesh, 1e-6), tube[clear] < 0)


def test_convex_shape_is_the_hull_of_its_file(tmp_path):
    """A Drake ``Convex`` of a torus file is the torus's hull (Drake's own): the hole is inside."""
    from pydrake.geometry import Convex

    path = tmp_path / "torus.obj"
    trimesh.creation.torus(0.1, 0.03, major_sections=32, minor_sections=12).export(path)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    body = plant.AddRigidBody("ring")
    convex = Convex(str(path), 2.0)
    plant.RegisterCollisionGeometry(body, RigidTransform(), convex, "c", _friction())
    plant.Finalize()
    (shape,) = geometry.link_shapes(plant, scene_graph, body)
    assert shape.kind == "mesh" and shape.mesh.closed
    assert geometry.surface_area(shape) == pytest.approx(convex.GetConvexHull().total_area(), rel=1e-12)
    assert geometry.signed_distance(np.zeros((1, 3)), shape)[0] == pytest.approx(-0.06, abs=1e-12)  # the hole's centre
    hits = geometry.intersect(np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), shape)
    assert len(hits) == 2  # in and out of the hull, not the four crossings of the torus


def test_open_mesh_is_its_convex_hull(tmp_path):
    """An open mesh (a box without its top) has no consistent outside: its surface is its convex
    hull, as Drake's contact queries take it, so it is the box, faces and normals alike, and the
    note says so."""
    box = trimesh.creation.box(SIZE)
    top = np.flatnonzero(box.face_normals[:, 2] > 0.5)
    open_box = trimesh.Trimesh(box.vertices, np.delete(box.faces, top, axis=0), process=False)
    path = tmp_path / "open.obj"
    open_box.export(path)
    mesh = _mesh_shape(path)
    assert mesh.mesh.closed and "an open mesh (10 faces" in mesh.mesh.note and "convex hull" in mesh.mesh.note
    points = np.random.default_rng(6).uniform(-0.4, 0.4, (2000, 3))
    sd = geometry.signed_distance(points, mesh)
    primitive = geometry.signed_distance(points, Shape("box", size=SIZE))
    np.testing.assert_allclose(sd, primitive, atol=1e-12)
    # Its top is there: a point drawn on it has the box's outward normal.
    closest, normals = geometry.closest_surface_point(np.array([[0.0, 0.0, 1.0]]), mesh)
    np.testing.assert_allclose(normals[0], [0.0, 0.0, 1.0], atol=1e-12)


def test_bad_mesh_files_and_shapes_are_value_errors_that_name_them(tmp_path):
    with pytest.raises(ValueError, match="format .ply"):
        load_mesh(str(tmp_path / "x.ply"), (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="does not exist"):
        load_mesh(str(tmp_path / "missing.obj"), (1.0, 1.0, 1.0))
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    with pytest.raises(ValueError, match="empty.obj"):
        load_mesh(str(empty), (1.0, 1.0, 1.0))
    # Through a plant: the body and the shape are named.
    from pydrake.geometry import Ellipsoid, Mesh

    for shape, match in ((Ellipsoid(0.1, 0.2, 0.3), "body 'thing'.*Ellipsoid"),
                         (Mesh(str(tmp_path / "gone.obj"), 1.0), "body 'thing'.*Mesh.*gone.obj")):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        body = plant.AddRigidBody("thing")
        if isinstance(shape, Mesh):  # Drake reads a mesh when registered: make it exist, then lose it
            trimesh.creation.box(SIZE).export(tmp_path / "gone.obj")
        plant.RegisterCollisionGeometry(body, RigidTransform(), shape, "c", _friction())
        plant.Finalize()
        (tmp_path / "gone.obj").unlink(missing_ok=True)
        with pytest.raises(ValueError, match=match):
            geometry.link_shapes(plant, scene_graph, body)


def _friction():
    from pydrake.multibody.plant import CoulombFriction

    return CoulombFriction(0.5, 0.5)


# -- robots with mesh links and welded bodies ---------------------------------------------------

def _box_size(shape) -> tuple:
    """The box with the same extent as a URDF primitive (cylinder 2r x 2r x l, sphere a cube)."""
    if shape.tag == "cylinder":
        r = float(shape.get("radius"))
        return 2 * r, 2 * r, float(shape.get("length"))
    if shape.tag == "sphere":
        return (2 * float(shape.get("radius")),) * 3
    return tuple(float(v) for v in shape.get("size").split())


def boxed_paper_robot(folder: Path, meshes: bool) -> ET.Element:
    """The paper robot with every collision shape a box: ``Box`` primitives, or the same boxes as OBJ files."""
    root = ET.fromstring(model_path("paper_robot").read_text())
    for link in root.iter("link"):
        for collision in link.findall("collision"):
            holder = collision.find("geometry")
            shape = holder[0]
            size = _box_size(shape)
            holder.remove(shape)
            if meshes:
                path = folder / f"{link.get('name')}.obj"
                trimesh.creation.box(size).export(path)
                ET.SubElement(holder, "mesh", filename=str(path))
            else:
                ET.SubElement(holder, "box", size=" ".join(repr(s) for s in size))
    return root


def locator_of(root: ET.Element, path: Path) -> ContactLocator:
    """A centroid-joints ``ContactLocator`` of the URDF ``root`` (written to ``path``: meshes need a file)."""
    path.write_text(ET.tostring(root, encoding="unicode"))
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    (instance,) = Parser(plant).AddModels(str(path))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return ContactLocator(plant, scene_graph, robot_handles(plant, instance, path.stem), "centroid_joints")


@pytest.mark.slow
def test_robot_with_mesh_links_isolates_as_with_primitives(tmp_path):
    """A grid of exposed points on every body, at q0 and a second configuration, with ideal residuals:
    the OBJ-box robot gives the Box robot's status, body and point (2 mm), and both the true ones."""
    primitive = locator_of(boxed_paper_robot(tmp_path, False), tmp_path / "primitive.urdf")
    mesh = locator_of(boxed_paper_robot(tmp_path, True), tmp_path / "mesh.urdf")
    assert all(s.shapes[0].kind == "box" for s in primitive.surfaces)
    assert all(s.shapes[0].kind == "mesh" for s in mesh.surfaces)
    rng = np.random.default_rng(8)
    covariance = TINY ** 2 * np.eye(primitive.m)
    cases = 0
    for q in (np.radians(Q0_DEG), np.radians(Q0_DEG) + rng.normal(0, np.radians(20), 7)):
        for i, name in enumerate(primitive.body_names):
            surface = primitive.surfaces[i]
            exposed = np.flatnonzero(primitive.exposed(i, surface.points, q))
            # The mesh locator agrees on what is exposed (same surface, same neighbours).
            assert np.all(mesh.exposed(i, surface.points[exposed], q))
            for k in exposed[np.linspace(0, len(exposed) - 1, 8).astype(int)]:
                point = surface.points[k]
                residuals, _ = pushing_residuals(primitive, q, i, point, surface.normals[k], rng)
                a = primitive.isolate(residuals, q, covariance)
                b = mesh.isolate(residuals, q, covariance)
                assert a.status == b.status, (name, a.status, b.status, a.margin, b.margin)
                if a.status == "isolated":
                    assert a.body_name == b.body_name == name, (name, a.body_name, b.body_name)
                    assert np.linalg.norm(b.point_in_body - a.point_in_body) < 2e-3
                    assert np.linalg.norm(b.point_in_body - point) < 2e-3
                else:
                    assert name in [c.body_name for c in a.ambiguous] and name in [c.body_name for c in b.ambiguous]
                cases += 1
    assert cases == 2 * 8 * 8


def _add_link(root, name, parent, xyz, rpy, collision):
    link = ET.SubElement(root, "link", name=name)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "mass", value="0.2")
    ET.SubElement(inertial, "inertia", ixx="1e-4", iyy="1e-4", izz="1e-4", ixy="0", ixz="0", iyz="0")
    holder = ET.SubElement(ET.SubElement(link, "collision"), "geometry")
    ET.SubElement(holder, collision[0], **collision[1])
    joint = ET.SubElement(root, "joint", name=f"{name}_weld", type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=name)
    ET.SubElement(joint, "origin", xyz=" ".join(map(repr, xyz)), rpy=" ".join(map(repr, rpy)))
    return RigidTransform(RollPitchYaw(rpy), xyz)


def test_contact_on_a_welded_body_isolates_to_its_link(tmp_path):
    """A tool (an OBJ box) welded to link 7 and a tip (a sphere) welded to the tool: their shapes are
    link 7's surface, and pushes on them, with residuals computed on the tool and the tip themselves,
    isolate to link 7 at the pushed point (where the force's line enters link 7's surface first)."""
    root = ET.fromstring(model_path("paper_robot").read_text())
    tool_mesh = tmp_path / "tool.obj"
    trimesh.creation.box((0.06, 0.04, 0.1)).export(tool_mesh)
    X_7T = _add_link(root, "tool", "link7", [0.0, 0.02, 0.09], [0.3, 0.0, 0.5], ("mesh", {"filename": str(tool_mesh)}))
    X_TP = _add_link(root, "tip", "tool", [0.0, 0.0, 0.06], [0.0, 0.2, 0.0], ("sphere", {"radius": "0.02"}))
    locator = locator_of(root, tmp_path / "tooled.urdf")
    link7 = locator.body_names.index("link7")
    assert "tool" not in locator.body_names
    surface = locator.surfaces[link7]
    assert [s.body for s in surface.shapes] == ["link7", "tool", "tip"]
    for name, X in (("tool", X_7T), ("tip", X_7T @ X_TP)):  # the weld map against the URDF's own poses
        i, R_LB, p_LB = locator.isolation_body(name)
        assert i == link7
        np.testing.assert_allclose(R_LB, X.rotation().matrix(), atol=1e-12)
        np.testing.assert_allclose(p_LB, X.translation(), atol=1e-12)
    assert locator.isolation_body("link3")[0] == locator.body_names.index("link3")
    with pytest.raises(ValueError, match="no body named 'nothing'"):
        locator.isolation_body("nothing")
    q = np.radians(Q0_DEG)
    rng = np.random.default_rng(9)
    covariance = TINY ** 2 * np.eye(locator.m)
    plant = locator.dynamics.plant
    tested = {"tool": 0, "tip": 0}
    exposed = locator.exposed(link7, surface.points, q)
    for name, X in (("tool", X_7T), ("tip", X_7T @ X_TP)):
        shape_id = [s.body for s in surface.shapes].index(name)
        rows = np.flatnonzero(exposed & (surface.shape_of_point == shape_id))
        for k in rows[rng.permutation(len(rows))]:
            if tested[name] == 6:
                break
            point_L, normal_L = surface.points[k], surface.normals[k]
            X_inv = X.inverse()
            point_B, normal_B = X_inv @ point_L, X_inv.rotation().matrix() @ normal_L
            body = plant.GetBodyByName(name)
            R = locator.dynamics.body_pose_in_base(q, body).rotation().matrix()
            direction = -normal_B + 0.3 * np.cross(normal_B, rng.normal(size=3))
            force = rng.uniform(5, 20) * R @ (direction / np.linalg.norm(direction))
            # Only the line of action is observable: where it enters link 7's surface along the force
            # (another of its shapes first, near the tool-tip junction) is where a contact is found.
            u_L = X.rotation().matrix() @ R.T @ force / np.linalg.norm(force)
            if np.linalg.norm(geometry.entry_point(point_L, u_L, surface.shapes) - point_L) > 1e-9:
                continue
            residuals = contact_map(locator.dynamics, q, body, point_B, "centroid_joints") @ np.r_[force, 0, 0, 0]
            result = locator.isolate(residuals, q, covariance)
            assert result.status == "isolated" and result.body_name == "link7", (name, result.status, result.body_name)
            assert np.linalg.norm(result.point_in_body - point_L) < 2e-3, (name, result.point_in_body, point_L)
            tested[name] += 1
    assert tested == {"tool": 6, "tip": 6}


def _example_robot_data() -> Path | None:
    try:
        import example_robot_data  # noqa: F401  (its files are in the cmeel prefix)
    except ImportError:
        pass
    import sys

    for base in sys.path:
        folder = Path(base) / "cmeel.prefix" / "share" / "example-robot-data"
        if folder.is_dir():
            return folder
    return None


@pytest.mark.skipif(_example_robot_data() is None, reason="example-robot-data is not installed")
def test_panda_collision_stls_load_and_intersect_as_trimesh_rays_do():
    """The Panda's STL collision meshes: closed, and every line's crossings are trimesh's own ray hits."""
    pytest.importorskip("rtree")  # trimesh's ray queries use it
    folder = _example_robot_data() / "robots" / "panda_description" / "meshes" / "collision"
    rng = np.random.default_rng(10)
    for stl in sorted(folder.glob("*.stl")):
        shape = _mesh_shape(stl)
        reference = trimesh.load(stl, force="mesh")
        assert shape.mesh.closed, stl.name
        assert shape.mesh.area == pytest.approx(reference.area, rel=1e-12)
        origins, directions = [], []
        for _ in range(40):
            target = rng.uniform(shape.mesh.lo, shape.mesh.hi)
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            origins.append(target - 2 * shape.mesh.extent * u)  # outside: every crossing is ahead
            directions.append(u)
        locations, rays, _ = reference.ray.intersects_location(np.array(origins), np.array(directions),
                                                                multiple_hits=True)
        for k, (p, u) in enumerate(zip(origins, directions)):
            theirs = np.sort((locations[rays == k] - p) @ u)
            ours = geometry.intersect(p, u, shape)
            assert len(ours) == len(theirs), (stl.name, ours, theirs)
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)


def test_a_detailed_closed_mesh_is_simplified_and_says_how_far_it_moved(tmp_path, monkeypatch):
    """A closed capsule mesh above the face bound is decimated to about the bound, stays closed,
    and its note gives the distance between the surfaces, which the analytic capsule bounds: the
    file's vertices lie on it, and the simplified surface stays within the stated distance plus
    the file's own chord sag of it."""
    monkeypatch.setattr(geometry, "MAX_SURFACE_FACES", 800)
    load_mesh.cache_clear()
    path = tmp_path / "capsule.obj"
    trimesh.creation.capsule(height=0.3, radius=0.05, count=[48, 48]).export(path)
    try:
        shape = _mesh_shape(path)
    finally:
        load_mesh.cache_clear()
    m = shape.mesh
    assert m.closed and 700 <= len(m.faces) <= 800, len(m.faces)
    assert f"simplified from {len(trimesh.load(path).faces)} to {len(m.faces)} faces" in m.note
    error = m.simplification_error
    assert f"within {1e3 * error:.2g} mm" in m.note
    capsule = Shape("capsule", radius=0.05, length=0.3)
    sag = 0.05 * (1 - np.cos(np.pi / 48))  # the file's faces' chord depth below the capsule
    vertices = m.vertices[np.unique(m.faces)]
    deviation = np.abs(geometry.signed_distance(vertices, capsule))
    assert 0 < error and deviation.max() <= error + sag + 1e-9, (deviation.max(), error, sag)
    assert error < 0.1 * 0.05  # a tenth of the radius: still the capsule
