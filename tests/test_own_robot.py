"""A robot of the user's own: real arms' URDFs (example-robot-data) on a bus, from scenario files.

Oracles: the true applied wrench (noiseless residuals converge to it, eqs. 6, 21, so an
estimate is within exp(-6) = 0.25 % of it 6/K after a constant force starts, up to the
configuration's drift); the estimate maps' rank, which ``inspect`` reports before the run
and the run's own validity flag must agree with; the plant's own clamped actuation; the
model file's own text (effort limits, joints, bodies).
"""

import dataclasses
import json
import logging
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ScenarioError
from messages import assert_names_field
from models import SHIPPED_MODELS

pytest.importorskip("trimesh")
logging.getLogger("drake").setLevel(logging.ERROR)  # the arms' URDFs use tags Drake ignores

ARMS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "arms"
GAIN = 30.0  # the arm scenarios' observer gains, 1/s


def erd_share() -> Path:
    from models.description import installed_packages

    folders = dict(installed_packages())
    if "example-robot-data" not in folders:
        pytest.skip("example-robot-data is not installed (pip install -e '.[test]')")
    return Path(folders["example-robot-data"])


@pytest.fixture(scope="module")
def arm_runs():
    return {}


def arm_run(arm_runs, name):
    from diagrams.build import simulate

    erd_share()
    if name not in arm_runs:
        arm_runs[name] = simulate(load_scenario(ARMS / f"{name}.yaml"))
    return arm_runs[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda_on_bus", "ur5_on_bus", "xarm7_on_bus"])
def test_noiseless_estimates_of_real_arms_converge_where_inspect_says_they_can(arm_runs, name):
    """Every estimate whose map inspect finds full rank is within 1 % of the true force 6/K
    after a constant force starts on a middle link or at the end effector; an estimate
    inspect flags is flagged by the run as well (its validity output is 0)."""
    from diagrams.views.analysis import true_wrench_about
    from diagrams.views.inspect import inspect_scenario

    result = arm_run(arm_runs, name)
    s = result.scenario
    verdicts = {e["name"]: e["valid"] for e in inspect_scenario(s)["estimates"]}
    checked = 0
    for e in s.estimates:
        (contact,) = [c for c in s.contacts if c.body == e.body]
        settled = (result.t >= contact.start + 6 / GAIN) & (result.t < contact.end)
        if not verdicts[e.name]:
            assert np.all(result[f"{e.name}_valid"][settled] == 0), e.name
            continue
        true = true_wrench_about(result, e.body, e.point)[settled, :3]
        error = np.linalg.norm(result[e.name][settled, :3] - true, axis=1) / np.linalg.norm(true, axis=1)
        assert error.max() < 0.01, (e.name, error.max())
        assert np.all(result[f"{e.name}_valid"][settled] == 1), e.name
        checked += 1
    assert checked >= 5  # at most one estimate of each arm is rank-deficient


def test_ur5_decoupled_estimate_on_the_forearm_is_rank_deficient_before_the_run():
    """The UR5's joints 2-4 are parallel and joint 1's axis passes through the base: the moment
    and joint rows of a forearm contact see only 5 of a wrench's 6 components."""
    from diagrams.views.inspect import inspect_scenario

    erd_share()
    report = {e["name"]: e for e in inspect_scenario(load_scenario(ARMS / "ur5_on_bus.yaml"))["estimates"]}
    assert report["cj_forearm_decoupled"]["rank"] == 5 and not report["cj_forearm_decoupled"]["valid"]
    assert report["cj_forearm_all"]["rank"] == 6 and report["cj_forearm_all"]["valid"]


def test_the_loader_makes_a_free_floating_revolute_tree_and_says_what_it_did():
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    erd_share()
    plant, _, robot = shared_orbital_plant(robot_description(load_scenario(ARMS / "ur5_on_bus.yaml")))
    assert robot.base.name() == "bus" and plant.get_body(robot.base.index()).default_mass() == 200.0
    assert [j.name() for j in robot.joints] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                                "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    # the world weld is gone, the bus floats, and the actuators follow the joints' order
    assert plant.GetUniqueFloatingBaseBodyOrThrow(robot.instance).name() == "bus"
    assert [plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()] == ["bus"]
    actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices(robot.instance)]
    assert [a.joint().name() for a in actuators] == [j.name() for j in robot.joints]
    # effort limits as the file states them (150 N m shoulder and elbow, 28 N m wrist)
    assert [a.effort_limit() for a in actuators] == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    assert any("world_joint" in note for note in robot.notes)

    plant, _, robot = shared_orbital_plant(robot_description(load_scenario(ARMS / "panda_on_bus.yaml")))
    # no transmissions in the Panda's URDF: actuators added, with the URDF's <limit effort>
    actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices(robot.instance)]
    assert [a.effort_limit() for a in actuators] == [87.0] * 4 + [12.0] * 3
    # URDF damping (0.003 N m s/rad) removed, fingers welded, the hand frame is the end effector
    assert all(j.default_damping() == 0.0 for j in robot.joints)
    assert not plant.HasJointNamed("panda_finger_joint1") and plant.num_constraints() == 0
    assert robot.ee_frame.name() == "panda_hand_tcp"
    assert any("damping" in note for note in robot.notes)


