"""The shipped paper robot is Table 1 as built, and loads like any model."""

import numpy as np
import pytest
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from diagrams.systems.robot import make_orbital_plant
from messages import assert_names_field
from models import SHIPPED_MODELS, add_robot

# Paper Table 1: (length m, mass kg, Ix, Iy, Iz kg m^2)
TABLE_1 = {
    "base": (1.2, 375.0, 280.0, 165.0, 250.0),
    "link1": (0.17, 5.1, 0.03, 0.03, 0.03),
    "link2": (1.3, 18.8, 1.65, 1.65, 0.64),
    "link3": (0.17, 8.9, 0.15, 0.15, 0.03),
    "link4": (1.3, 12.0, 0.25, 0.25, 0.03),
    "link5": (0.17, 11.7, 0.26, 0.26, 0.03),
    "link6": (0.1, 5.5, 0.02, 0.02, 0.03),
    "link7": (0.0, 4.7, 0.01, 0.01, 0.02),
}
AXES = ["z", "y", "z", "y", "z", "y", "z"]


@pytest.fixture(scope="module")
def paper():
    plant, robot = make_orbital_plant("paper_robot")
    return plant, robot, plant.CreateDefaultContext()


def test_body_masses_and_inertias_match_table_1(paper):
    plant, robot, _ = paper
    for name, (length, mass, ix, iy, iz) in TABLE_1.items():
        body = plant.GetBodyByName(name, robot.instance)
        M = body.default_spatial_inertia()
        assert M.get_mass() == pytest.approx(mass, abs=1e-12)
        com = M.get_com()
        expected_com = [0, 0, 0] if name == "base" else [0, 0, length / 2]
        np.testing.assert_allclose(com, expected_com, atol=1e-12)
        I_cm = M.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(I_cm, np.diag([ix, iy, iz]), atol=1e-12)


def test_total_mass_cm_and_inertia_at_stretched_configuration(paper):
    plant, robot, context = paper
    assert plant.CalcTotalMass(context) == pytest.approx(sum(v[1] for v in TABLE_1.values()))
    # q = 0: arm straight up the base z axis from the +z face centre (z = 0.6 m).
    z, moments, inertia_zz = 0.6, 0.0, 250.0
    total = 375.0
    for name in [f"link{i}" for i in range(1, 8)]:
        length, mass, ix, iy, iz = TABLE_1[name]
        moments += mass * (z + length / 2)
        total += mass
        inertia_zz += iz
        z += length
    p_cm = plant.CalcCenterOfMassPositionInWorld(context)
    np.testing.assert_allclose(p_cm, [0, 0, moments / total], atol=1e-12)
    # Stretched arm: joint axes z lie on the CM line, so I_zz about the CM is a plain sum.
    I = plant.CalcSpatialInertia(context, plant.world_frame(), plant.GetBodyIndices(robot.instance))
    I_cm = I.Shift(p_cm).CalcRotationalInertia().CopyToFullMatrix3()
    assert I_cm[2, 2] == pytest.approx(inertia_zz, rel=1e-12)
    ee = plant.CalcRelativeTransform(context, plant.world_frame(), robot.ee_frame).translation()
    np.testing.assert_allclose(ee, [0, 0, z], atol=1e-12)


def test_joint_axes_and_every_link_has_collision_geometry():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    robot = add_robot(plant)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    for joint, axis in zip(robot.joints, AXES):
        np.testing.assert_allclose(joint.revolute_axis(), np.eye(3)["xyz".index(axis)])
    for link in (robot.base,) + robot.links:
        length = TABLE_1[link.name()][0]
        (geometry,) = plant.GetCollisionGeometriesForBody(link)
        shape = inspector.GetShape(geometry)
        if link.name() == "base":
            assert isinstance(shape, Box) and shape.size() == pytest.approx([1.2] * 3)
        elif length > 0:
            assert isinstance(shape, Cylinder) and shape.length() == pytest.approx(length)
            assert 0.03 <= shape.radius() <= 0.1
        else:
            assert isinstance(shape, Sphere)
        assert plant.GetVisualGeometriesForBody(link)


def test_two_copies_and_unknown_model():
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    a = add_robot(plant, "three_link_robot", "left")
    b = add_robot(plant, "three_link_robot", "right")
    plant.Finalize()
    assert len(a.joints) == len(b.joints) == 3
    assert a.instance != b.instance
    with pytest.raises(ValueError) as refused:
        add_robot(MultibodyPlant(0.0), "no_such_robot")
    assert_names_field(refused.value, "model", SHIPPED_MODELS)


def test_shipped_urdf_matches_generator(tmp_path):
    from models import MODELS_DIR
    from models.chain import write_shipped_models

    write_shipped_models(tmp_path)
    for name in ("paper_robot.urdf", "three_link_robot.urdf"):
        assert (tmp_path / name).read_text() == (MODELS_DIR / name).read_text()
