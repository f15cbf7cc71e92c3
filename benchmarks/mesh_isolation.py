"""Isolation on detailed collision meshes: the cost of an update and the error of the simplified surface.

    python benchmarks/mesh_isolation.py [--repeats 3] [--faces 50000]

An arm of the user's own (``models.chain.mesh_arm_sdf``: a 150 kg box bus and three links, each a
closed capsule mesh of about ``--faces`` triangles, 0.05 m radius, 0.3 m long) is loaded twice: with the isolation
surface as it ships (a closed mesh above ``observers.contacts.geometry.MAX_SURFACE_FACES`` faces
is simplified) and with every face kept. On each, 8 pushes (5-20 N, within 60 deg of the inward
normal) at exposed points of the full meshes, drawn with a fixed seed, with the residual noise of
a settled-window mean (0.011 N m per row), are isolated: CPU time per update (median, min, max
over ``--repeats`` passes) and, for the simplified surface, the distance from each isolated point
to the pushed one (the full mesh's), against the same distance on the full mesh (the noise's part).
Prints a table and returns the numbers (``benchmarks/run.py`` stores them).
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

Q_DEG = [20.0, -40.0, 30.0]


def detailed_arm(folder: Path, faces: int) -> Path:
    """The arm's SDF in ``folder`` (its link mesh beside it), returned."""
    import trimesh

    count = max(8, int(round(np.sqrt(faces / 2))))  # a capsule of count x count sections has 2 count^2 faces
    trimesh.creation.capsule(height=0.3, radius=0.05, count=[count, count]).export(folder / "link.stl")
    from models.chain import mesh_arm_sdf

    path = folder / "arm.sdf"
    path.write_text(mesh_arm_sdf("link.stl", [(4.0, "bus", "0 0 0.6", "0 0 1"), (3.0, "l1", "0 0 0.4", "0 1 0"),
                                              (2.0, "l2", "0 0 0.4", "1 0 0")]))
    return path


def _locator(path: Path, full: bool):
    import observers.contacts.geometry as geometry
    from diagrams.systems.robot import add_orbital_plant
    from models.description import RobotDescription
    from observers.contacts.isolation import ContactLocator
    from pydrake.systems.framework import DiagramBuilder

    bound = geometry.MAX_SURFACE_FACES
    geometry.load_mesh.cache_clear()
    if full:
        geometry.MAX_SURFACE_FACES = 10 ** 9
    try:
        plant, scene_graph, robot = add_orbital_plant(DiagramBuilder(), RobotDescription(model=str(path),
                                                                                         base_body="bus"))
        start = time.process_time()
        locator = ContactLocator(plant, scene_graph, robot, "centroid_joints")
        return locator, time.process_time() - start
    finally:
        geometry.MAX_SURFACE_FACES = bound
        geometry.load_mesh.cache_clear()


def measure(repeats: int = 3, faces: int = 50_000) -> dict:
    from diagrams.campaigns.surface_contacts import surface_contact
    from observers.dynamics import contact_map

    logging.getLogger("drake").setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory() as folder:
        path = detailed_arm(Path(folder), faces)
        (full, full_build), (simple, simple_build) = _locator(path, True), _locator(path, False)
    q = np.radians(Q_DEG)
    rng = np.random.default_rng(50)
    sigma = 0.011
    covariance = sigma ** 2 * np.eye(full.m)
    pushes = []
    for _ in range(8):
        i = int(rng.integers(1, len(full.bodies)))
        point, direction = surface_contact(rng, full, full.body_names[i], q)
        R = full.dynamics.body_pose_in_base(q, full.bodies[i]).rotation().matrix()
        residuals = contact_map(full.dynamics, q, full.bodies[i], point, "centroid_joints") @ np.r_[
            rng.uniform(5, 20) * R @ direction, 0.0, 0.0, 0.0]
        residuals[3:] += rng.normal(0, sigma, full.m)
        pushes.append((i, point, residuals))
    out = {"faces_per_link": len(full.surfaces[1].shapes[0].mesh.faces),
           "simplified_faces_per_link": len(simple.surfaces[1].shapes[0].mesh.faces),
           "simplification_note": simple.surfaces[1].shapes[0].mesh.note,
           "locator_build_s": {"full": full_build, "simplified": simple_build}}
    for name, locator in (("full", full), ("simplified", simple)):
        times, errors, right = [], [], 0
        for _ in range(repeats):
            for i, point, residuals in pushes:
                start = time.process_time()
                answer = locator.isolate(residuals, q, covariance)
                times.append((time.process_time() - start) * 1e3)
        for i, point, residuals in pushes:
            answer = locator.isolate(residuals, q, covariance)
            if answer.status == "isolated":
                right += answer.body == i
                if answer.body == i:
                    errors.append(float(np.linalg.norm(answer.point_in_body - point)))
        out[name] = {"update_ms": {"median": float(np.median(times)), "min": float(np.min(times)),
                                   "max": float(np.max(times))},
                     "isolated_on_true_body": right, "pushes": len(pushes),
                     "point_error_m": {"median": float(np.median(errors)) if errors else None,
                                       "max": float(np.max(errors)) if errors else None}}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--faces", type=int, default=50_000)
    args = parser.parse_args()
    result = measure(args.repeats, args.faces)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