def _panda(tmp_path, **robot):
    """A Panda scenario file with ``robot:`` keys changed (None removes a key)."""
    from pydrake.common.yaml import yaml_dump, yaml_load_data

    raw = yaml_load_data((ARMS / "panda_on_bus.yaml").read_text())
    for key, value in robot.items():
        if value is None:
            raw["robot"].pop(key, None)
        else:
            raw["robot"][key] = value
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml_dump(raw))
    return path


@pytest.mark.parametrize("change, message", [
    (dict(mount={"arm_root": "panda_link99"}), r"robot\.mount\.arm_root: no body 'panda_link99'"),
    (dict(mount={"arm_root": "panda_link3"}), r"robot\.mount\.arm_root: 'panda_link3' has a parent joint"),
    (dict(end_effector_frame="gripper"), r"robot\.end_effector_frame: no frame or body 'gripper'"),
    (dict(weld_joints=["panda_finger_joint1"]), r"robot\.weld_joints: panda_finger_joint2 mimics"),
    (dict(weld_joints=[]), r"robot\.weld_joints: .*mimics panda_finger_joint1"),
    (dict(weld_joints=["panda_joint9"]), r"robot\.weld_joints: no joint 'panda_joint9'"),
    (dict(mount=None, base_body="panda_hand"), r"robot\.base_body: 'panda_hand' has a parent joint"),
    (dict(mount=None, base_body="nothing"), r"robot\.base_body: no body 'nothing'"),
])
def test_bad_robot_keys_name_the_key(tmp_path, change, message):
    erd_share()
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_panda(tmp_path, **change))


def test_a_prismatic_joint_left_in_the_arm_is_refused(tmp_path):
    """Welding only the mimic finger leaves a prismatic joint: refused, naming it."""
    erd_share()
    with pytest.raises(ScenarioError, match=r"joint 'panda_finger_joint1' is a prismatic joint.*weld_joints"):
        load_scenario(_panda(tmp_path, weld_joints=["panda_finger_joint2"]))


def test_unknown_package_and_missing_file_name_the_key(tmp_path):
    erd_share()
    urdf = tmp_path / "arm.urdf"
    text = (erd_share() / "robots/panda_description/urdf/panda.urdf").read_text()
    urdf.write_text(text.replace("package://example-robot-data/", "package://no-such-package/"))
    (tmp_path / "s.yaml").write_text(
        "model: arm.urdf\nrobot: {mount: {arm_root: panda_link0}, weld_joints: [panda_finger_joint1, "
        "panda_finger_joint2]}\ninitial_joint_positions_deg: [0, 0, 0, -90, 0, 90, 0]\n")
    with pytest.raises(ScenarioError, match=r"robot\.package_paths: .*unknown package 'no-such-package'"):
        load_scenario(tmp_path / "s.yaml")
    # the package given by the user, relative to the scenario file, resolves it
    (tmp_path / "s2.yaml").write_text(
        f"model: arm.urdf\nrobot: {{package_paths: {{no-such-package: {erd_share()}}}, mount: {{arm_root: "
        "panda_link0}, weld_joints: [panda_finger_joint1, panda_finger_joint2]}\n"
        "initial_joint_positions_deg: [0, 0, 0, -90, 0, 90, 0]\n")
    assert load_scenario(tmp_path / "s2.yaml").robot.package_paths == {"no-such-package": str(erd_share())}
    (tmp_path / "s3.yaml").write_text("model: missing.urdf\n")
    with pytest.raises(ScenarioError, match=r"model: no such file .*missing\.urdf"):
        load_scenario(tmp_path / "s3.yaml")
    with pytest.raises(ScenarioError) as refused:
        load_scenario(data="model: panda\n")
    assert_names_field(refused.value, "model", sorted(SHIPPED_MODELS) + ["model file"])
    with pytest.raises(ScenarioError, match=r"robot: applies only to a model file"):
        load_scenario(data="robot: {base_body: base}\n")


@pytest.mark.slow
def test_cli_exits_2_on_bad_robot_and_writes_nothing(tmp_path):
    erd_share()
    bad = _panda(tmp_path, end_effector_frame="gripper")
    out = tmp_path / "out"
    for command in (["run", str(bad), "--out", str(out)], ["inspect", str(bad), "--json", str(tmp_path / "r.json")]):
        done = subprocess.run([sys.executable, "-m", "diagrams", *command], capture_output=True, text=True)
        assert done.returncode == 2, done.stderr
        assert "robot.end_effector_frame: no frame or body 'gripper'" in done.stderr
    assert not out.exists() and not (tmp_path / "r.json").exists()


def _clamped_paper_robot(tmp_path, effort: float):
    """The paper robot as a model file whose joints have the effort limit ``effort`` (N m)."""
    from models import SHIPPED_MODELS

    text = SHIPPED_MODELS["paper_robot"].read_text().replace('effort="1e6"', f'effort="{effort!r}"')
    (tmp_path / "limited.urdf").write_text(text)
    return tmp_path / "limited.urdf"


