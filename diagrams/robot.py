"""The orbital plant: a continuous ``MultibodyPlant`` of one robot, gravity off."""

from __future__ import annotations

import dataclasses
import functools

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


def make_orbital_plant(model: str = "paper_robot") -> tuple[MultibodyPlant, RobotHandles]:
    """A standalone finalized plant of the robot (no diagram), gravity off."""
    plant = MultibodyPlant(time_step=0.0)
    robot = add_robot(plant, model)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    return plant, robot


@dataclasses.dataclass(frozen=True)
class RobotSummary:
    num_joints: int
    body_names: tuple[str, ...]


@functools.lru_cache(maxsize=None)
def robot_summary(model: str) -> RobotSummary:
    plant, robot = make_orbital_plant(model)
    names = tuple(plant.get_body(b).name() for b in plant.GetBodyIndices(robot.instance))
    return RobotSummary(num_joints=len(robot.joints), body_names=names)
