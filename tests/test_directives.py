"""Several arms on one bus from Drake model directives (``models.directives``), observed as one robot.

Oracles: Drake's own ``ProcessModelDirectives`` of the same file (every link's pose at the same
joint angles, and the masses, must be those of the composed robot), and the noiseless
convergence of the estimates to the true applied force (eqs. 6, 21: within 1 % 6/K after a
constant force starts) on the shipped dual-arm scenario.
"""

import logging
from pathlib import Path

import numpy as np
import pytest

from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ScenarioError

pytest.importorskip("trimesh")
logging.getLogger("drake").setLevel(logging.ERROR)

ARMS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "arms"
DUAL = ARMS / "dual_panda_on_bus.yaml"
GAIN = 30.0


@pytest.fixture(scope="module")
def dual():
    from test_own_robot import erd_share

    erd_share()
    return load_scenario(DUAL)


def test_the_composed_robot_is_drakes_own_processing_of_the_directives(dual):
    """Every link of both arms sits where Drake's ProcessModelDirectives puts it (relative to the
    directives' world), at random joint angles, and has the same mass."""
    from pydrake.multibody.parsing import LoadModelDirectives, Parser, ProcessModelDirectives
    from pydrake.multibody.plant import MultibodyPlant

    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant
    from models.description import installed_packages

    plant, _, robot = shared_orbital_plant(robot_description(dual))
    drake = MultibodyPlant(0.0)
    parser = Parser(drake)
    for name, folder in installed_packages():
        parser.package_map().Add(name, folder)
    ProcessModelDirectives(LoadModelDirectives(str(ARMS / "dual_panda.dmd.yaml")), drake, parser)
    for side in ("left", "right"):
        for joint in ("panda_finger_joint1", "panda_finger_joint2"):
            instance = drake.GetModelInstanceByName(side)
            drake.GetJointByName(joint, instance)  # present in Drake's, welded in ours
    drake.Finalize()
    rng = np.random.default_rng(30)
    ours, theirs = plant.CreateDefaultContext(), drake.CreateDefaultContext()
    root = plant.GetBodyByName("directives_root", robot.instance)
    for _ in range(3):
        q = rng.uniform(-0.5, 0.5, len(robot.joints)) + np.radians(dual.initial_joint_positions_deg)
        for joint, angle in zip(robot.joints, q):
            joint.set_angle(ours, angle)
            side, name = joint.name().split("/")
            drake.GetJointByName(name, drake.GetModelInstanceByName(side)).set_angle(theirs, angle)
        X_WR = plant.EvalBodyPoseInWorld(ours, root)
        compared = 0
        for side in ("left", "right"):
            instance = drake.GetModelInstanceByName(side)
            for index in drake.GetBodyIndices(instance):
                body = drake.get_body(index)
                if body.name().endswith("finger"):  # fingers: welded at their default in ours
                    continue
                mine = plant.GetBodyByName(f"{side}/{body.name()}", robot.instance)
                X_mine = X_WR.inverse() @ plant.EvalBodyPoseInWorld(ours, mine)
                X_drake = drake.EvalBodyPoseInWorld(theirs, body)
                np.testing.assert_allclose(X_mine.GetAsMatrix4(), X_drake.GetAsMatrix4(), atol=1e-12)
                assert mine.default_mass() == body.default_mass()
                compared += 1
        assert compared == 2 * 11


@pytest.mark.slow
def test_both_arms_estimates_converge_where_inspect_says_they_can(dual):
    """The dual-arm scenario noiseless: every estimate inspect calls valid is within 1 % of the
    true force 6/K after its arm's constant force starts, with both observers."""
    from diagrams.build import simulate
    from diagrams.views.analysis import true_wrench_about
    from diagrams.views.inspect import inspect_scenario

    verdicts = {e["name"]: e["valid"] for e in inspect_scenario(dual)["estimates"]}
    result = simulate(dual)
    checked = 0
    for e in dual.estimates:
        (contact,) = [c for c in dual.contacts if c.body == e.body]
        settled = (result.t >= contact.start + 6 / GAIN) & (result.t < contact.end)
        assert verdicts[e.name]
        true = true_wrench_about(result, e.body, e.point)[settled, :3]
        error = np.linalg.norm(result[e.name][settled, :3] - true, axis=1) / np.linalg.norm(true, axis=1)
        assert error.max() < 0.01, (e.name, error.max())
        assert np.all(result[f"{e.name}_valid"][settled] == 1)
        checked += 1
    assert checked == 6


@pytest.mark.parametrize("directives, message", [
    ("- add_model: {name: a, file: package://example-robot-data/robots/panda_description/urdf/panda.urdf}\n"
     "- add_frame: {name: f, X_PF: {base_frame: world, translation: [0, 0, 0]}}\n",
     r"model: bad\.dmd\.yaml, directive 2: add_frame is not supported"),
    ("- add_model: {name: a, file: package://example-robot-data/robots/panda_description/urdf/panda.urdf}\n",
     r"model 'a' is welded to nothing: add an add_weld with child a::panda_link0"),
    ("- add_model: {name: a, file: package://example-robot-data/robots/panda_description/urdf/panda.urdf}\n"
     "- add_weld: {parent: world, child: a::no_such_link}\n",
     r"directive 2: add_weld child 'a::no_such_link': model 'a' has no link 'no_such_link'"),
    ("- add_model: {name: a/b, file: package://example-robot-data/robots/panda_description/urdf/panda.urdf}\n",
     r"directive 1: add_model needs a name of its own without '/'"),
    ("- add_model: {name: a, file: package://example-robot-data/robots/panda_description/urdf/panda.urdf}\n"
     "- add_weld: {parent: world, child: a::panda_link0}\n- add_weld: {parent: a::panda_link7, child: a::panda_link3}\n",
     r"directive 3: add_weld child 'a::panda_link3' has a parent joint in model 'a'; weld its root: a::panda_link0"),
])
def test_directives_the_composition_cannot_take_are_refused_naming_them(tmp_path, dual, directives, message):
    (tmp_path / "bad.dmd.yaml").write_text("directives:\n" + directives)
    (tmp_path / "s.yaml").write_text("model: bad.dmd.yaml\nrobot: {mount: {mass: 200.0}}\n"
                                     "initial_joint_positions_deg: [0, -30, 0, -120, 0, 100, 45]\n"
                                     "duration: 0.5\nsample_rate: 0.0\n")
    with pytest.raises(ScenarioError, match=message):
        load_scenario(tmp_path / "s.yaml")