def test_an_effort_limit_is_reported_and_is_not_a_contact(tmp_path):
    """A joint target 30 deg away asks for more than 20 N m: the plant clamps it, the run says
    so, and the torque sensors read the clamped torque, so the contact-free residuals stay at
    numerical zero (reading the command instead, they would be off by the clamped excess)."""
    from diagrams.build import simulate
    from diagrams.views.outputs import effort_limit_metrics

    model = _clamped_paper_robot(tmp_path, 20.0)
    (tmp_path / "s.yaml").write_text(
        f"model: {model.name}\nduration: 1.0\nsample_rate: 200.0\n"
        "joint_targets_deg: [-3.0, 60.0, 0.0, 130.0, 0.0, -60.0, 0.0]\n"
        "observers: [{name: cj, kind: centroid_joints}, {name: bj, kind: base_joints}]\n")
    s = load_scenario(tmp_path / "s.yaml")
    result = simulate(s)
    limits = effort_limit_metrics(result)
    assert limits["clamped"] and "joint2" in limits["joints"]
    command, applied = result["joint_torques"], result["applied_joint_torques"]
    assert np.abs(applied).max() <= 20.0 + 1e-12 and np.abs(command).max() > 25.0
    for observer in ("cj", "bj"):
        residuals = result[f"{observer}_residuals"]
        assert np.abs(residuals[:, 6:]).max() < 1e-3 * (np.abs(command - applied).max())
    # The same run without limits is the shipped robot's: not clamped.
    free = dataclasses.replace(s, model=str(_clamped_paper_robot(tmp_path, 1e6)))
    assert not effort_limit_metrics(simulate(dataclasses.replace(free, duration=0.2)))["clamped"]


