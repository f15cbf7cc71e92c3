"""The orbital plant: a continuous ``MultibodyPlant`` of one robot, gravity off."""

from __future__ import annotations

import dataclasses
import threading

from pydrake.geometry import CollisionFilterDeclaration
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from models import RobotHandles, add_robot


def add_orbital_plant(builder: DiagramBuilder, model: str = "paper_robot"):
    """Add a continuous plant (``time_step=0``) with the robot and zero gravity.

    The robot's collision geometry is for contact isolation and display;
    collisions among its own bodies are filtered out, so the only external
    forces are the ones fed to the applied spatial force port (a
    self-collision would otherwise be a real, unscripted contact that the
    observers duly report).

    Returns ``(plant, scene_graph, robot)``; the plant is finalized.
    """
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    robot = add_robot(plant, model)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(robot.instance)]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(bodies)))
    return plant, scene_graph, robot


def make_orbital_plant(model: str = "paper_robot", gravity=None) -> tuple[MultibodyPlant, RobotHandles]:
    """A standalone finalized plant of the robot (no diagram), gravity off.

    ``gravity`` (m/s^2, in W) turns it on, for computing gravity torques only.
    """
    plant = MultibodyPlant(time_step=0.0)
    robot = add_robot(plant, model)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0] if gravity is None else gravity)
    plant.Finalize()
    return plant, robot


def perturbed_urdf(model: str, mass_scale=(), inertia_scale=(), com_offset=(0.0, 0.0, 0.0)) -> str:
    """The URDF text of a shipped model with its arm links' inertial data changed.

    Per arm link ``link<i>`` (i = 1..n): mass times ``mass_scale[i-1]``,
    rotational inertia about the CM times ``inertia_scale[i-1]`` (empty: 1),
    CM moved by ``com_offset`` (m, link frame). The base is unchanged.
    """
    import xml.etree.ElementTree as ET

    from models import model_path

    root = ET.fromstring(model_path(model).read_text())
    for link in root.iter("link"):
        name = link.get("name", "")
        inertial = link.find("inertial")
        if not name.startswith("link") or not name[4:].isdigit() or inertial is None:
            continue
        i = int(name[4:]) - 1
        ms = mass_scale[i] if len(mass_scale) else 1.0
        js = inertia_scale[i] if len(inertia_scale) else 1.0
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * ms))
        tensor = inertial.find("inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            tensor.set(key, repr(float(tensor.get(key, "0")) * js))
        origin = inertial.find("origin")
        xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
        origin.set("xyz", " ".join(repr(a + b) for a, b in zip(xyz, com_offset)))
    return ET.tostring(root, encoding="unicode")


def orbital_plant_from_urdf(text: str, model: str = "") -> tuple[MultibodyPlant, RobotHandles]:
    """A standalone finalized plant (no diagram), gravity off, of a robot given as URDF text."""
    from pydrake.multibody.parsing import Parser

    from models import robot_handles

    plant = MultibodyPlant(time_step=0.0)
    (instance,) = Parser(plant).AddModelsFromString(text, "urdf")
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return plant, robot_handles(plant, instance, model)


def make_model_plant(model: str, mass_scale=(), inertia_scale=(),
                     com_offset=(0.0, 0.0, 0.0)) -> tuple[MultibodyPlant, RobotHandles]:
    """A finalized gravity-free plant of ``perturbed_urdf(...)``: the observers' model of the robot."""
    return orbital_plant_from_urdf(perturbed_urdf(model, mass_scale, inertia_scale, com_offset), model)


@dataclasses.dataclass(frozen=True)
class RobotSummary:
    num_joints: int
    body_names: tuple[str, ...]


_PER_PROCESS: dict = {}
_PER_PROCESS_LOCK = threading.RLock()  # re-entrant: a build may use another entry


def per_process(key, build):
    """``build()``, made once per process for ``key`` (thread-safe: one build, every thread gets it).

    The one cache of offline helpers: the shared plant (``shared_orbital_plant``) and
    what is built on it once (``robot_summary``, ``diagrams.views.analysis.analysis_plant``,
    ``diagrams.campaigns.surface_contacts.study_locator``). What it holds is shared by every
    caller and thread, so it must be used as immutable: callers make their own plant
    contexts (``plant.CreateDefaultContext()``) or dynamics workspaces, never keep scratch in
    it. Never part of a simulated diagram.
    """
    with _PER_PROCESS_LOCK:
        if key not in _PER_PROCESS:
            _PER_PROCESS[key] = build()
        return _PER_PROCESS[key]


def shared_orbital_plant(model: str):
    """``(plant, scene_graph, robot)`` of ``model`` (``add_orbital_plant``, with its collision
    geometry, outside any built diagram), one per process (``per_process``)."""
    return per_process(("orbital_plant", model), lambda: add_orbital_plant(DiagramBuilder(), model))


def robot_summary(model: str) -> RobotSummary:
    return per_process(("robot_summary", model), lambda: _summary(*shared_orbital_plant(model)))


def _summary(plant, _scene_graph, robot) -> RobotSummary:
    names = tuple(plant.get_body(b).name() for b in plant.GetBodyIndices(robot.instance))
    return RobotSummary(num_joints=len(robot.joints), body_names=names)
