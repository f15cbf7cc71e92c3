"""Random contacts on a robot's exposed collision surfaces (the isolation study's sampler).

``surface_contact`` draws a point uniformly on a body's *exposed* collision
surface at given joint angles (not inside another body's shape: no contact
can happen there) and a force direction pushing into it; ``study_locator``
is the ``ContactLocator`` of a model that holds that geometry, built once
per process; ``body_rotation_in_world`` turns a body-frame force into the
world frame. Used by the campaign distribution ``surface_contact``
(``diagrams.campaigns.campaign``), the isolation study and the tests.
"""

from __future__ import annotations


import numpy as np

BODIES = ["base", "link1", "link2", "link3", "link4", "link5", "link6", "link7"]  # what the study samples


def surface_contact(rng, locator, body: str, q, max_tilt_deg: float = 60.0, tries: int = 1000):
    """A point drawn uniformly on ``body``'s exposed collision surface at joint angles ``q``
    and a unit force direction pushing into it within ``max_tilt_deg`` of the inward normal,
    both in the body frame. ``locator``: a ``ContactLocator`` of the robot (its geometry)."""
    from observers.contacts.geometry import random_surface_point, surface_area

    i = locator.body_names.index(body)
    shapes = locator.surfaces[i].shapes
    if not shapes:
        raise ValueError(f"surface_contact: body {body!r} has no collision shape")
    areas = np.array([surface_area(shape) for shape in shapes])
    for _ in range(tries):
        shape = shapes[int(rng.choice(len(shapes), p=areas / areas.sum()))]
        point_G, normal_G = random_surface_point(rng, shape)
        point, normal = shape.R_LG @ point_G + shape.p_LG, shape.R_LG @ normal_G
        if locator.exposed(i, point, q)[0]:
            break
    else:
        raise ValueError(f"surface_contact: no exposed point found on {body!r} in {tries} draws")
    tilt = rng.uniform(0, np.radians(max_tilt_deg))
    side = rng.normal(size=3)
    side -= (side @ normal) * normal
    side /= np.linalg.norm(side)
    return point, -np.cos(tilt) * normal + np.sin(tilt) * side


def study_locator(model: str):
    """A ``ContactLocator`` of ``model`` (centroid-joints coordinates), built once per process.

    On the shared plant (``diagrams.systems.robot.per_process``). Safe to share by threads: the
    locator keeps no mutable state, and its dynamics queries use the dynamics' default
    workspace of the calling thread (or the ``workspace`` a caller passes).
    """
    from diagrams.systems.robot import per_process, shared_orbital_plant
    from observers.contacts.isolation import ContactLocator

    return per_process(("study_locator", model), lambda: ContactLocator(
        *shared_orbital_plant(model), "centroid_joints"))


def body_rotation_in_world(body: str, q_deg, model: str = "paper_robot") -> np.ndarray:
    """``R_WL`` of a body of ``model`` at joint angles ``q_deg``, the base at the identity pose."""
    locator = study_locator(model)
    i = locator.body_names.index(body)
    return locator.dynamics.body_pose_in_base(np.radians(q_deg), locator.bodies[i]).rotation().matrix()


def bounding_radius(config: dict) -> float:
    """The radius of the sphere about its centre that holds an object's shape (m)."""
    shape, size = config.get("shape", "box"), config.get("size", [0.2, 0.2, 0.2])
    if shape == "box":
        return 0.5 * float(np.linalg.norm(size))
    if shape == "sphere":
        return float(size[0])
    if shape == "cylinder":
        return float(np.hypot(size[0], 0.5 * size[1]))
    return float(size[0] + 0.5 * size[1])  # capsule


def clearance_to_robot(locator, q, centre, radius: float) -> float:
    """The smallest distance (m) from a sphere at ``centre`` (m, in B) to the robot's collision
    shapes at joint angles ``q``; negative where they overlap."""
    from observers.contacts.geometry import signed_distance

    nearest = np.inf
    for body, surface in zip(locator.bodies, locator.surfaces):
        X = locator.dynamics.body_pose_in_base(q, body)
        p_L = X.inverse() @ centre
        for shape in surface.shapes:
            p_G = shape.R_LG.T @ (p_L - shape.p_LG)
            nearest = min(nearest, float(signed_distance(p_G[None, :], shape)[0]) - radius)
    return nearest


def object_impact(rng, locator, body: str, q, base: dict, d, tries: int = 200) -> dict:
    """An object mapping that hits ``body`` (``DistributionConfig`` ``object_impact``, see there).

    A point on the body's exposed surface and a direction into it (``surface_contact``); the
    object's centre starts on that line, its bounding sphere ``speed * arrival_s`` off the
    surface, moving along it at a uniform speed in ``[speed_low, speed_high]``; a redraw while
    the start's bounding sphere is within 1 cm of the robot. Mass uniform in
    ``[mass_low, mass_high]``; a slow random tumble (0.05 rad/s per axis, normal). The other
    fields are the base scenario's object's (``base``). World = B at the start (the base starts
    at the origin with identity attitude).
    """
    i = locator.body_names.index(body)
    radius = bounding_radius(base)
    for _ in range(tries):
        point_L, direction_L = surface_contact(rng, locator, body, q, d.max_tilt_deg)
        speed = rng.uniform(d.speed_low, d.speed_high)
        X = locator.dynamics.body_pose_in_base(q, locator.bodies[i])
        point, direction = X @ point_L, X.rotation().matrix() @ direction_L
        centre = point - direction * (radius + speed * d.arrival_s)
        if clearance_to_robot(locator, q, centre, radius) > 0.01:
            break
    else:
        raise ValueError(f"object_impact: no start clear of the robot found for {body!r} in {tries} draws")
    tumble = rng.normal(0.0, 0.05, 3)
    return dict(base) | {"name": base.get("name", "target"), "mass": float(rng.uniform(d.mass_low, d.mass_high)),
                         "density": None, "xyz": centre.tolist(),
                         "velocity": tumble.tolist() + (speed * direction).tolist(), "fixed": False}