def test_model_error_by_body_name_changes_that_body_only(tmp_path):
    from diagrams.build import build_diagram

    erd_share()
    s = load_scenario(ARMS / "panda_on_bus.yaml")
    wrong = load_scenario(data=(ARMS / "panda_on_bus.yaml").read_text().replace(
        "model: package://", "model_error: {bodies: {panda_hand: {mass_scale: 1.5}, bus: {com_offset: "
        "[0.0, 0.01, 0.0]}}}\nmodel: package://"))
    assert wrong.model_error.bodies["panda_hand"].mass_scale == 1.5
    built = build_diagram(wrong)
    plant, context = built.plant, built.observer_dynamics.new_plant_context()
    for body in (plant.get_body(b) for b in plant.GetBodyIndices(built.robot.instance)):
        true, model = body.default_spatial_inertia(), body.CalcSpatialInertiaInBodyFrame(context)
        scale = 1.5 if body.name() == "panda_hand" else 1.0
        assert model.get_mass() == pytest.approx(scale * true.get_mass(), rel=1e-15, abs=0)
        offset = [0.0, 0.01, 0.0] if body.name() == "bus" else [0.0, 0.0, 0.0]
        np.testing.assert_allclose(model.get_com(), true.get_com() + offset, atol=1e-15)
    with pytest.raises(ScenarioError, match=r"model_error\.bodies\.panda_link9: unknown body 'panda_link9'"):
        load_scenario(data=(ARMS / "panda_on_bus.yaml").read_text().replace(
            "model: package://", "model_error: {bodies: {panda_link9: {mass_scale: 1.5}}}\nmodel: package://"))
    assert s.model_error is None


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda_on_bus", "ur5_on_bus", "xarm7_on_bus"])
def test_ideal_isolation_on_the_arms_own_meshes(name):
    """Ideal residuals of a push at a grid of exposed points of every link's own collision
    meshes (STL converted to OBJ; welded hands and flanges counted as their link): each isolates
    on the right link within 2 mm (or within its reported sigma where another point of the link
    fits as well), or is honestly ambiguous with the right link among the candidates; never a
    confident wrong link."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant
    from observers.contacts.isolation import ContactLocator
    from test_isolation import TINY, first_entry_pushes

    erd_share()
    s = load_scenario(ARMS / f"{name}.yaml")
    plant, scene_graph, robot = shared_orbital_plant(robot_description(s))
    locator = ContactLocator(plant, scene_graph, robot, "centroid_joints")
    # every link's own geometry is its mesh (welded fingers and flanges may add boxes)
    assert all(locator.surfaces[i].shapes[0].kind == "mesh" for i in range(1, len(locator.bodies)))
    q = np.radians(s.initial_joint_positions_deg)
    rng = np.random.default_rng(16)
    covariance = TINY ** 2 * np.eye(locator.m)
    isolated = cases = 0
    for i in range(1, len(locator.bodies)):  # the links (the base is the bus box)
        tested = 0
        for point, residuals, _ in first_entry_pushes(locator, q, i, rng, 6):
            answer = locator.isolate(residuals, q, covariance)
            tested += 1
            if answer.status == "isolated":
                assert answer.body_name == locator.body_names[i], (answer.body_name, locator.body_names[i])
                # Within 2 mm, or, where another point of the link fits as well (the UR5's shoulder, which
                # only joint 1 and the base see), within the reported sigma, which then spans both.
                error = np.linalg.norm(answer.point_in_body - point)
                assert error < max(2e-3, answer.point_sigma_m * (1 + 1e-9)), (locator.body_names[i], point, error,
                                                                             answer.point_sigma_m)
                isolated += 1
            else:
                assert answer.status == "ambiguous", answer.status
                assert locator.body_names[i] in [c.body_name for c in answer.ambiguous]
        assert tested == 6, locator.body_names[i]
        cases += tested
    assert isolated >= 0.8 * cases, (isolated, cases)


def test_an_sdf_arm_with_relative_stl_meshes_loads_and_estimates(tmp_path):
    """An SDF model of the user's own (its base in the file, relative STL mesh URIs, joint
    damping, effort limits, no actuators): loaded with notes, and a noiseless constant force
    on its middle link estimated within 1 % 6/K after it starts."""
    import trimesh

    from diagrams.build import simulate
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant
    from diagrams.views.analysis import true_wrench_about

    (tmp_path / "meshes").mkdir()
    trimesh.creation.cylinder(radius=0.05, height=0.4, sections=24).export(tmp_path / "meshes" / "link.stl")
    from models.chain import mesh_arm_sdf

    (tmp_path / "arm.sdf").write_text(mesh_arm_sdf("meshes/link.stl", [
        (4.0, "bus", "0 0 0.4", "0 0 1"), (3.0, "l1", "0 0 0.2", "0 1 0"), (2.0, "l2", "0 0 0.2", "1 0 0")],
        damping=0.2))
    (tmp_path / "s.yaml").write_text(
        "model: arm.sdf\nrobot: {base_body: bus}\nduration: 0.9\nsample_rate: 0.0\n"
        "initial_joint_positions_deg: [20, -40, 30]\n"
        "observers: [{name: cj, kind: centroid_joints, gains: {force: 30, moment: 30, joints: 30}}]\n"
        "contacts: [{body: l2, point: [0.05, 0, 0.1], force: [0.5, -0.3, 0.4], start: 0.2, end: 0.9}]\n"
        "estimates: [{name: l2, observer: cj, residuals: all, force_only: true, body: l2, point: [0.05, 0, 0.1]}]\n")
    s = load_scenario(tmp_path / "s.yaml")
    plant, scene_graph, robot = shared_orbital_plant(robot_description(s))
    assert robot.base.name() == "bus" and [j.name() for j in robot.joints] == ["j1", "j2", "j3"]
    assert all(j.default_damping() == 0 for j in robot.joints)
    assert [plant.get_joint_actuator(a).effort_limit() for a in plant.GetJointActuatorIndices(robot.instance)] \
        == [80.0] * 3
    assert any("damping" in n for n in robot.notes)
    # the STL collision mesh reached SceneGraph as OBJ, and the isolation geometry reads it
    from observers.contacts.geometry import link_shapes

    (shape,) = link_shapes(plant, scene_graph, plant.GetBodyByName("l2"))
    assert shape.kind == "mesh"
    result = simulate(s)
    settled = (result.t >= 0.2 + 6 / GAIN) & (result.t < 0.9)
    true = true_wrench_about(result, "l2", [0.05, 0, 0.1])[settled, :3]
    error = np.linalg.norm(result["l2"][settled, :3] - true, axis=1) / np.linalg.norm(true, axis=1)
    assert error.max() < 0.01


@pytest.mark.parametrize("joint_type, message", [
    ("floating", r"joint 'joint4' is a floating joint inside the arm"),
    ("planar", r"joint 'joint4' is a planar joint"),
    ("prismatic", r"joint 'joint4' is a prismatic joint"),
])
def test_unsupported_joints_exit_2_naming_the_joint(tmp_path, joint_type, message):
    from models import SHIPPED_MODELS

    text = SHIPPED_MODELS["paper_robot"].read_text().replace(
        '<joint name="joint4" type="revolute">', f'<joint name="joint4" type="{joint_type}">')
    text = re.sub(r'<transmission name="transmission4">.*?</transmission>', "", text, flags=re.S)
    (tmp_path / "arm.urdf").write_text(text)
    (tmp_path / "s.yaml").write_text("model: arm.urdf\n")
    with pytest.raises(ScenarioError, match=message):
        load_scenario(tmp_path / "s.yaml")
    done = subprocess.run([sys.executable, "-m", "diagrams", "inspect", str(tmp_path / "s.yaml")],
                          capture_output=True, text=True)
    assert done.returncode == 2 and re.search(message, done.stderr), done.stderr


@pytest.mark.slow
def test_a_campaign_on_a_model_file_runs_on_worker_processes(tmp_path):
    """The model file travels in the scenario (an absolute path or a package URI), not in a
    process-global registry: spawned workers load it themselves."""
    from diagrams.campaigns.campaign import load_campaign
    from diagrams.campaigns.runner import run_campaign

    erd_share()
    (tmp_path / "c.yaml").write_text(
        f"name: ur5\nscenario: {ARMS / 'ur5_on_bus.yaml'}\nexecutor: {{kind: local, workers: 2}}\n"
        "parameters:\n  - {path: 'contacts[1].force', values: [[-1.0, 2.0, -1.5], [1.0, -2.0, 1.5]]}\n"
        "metrics: [estimates.cj_wrist_all.force_rms_norm]\n")
    loaded = load_campaign(tmp_path / "c.yaml")
    summary = run_campaign(loaded, tmp_path / "out", workers=2, progress=False)
    assert summary.ran == 2 and not summary.errors
    from diagrams.campaigns.store import ResultsStore

    with ResultsStore(tmp_path / "out", create=False) as store:
        stored = {case["case_id"]: case["metrics"] for case in store.cases()}
    # the workers' numbers are this process's for the same case: they loaded the same robot
    from diagrams.build import simulate
    from diagrams.config.loading import scenario_from_data
    from diagrams.views.outputs import compute_metrics

    case = loaded.cases[1]
    here = compute_metrics(simulate(scenario_from_data(json.loads(case.scenario_json))))
    (worker,) = [m for key, m in stored.items() if key == case.case_id]
    assert worker["estimates.cj_wrist_all.force_rms_norm"] == here["estimates"]["cj_wrist_all"]["force_rms_norm"]


@pytest.mark.slow
def test_panda_with_paper_sensors_detects_and_isolates_on_its_mesh():
    """Fig. 5's pipeline on the Panda: Table-2 noise, the contact on link 4's own STL mesh is
    detected within 30 ms, isolated on panda_link4 with its point within 3 sigma, no false alarm."""
    from diagrams.build import simulate
    from diagrams.views.outputs import compute_metrics

    erd_share()
    metrics = compute_metrics(simulate(load_scenario(ARMS / "panda_on_bus_paper_sensors.yaml")))
    (contact,) = metrics["detection"]["contacts"]
    assert contact["delay_s"] is not None and contact["delay_s"] <= 0.03
    assert metrics["detection"]["false_alarms"] == 0
    (isolated,) = metrics["isolation"]["contacts"]
    assert isolated["status"] == "isolated" and isolated["body"] == isolated["true_body"] == "panda_link4"
    assert isolated["point_error_m"] < 3 * isolated["point_sigma_m"]


@pytest.mark.slow
@pytest.mark.parametrize("point, force, seed", [
    ([0.0006, -0.1205, -0.0324], [-5.30, 38.57, -1.96], 0),  # was isolated on panda_link2
    ([-0.0438, -0.0246, -0.1920], [-23.12, -8.50, 22.12], 8),  # was isolated on the bus, 77 cm off
])
def test_a_panda_link1_impact_the_noise_hides_is_not_isolated_on_another_body(point, force, seed):
    """A 40 ms hit on panda_link1 with Table-2 noise. Its impulse is mostly a moment about the
    system's centre of mass with a little torque on joint 1: link 2 and the bus (a moment alone)
    differ from it on the joint rows, so the answer rests on their noise (noiseless margins 5.6
    over link 2 and 0.6 over the bus; these noise draws put the other body ahead). The impulse's
    noise there came from a lag-window estimate with about 17 degrees of freedom from the 1.5 s
    calibration: these two draws' put three joint rows at 0.53-0.63 of the variance measured over
    30 contact-free runs, and the wrong body was isolated with a margin of 2.1-2.2. The answer
    must not be a confident wrong one (issue 29)."""
    from diagrams.build import simulate
    from diagrams.config.scenario import ContactConfig
    from diagrams.views.outputs import isolation_metrics

    erd_share()
    base = load_scenario(ARMS / "panda_on_bus_paper_sensors.yaml")
    hit = ContactConfig(body="panda_link1", point=point, force=force, profile="half_sine", start=2.5, end=2.54)
    metrics = isolation_metrics(simulate(dataclasses.replace(base, contacts=[hit], estimates=[], duration=3.0,
                                                             random_seed=seed)))
    (entry,) = metrics["contacts"]
    assert entry["status"] in ("isolated", "ambiguous"), entry
    assert not entry["wrong_isolated"], entry


def _erd_arm(tmp_path, urdf: str, arm_root: str, angles, extra: str = "") -> Path:
    path = tmp_path / "arm.yaml"
    path.write_text(f"model: package://example-robot-data/robots/{urdf}\n"
                    f"robot: {{mount: {{arm_root: {arm_root}}}{extra}}}\n"
                    f"initial_joint_positions_deg: {list(angles)}\nduration: 0.5\nsample_rate: 0.0\n")
    return path


def test_a_link_with_only_visual_geometry_gets_its_visual_shapes_as_collision(tmp_path):
    """The SO-100 arm's gripper and jaw have visual meshes and no <collision>: they get their visual
    meshes (as convex hulls) with a note, so the isolation has a surface on them and a push on the
    jaw isolates there, not on another body."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant
    from observers.contacts.isolation import ContactLocator
    from test_isolation import TINY, first_entry_pushes

    erd_share()
    s = load_scenario(_erd_arm(tmp_path, "so_arm_description/urdf/so100.urdf", "base", [0, 100, -90, -30, 0, 20]))
    plant, scene_graph, robot = shared_orbital_plant(robot_description(s))
    assert any("no collision geometry on 'gripper', 'jaw'" in n for n in robot.notes), robot.notes
    locator = ContactLocator(plant, scene_graph, robot, "centroid_joints")
    jaw = locator.body_names.index("jaw")
    assert locator.surfaces[jaw].shapes and locator.surfaces[locator.body_names.index("gripper")].shapes
    q = np.radians(s.initial_joint_positions_deg)
    tested = 0
    for _, residuals, _ in first_entry_pushes(locator, q, jaw, np.random.default_rng(30), 1000):
        answer = locator.isolate(residuals, q, TINY ** 2 * np.eye(locator.m))
        assert answer.status != "isolated" or answer.body == jaw, answer.body_name
        assert answer.status != "ambiguous" or jaw in [c.body for c in answer.ambiguous]
        tested += 1
    assert tested >= 2  # the jaw is small and its hulls cover each other: few pushes enter where they push


