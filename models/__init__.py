"""Robot models shipped with the toolkit, and the helper that loads them.

``add_robot(plant, "paper_robot")`` parses a shipped model into a
``MultibodyPlant`` and returns its handles. Shipped models:

- ``paper_robot``: Cavenago et al. (2021), Table 1: a 375 kg base (1.2 m
  box, inertia diag(280, 165, 250) kg m^2) with a 7-DoF arm mounted at the
  centre of its +z face. Joint axes z, y, z, y, z, y, z (our choice; the
  paper gives none). Link radii (collision cylinders, ours): 0.10, 0.08,
  0.08, 0.06, 0.06, 0.05 m, and a 0.05 m sphere for the zero-length link 7.
  The ``ee`` frame is the tip of link 7.
- ``three_link_robot``: a 40 kg base with a 3-DoF x-y-z arm whose joints
  are laterally offset; it exists so tests do not rely on the paper layout.
- ``lwr_satellite``: the paper's Sect. 7 set-up: a 150 kg satellite,
  inertia diag(21.8, 15.0, 18.88) kg m^2, with a KUKA LWR 4+ class arm
  (DH table, masses, CMs and inertias of Gaz, Flacco, De Luca, ICRA 2014;
  sources and our own choices listed in ``models/chain.py``) and a 1.2 kg
  gripper-with-container lumped into link 7; ``ee`` at the gripper's far
  face, axes of DH frame 7.

Any free-floating tree of revolute joints works with the observers. A
robot of the user's own (a URDF or SDF file, an arm on a bus) is described
by a ``RobotDescription`` (``models.description``) and loaded by the same
``add_robot``. The base body frame is the paper's frame B.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    Body,
    Frame,
    ModelInstanceIndex,
    RevoluteJoint,
)

from models.description import MODEL_FILE_SUFFIXES, ModelError, RobotDescription, add_robot_from_file, \
    as_description, without_collision_geometry

MODELS_DIR = Path(__file__).resolve().parent
SHIPPED_MODELS = {
    "paper_robot": MODELS_DIR / "paper_robot.urdf",
    "three_link_robot": MODELS_DIR / "three_link_robot.urdf",
    "lwr_satellite": MODELS_DIR / "lwr_satellite.urdf",
}


@dataclasses.dataclass(frozen=True)
class RobotHandles:
    """What a loaded robot is made of, in the plant it was added to."""

    model: str  # shipped model name, or the model file's path
    instance: ModelInstanceIndex
    base: Body
    joints: tuple[RevoluteJoint, ...]  # the paper's q order
    links: tuple[Body, ...]  # the child body of each joint, same order
    ee_frame: Frame
    description: RobotDescription | None = None  # how to load it again
    notes: tuple[str, ...] = ()  # what loading did to the model file (models.description)


def model_path(model: str) -> Path:
    try:
        return SHIPPED_MODELS[model]
    except KeyError:
        raise ModelError(
            f"model: unknown model {model!r}; shipped models: {', '.join(sorted(SHIPPED_MODELS))}, "
            f"or a model file ({' or '.join(MODEL_FILE_SUFFIXES)})"
        ) from None


def add_robot(plant: MultibodyPlant, model: "str | RobotDescription" = "paper_robot",
              name: str | None = None, collision_geometry: bool = True) -> RobotHandles:
    """Parse a robot into ``plant`` (not yet finalized): a shipped model's name, or a
    ``RobotDescription`` (a shipped model, or a URDF/SDF file made a free-floating
    revolute tree by ``models.description.add_robot_from_file``).

    ``name`` renames the model instance (default: the model name), so two
    copies can live in one plant. ``collision_geometry=False`` leaves out the
    links' collision geometry and keeps their visual geometry
    (``models.description.without_collision_geometry``).
    """
    description = as_description(model)
    if description.is_file:
        instance, base, joints, ee, notes = add_robot_from_file(plant, description, collision_geometry)
        if name is not None:
            plant.RenameModelInstance(instance, name)
        return RobotHandles(model=description.model, instance=instance, base=base, joints=joints,
                            links=tuple(j.child_body() for j in joints), ee_frame=ee,
                            description=description, notes=notes)
    if description != RobotDescription(model=description.model):
        raise ModelError(f"robot: applies to a model file only; {description.model!r} is a shipped model")
    model = description.model
    parser = Parser(plant)
    path = model_path(model)
    if (name is None or name == model) and collision_geometry:
        (instance,) = parser.AddModels(str(path))
    else:
        text = path.read_text()  # the shipped models are URDF with no mesh files: parsed from text alike
        if name is not None:
            text = text.replace(f'<robot name="{model}">', f'<robot name="{name}">', 1)
        if not collision_geometry:
            text = without_collision_geometry(text)
        (instance,) = parser.AddModelsFromString(text, "urdf")
    return dataclasses.replace(robot_handles(plant, instance, model), description=description)


def robot_handles(plant: MultibodyPlant, instance: ModelInstanceIndex,
                  model: str = "") -> RobotHandles:
    """Handles of a free-floating revolute tree already in ``plant``.

    Works before and after ``Finalize``. The joints are in declaration
    order, which for the shipped models is also the actuator order of
    ``plant.get_actuation_input_port(instance)``.
    """
    joints = []
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if isinstance(joint, RevoluteJoint):
            joints.append(joint)
        elif joint.num_velocities() > 0 and joint.type_name() != "quaternion_floating":
            raise ValueError(
                f"joint {joint.name()!r} is a {joint.type_name()} joint; the observers "
                "support free-floating trees of revolute joints only")
    if not joints:
        raise ValueError(f"model instance {plant.GetModelInstanceName(instance)!r} has no revolute joints")
    bodies = plant.GetBodyIndices(instance)
    base = plant.get_body(bodies[0])
    links = tuple(j.child_body() for j in joints)
    return RobotHandles(model=model, instance=instance, base=base, joints=tuple(joints),
                        links=links, ee_frame=plant.GetFrameByName("ee", instance))