def test_a_material_defined_twice_with_two_colours_is_renamed_with_a_note(tmp_path):
    """Kinova's URDF defines 'carbon_fiber' twice with different colours, which Drake's parser
    refuses; the loader renames the second and says so."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    erd_share()
    s = load_scenario(_erd_arm(tmp_path, "kinova_description/robots/kinova.urdf", "base", [0, 180, 90, 0, 60, 0]))
    _, _, robot = shared_orbital_plant(robot_description(s))
    assert any("materials defined again with another colour, renamed: 'carbon_fiber'" in n for n in robot.notes)
    assert len(robot.joints) == 6


def _three_link_arm(tmp_path, extra_links: str = "", extra_joints: str = "", link2_visual: str = "",
                    link2_collision: str = "<box size='0.05 0.05 0.3'/>") -> Path:
    """A URDF of three links in a row (two revolute joints) on a bus, with a vendor defect added."""
    inertial = ("<inertial><mass value='1'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/>"
                "</inertial>")
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(f"""<robot name="arm">
  <link name="l0">{inertial}<collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="l1">{inertial}<collision><origin xyz="0 0 0.15"/><geometry><box size="0.05 0.05 0.3"/></geometry></collision></link>
  <link name="l2">{inertial}{link2_visual}<collision><origin xyz="0 0 0.15"/><geometry>{link2_collision}</geometry></collision></link>
  {extra_links}
  <joint name="j1" type="revolute"><parent link="l0"/><child link="l1"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  {extra_joints}
</robot>""")
    path = tmp_path / "arm.yaml"
    path.write_text(f"model: {urdf}\nrobot: {{mount: {{arm_root: l0}}}}\ninitial_joint_positions_deg: [20, 30]\n"
                    "duration: 0.5\nsample_rate: 0.0\n")
    return path


def _drake_refuses(urdf: Path, match: str) -> None:
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()  # with a SceneGraph: Drake reads visuals (and their materials) only then
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)  # held here, for the parser's lifetime
    parser = Parser(plant)
    with pytest.raises(Exception, match=match):
        parser.AddModels(str(urdf))


def test_a_mimic_tag_on_a_fixed_joint_is_dropped_with_a_note(tmp_path):
    """Talos's grippers (talos_left_arm.urdf, talos_reduced.urdf) have fixed joints with a <mimic>
    tag, which Drake's parser refuses ("has 0 DOF cannot mimic"); the loader drops the tag and says so."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    s = load_scenario(_three_link_arm(
        tmp_path, extra_links="<link name='pad'/>",
        extra_joints="<joint name='pad_joint' type='fixed'><parent link='l2'/><child link='pad'/>"
                     "<mimic joint='j2' multiplier='1' offset='0'/></joint>"))
    _drake_refuses(tmp_path / "arm.urdf", "0 DOF cannot mimic")
    plant, _, robot = shared_orbital_plant(robot_description(s))
    assert any("the tag dropped on 'pad_joint'" in n for n in robot.notes), robot.notes
    assert [j.name() for j in robot.joints] == ["j1", "j2"] and plant.num_constraints() == 0

    erd_share()  # the vendor file itself now loads (with its dangling transmission dropped too)
    s = load_scenario(_erd_arm(tmp_path, "talos_data/robots/talos_left_arm.urdf", "arm_left_1_link",
                               [115.5, -28.0, -40.5, -29.0, 32.0, -8.0], ", weld_joints: [gripper_left_joint]"))
    _, _, robot = shared_orbital_plant(robot_description(s))
    assert len(robot.joints) == 6 and any("the tag dropped on 'gripper_left_inner_double_joint'" in n
                                          for n in robot.notes), robot.notes
    assert any("transmissions of joints the file does not have, dropped: arm_left_1_trans" in n for n in robot.notes)


def test_a_transmission_of_a_joint_the_file_does_not_have_is_dropped_with_a_note(tmp_path):
    """talos_left_arm.urdf keeps the transmission of arm_left_1_joint, a joint it does not have; Drake's
    parser refuses the file ("Transmission specifies joint ... which does not exist"). The loader drops
    it and says so; the other transmissions stay (their joints keep the actuators Drake makes)."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    def transmission(name, joint):
        return (f"<transmission name='{name}'><type>transmission_interface/SimpleTransmission</type>"
                f"<joint name='{joint}'><hardwareInterface>EffortJointInterface</hardwareInterface></joint>"
                f"<actuator name='{name}_motor'><mechanicalReduction>1</mechanicalReduction></actuator></transmission>")

    s = load_scenario(_three_link_arm(tmp_path, extra_joints=transmission("t0", "j0") + transmission("t1", "j1")))
    _drake_refuses(tmp_path / "arm.urdf", "Transmission specifies joint 'j0' which does not exist")
    plant, _, robot = shared_orbital_plant(robot_description(s))
    assert any(n == "transmissions of joints the file does not have, dropped: t0 (joint j0)" for n in robot.notes)
    assert [j.name() for j in robot.joints] == ["j1", "j2"]


def test_a_material_is_first_where_drake_reads_it_first_the_robots_own_before_the_links(tmp_path):
    """talos_full_v2.urdf refers to 'DarkGrey', then defines it in a link (0.5 grey) and again at its end
    (0.2 grey, a <robot> material, which Drake reads before any link). The renamed definition is the
    link's, so the early reference names the <robot> one that Drake has already read."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    s = load_scenario(_three_link_arm(
        tmp_path,
        link2_visual="<visual><geometry><sphere radius='0.02'/></geometry><material name='DarkGrey'/></visual>"
                     "<visual><geometry><sphere radius='0.03'/></geometry>"
                     "<material name='DarkGrey'><color rgba='0.5 0.5 0.5 1'/></material></visual>",
        extra_joints="<material name='DarkGrey'><color rgba='0.2 0.2 0.2 1'/></material>"))
    _, _, robot = shared_orbital_plant(robot_description(s))
    assert any("materials defined again with another colour, renamed: 'DarkGrey' (1x)" in n for n in robot.notes)
    assert not any("never defined" in n or "before their definition" in n for n in robot.notes), robot.notes


def test_a_reference_to_a_material_never_defined_is_dropped_with_a_note(tmp_path):
    """talos_reduced_corrected.urdf's visuals refer to material 'FlatBlack', defined nowhere in the
    file, which Drake's parser refuses ("not previously defined"); the loader drops the reference
    (Drake's default colour) and says so. A reference to a material defined later stays."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    s = load_scenario(_three_link_arm(
        tmp_path, link2_visual="<visual><geometry><box size='0.05 0.05 0.3'/></geometry>"
                               "<material name='FlatBlack'/></visual>"
                               "<visual><geometry><sphere radius='0.02'/></geometry><material name='Grey'/></visual>",
        extra_links="<material name='Grey'><color rgba='0.5 0.5 0.5 1'/></material>"))
    _drake_refuses(tmp_path / "arm.urdf", "FlatBlack.*not previously defined")
    _, _, robot = shared_orbital_plant(robot_description(s))
    notes = [n for n in robot.notes if "never defined" in n]
    assert len(notes) == 1 and "'FlatBlack' (1x)" in notes[0] and "Grey" not in notes[0], robot.notes


def test_a_mesh_uri_with_an_empty_package_name_is_read_as_the_package_it_names(tmp_path):
    """talos_full_v2.urdf names 93 meshes as package:///example-robot-data/..., an empty package name
    followed by the package; the loader reads package://example-robot-data/... with a note, and the
    mesh is the link's collision surface."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant
    from observers.contacts.geometry import link_shapes

    erd_share()
    mesh = "package:///example-robot-data/robots/panda_description/meshes/collision/link4.stl"
    s = load_scenario(_three_link_arm(tmp_path, link2_collision=f"<mesh filename='{mesh}'/>"))
    plant, scene_graph, robot = shared_orbital_plant(robot_description(s))
    assert any("1 mesh URIs with an empty package name" in n and "package://example-robot-data/..." in n
               for n in robot.notes), robot.notes
    (shape,) = link_shapes(plant, scene_graph, plant.GetBodyByName("l2"))
    assert shape.mesh is not None
    # a URI that leaves its package is still refused after the reading
    bad = "package:///example-robot-data/../../../../etc/passwd"
    (tmp_path / "bad").mkdir()  # another file: the plants are kept per model file
    with pytest.raises(ScenarioError, match="leaves package 'example-robot-data'"):
        load_scenario(_three_link_arm(tmp_path / "bad", link2_collision=f"<mesh filename='{bad}'/>"))


def _panda_impacts(sensors: str, draw: int, gap: float = 0.1):
    """``panda_on_bus_paper_sensors.yaml`` with two 40 ms half-sine impacts of 20-40 N on two
    random Panda links, ``gap`` s apart, at exposed points pushing into their surfaces (the
    isolation study's sampler, seed 7, the ``draw``-th pair)."""
    from diagrams.campaigns.surface_contacts import study_locator, surface_contact
    from diagrams.config.resolve import robot_description
    from diagrams.config.scenario import ContactConfig

    base = load_scenario(ARMS / "panda_on_bus_paper_sensors.yaml")
    locator = study_locator(robot_description(base))
    q = np.radians(base.initial_joint_positions_deg)
    rng = np.random.default_rng(7)
    links = locator.body_names[1:]
    for _ in range(draw + 1):
        contacts = []
        for k, body in enumerate(rng.choice(links, 2, replace=False)):
            point, direction = surface_contact(rng, locator, body, q)
            R = locator.dynamics.body_pose_in_base(q, locator.bodies[locator.body_names.index(body)]).rotation().matrix()
            start = 2.5 + k * (0.04 + gap)
            contacts.append(ContactConfig(body=str(body), point=list(point), force=list(rng.uniform(20, 40) * R @ direction),
                                          profile="half_sine", start=start, end=start + 0.04))
    changes = dict(contacts=contacts, estimates=[], duration=3.4)
    if sensors == "ideal":
        changes |= dict(sensors="ideal", sensor_parameters=None, base_velocity="truth", attitude="truth")
    return dataclasses.replace(base, **changes)


@pytest.mark.slow
@pytest.mark.parametrize("draw", [1, 4])
def test_panda_impacts_while_the_arm_swings_are_each_isolated_within_1_mm(draw):
    """Two impacts 0.1 s apart on the Panda (ideal sensors): the second comes while the light arm
    still swings from the first, so its impulse's map must be taken where the impulse acted (the
    running impulse's blocks weight their joint angles by each sample's impulse). Each impact is
    isolated on its link within 1 mm; with the blocks' mean angles the second was ``no_fit``."""
    from diagrams.build import simulate
    from diagrams.views.outputs import isolation_metrics

    erd_share()
    metrics = isolation_metrics(simulate(_panda_impacts("ideal", draw)))
    assert metrics["count_reported"] == 2 and metrics["extra_isolated"] == 0, metrics
    for entry in metrics["contacts"]:
        assert entry["status"] == "isolated" and entry["correct_body"], entry
        assert entry["point_error_m"] < 1e-3, entry


@pytest.mark.slow
def _panda_two_in_sequence(tmp_path, true_filters: bool) -> Path:
    """The Panda scenario with its contact twice in sequence (2.0 and 2.8 s, both to 3.6 s), as the
    own-robot study runs it with ``--contacts 2``; ``true_filters``: true base velocity and attitude."""
    erd_share()
    text = (ARMS / "panda_on_bus_paper_sensors.yaml").read_text()
    contact = "  - {body: panda_link4, point: [-0.0616, -0.0086, 0.0706], force: [2.77, 5.01, -5.94], "
    assert contact + "start: 2.5, end: 3.5}\n" in text
    text = text.replace(contact + "start: 2.5, end: 3.5}\n", contact + "start: 2.0, end: 3.6}\n" +
                        contact + "start: 2.8, end: 3.6}\n")
    text = text.replace("calibration_end: 2.0", "calibration_end: 1.8").replace("duration: 4.5", "duration: 4.0")
    if true_filters:
        text = text.replace("base_velocity: kalman", "base_velocity: truth").replace("attitude: mekf", "attitude: truth")
        text = "\n".join(line for line in text.splitlines() if not line.startswith(("kalman_filter", "attitude_filter")))
    path = tmp_path / "panda_two_in_sequence.yaml"
    path.write_text(text + "\n")
    return path


def test_panda_second_contact_after_an_ambiguous_first_is_not_taken_back(tmp_path):
    """The own-robot study on the Panda with two contacts in sequence (2.0 and 2.8 s; true base
    velocity and attitude), case 39 of seed 21: a push on link 1, answered ``ambiguous`` (link 1
    or 2), then one on link 2. The change test saw the second; the false-change test held the
    first "anywhere on its body" and took the second back, and the first contact's window then
    averaged both pushes: isolated on link 2, 19 cm off, with a margin of 8 and a sigma of 0.3 mm.
    Held at its best point, the first no longer explains the second's window: two contacts are
    listed, none isolated on a wrong body."""
    from diagrams.build import simulate
    from diagrams.campaigns.isolation_study import study_campaign
    from diagrams.config.loading import scenario_from_data
    from diagrams.views.outputs import isolation_metrics

    path = _panda_two_in_sequence(tmp_path, true_filters=True)
    case = study_campaign(40, 21, 2, "sequential", 1.0, path).cases[39]
    metrics = isolation_metrics(simulate(scenario_from_data(json.loads(case.scenario_json))))
    assert [e["true_body"] for e in metrics["contacts"]] == ["panda_link1", "panda_link2"]
    assert metrics["count_reported"] == 2
    for entry in metrics["contacts"]:
        assert not entry["wrong_isolated"], entry


@pytest.mark.parametrize("case_index, body", [(1, "panda_link1"), (56, "bus")])
def test_panda_answers_are_what_a_wider_surface_search_gives(tmp_path, monkeypatch, case_index, body):
    """The own-robot study on the Panda, two contacts in sequence with the paper's sensors, cases 1
    (a push on link 1, then one on link 4) and 56 (the base, then link 4) of seed 21. Each body's
    search starts from its best 8 grid points, and on the Panda's meshes the descent from them can
    stall at a mesh edge, or miss a valley between grid points: case 1's link 1 came out at a chi2
    of 788 where it is 6.1 (an update ``no_fit``, other updates' margins up to twice what the data
    give), case 56's base at 11 where it is 7.1. A body whose best line could decide the answer is
    searched again from 64, and on a mesh pattern-searched where its descent stalled: at every
    update the answer, and its margin, are those of a search that starts every body from 64 grid
    points and pattern-searches every place a seed ended (one round more than the isolator's)."""
    from diagrams.build import simulate
    from diagrams.campaigns.isolation_study import study_campaign
    from diagrams.config.loading import scenario_from_data
    import observers.contacts.isolation as isolation

    path = _panda_two_in_sequence(tmp_path, true_filters=False)
    case = study_campaign(case_index + 1, 21, 2, "sequential", 1.0, path).cases[case_index]
    isolate, body_fit, compared = isolation.ContactLocator.isolate, isolation.ContactLocator._body_fit, []

    def widest(self, i, *args, grid_seeds=None, polish_ends=None, **kwargs):
        return body_fit(self, i, *args, grid_seeds=64, polish_ends=self._faceted[i], **kwargs)

    def compare(self, *args, **kwargs):
        answer = isolate(self, *args, **kwargs)
        with monkeypatch.context() as wider:
            wider.setattr(isolation.ContactLocator, "_body_fit", widest)
            wider.setattr(isolation, "STALLED_GAIN", -np.inf)
            wider.setattr(isolation, "MESH_POLISH_SHAPE", (isolation._POLISH_ROUNDS, isolation._POLISH_WIDTH))
            reference = isolate(self, *args, **kwargs)
        compared.append(((answer.status, answer.body), (reference.status, reference.body),
                         answer.margin, reference.margin))
        return answer

    monkeypatch.setattr(isolation.ContactLocator, "isolate", compare)
    scenario = scenario_from_data(json.loads(case.scenario_json))
    assert scenario.contacts[0].body == body
    simulate(scenario)
    assert len(compared) > 20
    for got, wider, margin, wider_margin in compared:
        assert got == wider
        assert margin == pytest.approx(wider_margin, abs=0.05) or min(margin, wider_margin) > 6
