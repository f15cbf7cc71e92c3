"""Checks made when a scenario is loaded, before anything is simulated:
the initial scene of objects and robot, objects too fast for the integrator's step, the
model file's inertias and joint tree, package URIs, collision mesh files, the size and length
of a run, and the progress bar's refresh by wall time.

Oracles: Drake's own geometry (box faces at known places), the arithmetic of the rules the
checks state (speed times step against half the thinnest extent; samples times channels), and
the behaviour the checks prevent, named in each test."""

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ScenarioError

SCENARIOS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios"
IMPACT = SCENARIOS / "impact_tumbling_target.yaml"


def cli(*args):
    # the timeout only ends a run that hangs (an overlap made one crawl for minutes); nothing is timed
    return subprocess.run([sys.executable, "-m", "diagrams", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


# -- item 5: objects that overlap the robot or each other at t = 0 ---------------------------

def test_an_object_inside_the_robot_at_the_start_is_refused_with_the_body_and_depth():
    """The paper robot's base is a 1.2 m box about the origin (top face at z = 0.6 m); a 0.2 m
    box centred at z = 0.69 m, clear of link 1, is 1 cm inside it. That made a 612 N "impact" at
    t = 0; deeper, a run that never ended."""
    with pytest.raises(ScenarioError, match=r"^objects\[0\]\.xyz: 'target' overlaps robot body 'base' by 10 mm at "
                                            r"t = 0; move it out \(touching within 1e-06 m is allowed\)$"):
        _impact(xyz=[0.3, 0.0, 0.69])
    # touching the top face exactly is allowed, and so is 1 mm clear
    for z in (0.7, 0.701):
        _impact(xyz=[0.3, 0.0, z])


def _impact(**target):
    """The shipped impact scenario with its target's fields changed, checked as a file is."""
    from diagrams.config.validation import validate_scenario

    s = load_scenario(IMPACT)
    s = dataclasses.replace(s, objects=[dataclasses.replace(s.objects[0], **target)])
    validate_scenario(s)
    return s


def test_objects_overlapping_each_other_are_refused_but_two_fixed_ones_are_not():
    """Two free (or a free and a fixed) objects inside each other would be pushed apart at
    t = 0; two fixed ones are both welded to the world, whose pairs the plant filters."""
    far = "{name: a, xyz: [3, 0, 0]}, {name: b, xyz: [3.15, 0, 0]%s}"
    with pytest.raises(ScenarioError, match=r"objects\[0\]\.xyz: 'a' overlaps object 'b' \(objects\[1\]\) by 50 mm"):
        load_scenario(data=f"objects: [{far % ''}]")
    with pytest.raises(ScenarioError, match=r"objects\[0\]\.xyz: 'a' overlaps object 'b' \(objects\[1\]\) by 50 mm"):
        load_scenario(data=f"objects: [{far % ', fixed: true'}]")
    both_fixed = "objects: [{name: a, xyz: [3, 0, 0], fixed: true}, {name: b, xyz: [3.15, 0, 0], fixed: true}]"
    assert len(load_scenario(data=both_fixed).objects) == 2
    # the robot's own links overlap at their joints (link 4's base inside link 3's cylinder): not objects
    assert load_scenario(IMPACT).objects


@pytest.mark.slow
def test_cli_refuses_an_overlapping_object_with_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    done = cli("run", IMPACT, "--out", out, "--set", "objects[0].xyz=[0.3, 0.0, 0.69]")
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "error: objects[0].xyz: 'target' overlaps robot body 'base' by 10 mm at t = 0; move it out "
        "(touching within 1e-06 m is allowed)"]
    assert not out.exists()


# -- item 6: objects that cross a link within one integrator step ----------------------------

def test_an_object_fast_enough_to_cross_a_link_in_one_step_is_refused_with_the_numbers():
    """At 1e6 m/s the target passed through the arm with exit 0 and no impact. The rule: speed
    times the longest step (here the 5 ms sample period, below the 10 ms max_step_size) at most
    half the thinnest geometry it can hit (the paper robot's 0.1 m link-6 cylinder and link-7
    sphere, against the 0.2 m box): 10 m/s."""
    message = (r"^objects\[0\]\.velocity: 'target' moves at 1e\+06 m/s, 5e\+03 m per integrator step of 0\.005 s "
               r"\(the least of simulator\.max_step_size, the sample period and log_period\), more than 0\.5 of the "
               r"thinnest geometry it can hit \(0\.1 m, robot body 'link6'\), so the contact solver could miss the "
               r"contact; allowed: up to 10 m/s at this step, or a smaller simulator\.max_step_size$")
    with pytest.raises(ScenarioError, match=message):
        _impact(velocity=[0, 0, 0, -1e6, 0, 0])
    _impact(velocity=[0, 0, 0, -9.9, 0, 0])
    with pytest.raises(ScenarioError, match=r"moves at 10\.1 m/s"):
        _impact(velocity=[0, 0, 0, -10.1, 0, 0])
    # tumbling counts: 60 rad/s times the 0.2 m box's half diagonal (0.173 m) is 10.4 m/s at its corners
    with pytest.raises(ScenarioError, match=r"objects\[0\]\.velocity: 'target' moves at 10\.39 m/s"):
        _impact(velocity=[60, 0, 0, 0, 0, 0])


def test_a_smaller_step_allows_a_faster_object():
    from diagrams.config.validation import validate_scenario

    s = _impact(velocity=[0, 0, 0, -9.0, 0, 0])
    fast = dataclasses.replace(s.objects[0], velocity=[0, 0, 0, -90.0, 0, 0])
    with pytest.raises(ScenarioError, match=r"allowed: up to 10 m/s"):
        validate_scenario(dataclasses.replace(s, objects=[fast]))
    from pydrake.systems.analysis import SimulatorConfig

    from diagrams.config.data import to_data

    simulator = SimulatorConfig(**to_data(s.simulator) | {"max_step_size": 2e-4})
    validate_scenario(dataclasses.replace(s, objects=[fast], simulator=simulator))
    # a thin object is the thinnest geometry it can hit: a 2 cm slab at 3 m/s needs steps under 3.3 ms
    slab = dataclasses.replace(s.objects[0], size=[0.2, 0.2, 0.02], velocity=[0, 0, 0, -3.0, 0, 0])
    with pytest.raises(ScenarioError, match=r"thinnest geometry it can hit \(0\.02 m, its own smallest extent\)"):
        validate_scenario(dataclasses.replace(s, objects=[slab]))


# -- item 8: inertias and the joint tree of a model file -------------------------------------

LINK = ('<link name="{name}"><inertial><mass value="{mass}"/><inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" '
        'ixz="0" iyz="0"/></inertial><collision><geometry><box size="0.1 0.1 0.3"/></geometry></collision></link>')
JOINT = ('<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.3"/>'
         '<axis xyz="0 1 0"/><limit effort="10" lower="-3" upper="3" velocity="1"/></joint>')


def write_robot(tmp_path, links, joints, angles, name="robot") -> Path:
    """A URDF ``name.urdf`` of ``links`` (``(name, mass, inertia)``, or a name alone for a link
    without ``<inertial>``) and ``joints`` (``(name, type, parent, child)``), and its scenario
    file ``name.yaml``. A model that loaded is kept per process under its path
    (``per_process``): a changed model goes in a file of another name."""
    text = "".join(LINK.format(name=link[0], mass=link[1], i=link[2]) if isinstance(link, tuple)
                   else f'<link name="{link}"/>' for link in links)
    text += "".join(JOINT.format(name=n, kind=k, parent=p, child=c) for n, k, p, c in joints)
    (tmp_path / f"{name}.urdf").write_text(f'<robot name="tiny">{text}</robot>')
    (tmp_path / f"{name}.yaml").write_text(f"model: {name}.urdf\nduration: 0.05\nsample_rate: 0\n"
                                           f"initial_joint_positions_deg: {list(angles)}\n")
    return tmp_path / f"{name}.yaml"


BASE = ("base", 100.0, 10.0)


def test_a_negative_mass_or_an_impossible_inertia_is_refused_naming_the_link(tmp_path):
    """Drake's parser warns and goes on with 1 kg for a negative mass: the run was not the file's robot."""
    path = write_robot(tmp_path, [BASE, ("l1", -2.0, 0.1), ("l2", 1.0, 0.1)],
                       [("j1", "revolute", "base", "l1"), ("j2", "revolute", "l1", "l2")], [10, 10])
    with pytest.raises(ScenarioError, match=r"^model: link 'l1' has mass -2 kg; a mass must be a finite number >= 0"):
        load_scenario(path)
    (tmp_path / "robot.urdf").write_text((tmp_path / "robot.urdf").read_text().replace(
        '<mass value="-2.0"/><inertia ixx="0.1"', '<mass value="2.0"/><inertia ixx="1.0"'))
    with pytest.raises(ScenarioError, match=r"^model: link 'l1' has an inertia no rigid body can have: principal "
                                            r"moments 0\.1, 0\.1, 1 kg m\^2"):
        load_scenario(path)
    done = cli("inspect", path)
    assert done.returncode == 2 and "model: link 'l1' has an inertia no rigid body can have" in done.stderr


def test_a_massless_tip_on_a_joint_is_refused_and_massless_links_drake_can_move_are_not(tmp_path):
    """A massless terminal link on a revolute joint fails Drake's forward dynamics at the first
    step (exit 4, "an internal mass matrix ... is not positive-definite"). A massless link
    welded to a massive one, or between two joints while the body beyond it has inertia about
    the inner joint, is what Drake simulates fine."""
    path = write_robot(tmp_path, [BASE, ("l1", 2.0, 0.1), "tip"],
                       [("j1", "revolute", "base", "l1"), ("j2", "revolute", "l1", "tip")], [10, 10])
    with pytest.raises(ScenarioError, match=r"^model: joint 'j2' \(moving 'tip'\) has no mass or inertia to move "
                                            r"about its axis"):
        load_scenario(path)
    done = cli("run", path, "--out", tmp_path / "out")
    assert done.returncode == 2 and "model: joint 'j2' (moving 'tip')" in done.stderr
    assert not (tmp_path / "out").exists()
    load_scenario(write_robot(tmp_path, [BASE, ("l1", 2.0, 0.1), "tip"],
                              [("j1", "revolute", "base", "l1"), ("j2", "fixed", "l1", "tip")], [10], "welded"))
    load_scenario(write_robot(tmp_path, [BASE, "l1", ("l2", 1.0, 0.1)],
                              [("j1", "revolute", "base", "l1"), ("j2", "revolute", "l1", "l2")], [10, 10], "middle"))


@pytest.mark.slow
def test_a_joint_loop_is_refused_naming_the_joint(tmp_path):
    """Drake's plant fails at Finalize on a loop (exit 4, naming neither the file nor the joint)."""
    path = write_robot(tmp_path, [BASE, ("l1", 2.0, 0.1), ("l2", 1.0, 0.1)],
                       [("j1", "revolute", "base", "l1"), ("j2", "revolute", "l1", "l2"),
                        ("j3", "revolute", "base", "l2")], [10, 10, 10])
    with pytest.raises(ScenarioError, match=r"^model: joint 'j3' closes a kinematic loop: link 'l2' is already the "
                                            r"child of joint 'j2'"):
        load_scenario(path)
    path = write_robot(tmp_path, [BASE, ("l1", 2.0, 0.1), ("l2", 1.0, 0.1)],
                       [("j0", "revolute", "base", "l1"), ("j1", "revolute", "l1", "l2"),
                        ("j2", "revolute", "l2", "l1")], [10, 10, 10])
    with pytest.raises(ScenarioError, match=r"^model: joint 'j2' closes a kinematic loop"):
        load_scenario(path)
    path = write_robot(tmp_path, [BASE, ("l1", 2.0, 0.1), ("l2", 1.0, 0.1)],
                       [("j1", "revolute", "l1", "l2"), ("j2", "revolute", "l2", "l1")], [10, 10], "cycle")
    with pytest.raises(ScenarioError, match=r"^model: joints .* close a kinematic loop"):
        load_scenario(path)
    done = cli("inspect", path)
    assert done.returncode == 2 and "close a kinematic loop" in done.stderr


# -- item 9: package URIs that leave their package -------------------------------------------

def test_a_package_uri_that_leaves_its_package_is_refused(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "elsewhere").mkdir()
    write_robot(tmp_path / "elsewhere", [BASE, ("l1", 2.0, 0.1)], [("j1", "revolute", "base", "l1")], [10])
    (tmp_path / "pkg" / "robot.urdf").write_text((tmp_path / "elsewhere" / "robot.urdf").read_text())
    scenario = "model: {uri}\nrobot: {{package_paths: {{mypkg: pkg}}}}\ninitial_joint_positions_deg: [10]\n"
    (tmp_path / "inside.yaml").write_text(scenario.format(uri="package://mypkg/robot.urdf"))
    assert load_scenario(tmp_path / "inside.yaml").model == "package://mypkg/robot.urdf"
    for uri in ("package://mypkg/../elsewhere/robot.urdf", f"package://mypkg/{tmp_path}/elsewhere/robot.urdf"):
        (tmp_path / "s.yaml").write_text(scenario.format(uri=uri))
        with pytest.raises(ScenarioError, match=rf"^model: the scenario names {uri}, which leaves package 'mypkg' "
                                                rf"\(folder .*pkg\); a package:// URI must name a file inside"):
            load_scenario(tmp_path / "s.yaml")
    # a mesh of the model file that leaves its package
    (tmp_path / "outside.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    text = (tmp_path / "pkg" / "robot.urdf").read_text()
    (tmp_path / "pkg" / "robot.urdf").write_text(text.replace(
        '<box size="0.1 0.1 0.3"/>', '<mesh filename="package://mypkg/../outside.obj"/>'))
    done = cli("inspect", tmp_path / "inside.yaml")
    assert done.returncode == 2
    assert "model: link 'base' names package://mypkg/../outside.obj, which leaves package 'mypkg'" in done.stderr


# -- item 10: a collision mesh file that is not what its name says ---------------------------

def test_a_corrupt_stl_is_reported_as_the_file_not_as_a_missing_module(tmp_path):
    """Random bytes named .stl failed with "No module named 'charset_normalizer'" (trimesh
    guessing the text encoding of what is not an STL)."""
    pytest.importorskip("trimesh")
    path = write_robot(tmp_path, [BASE, ("l1", 2.0, 0.1)], [("j1", "revolute", "base", "l1")], [10])
    mesh = tmp_path / "bad.stl"
    mesh.write_bytes(np.random.default_rng(0).bytes(2000))
    text = (tmp_path / "robot.urdf").read_text()
    (tmp_path / "robot.urdf").write_text(text.replace('<box size="0.1 0.1 0.3"/>', '<mesh filename="bad.stl"/>', 1))
    message = rf"^model: collision mesh {mesh} \(link 'base'\) is not a valid STL: 2000 bytes that are neither a binary STL"
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)
    done = cli("run", path, "--out", tmp_path / "out")
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "is not a valid STL" in done.stderr and "charset" not in done.stderr
    mesh.write_text("these are words, not triangles\n")
    with pytest.raises(ScenarioError, match=r"is not a valid STL: text that does not start with 'solid'"):
        load_scenario(path)
    # a real one, binary or ASCII, loads
    import trimesh

    for encoding in ("stl", "stl_ascii"):
        data = trimesh.creation.box(extents=[0.1, 0.1, 0.3]).export(file_type=encoding)
        mesh.write_bytes(data.encode() if isinstance(data, str) else data)
        (tmp_path / f"{encoding}.urdf").write_text((tmp_path / "robot.urdf").read_text())
        (tmp_path / f"{encoding}.yaml").write_text(path.read_text().replace("robot.urdf", f"{encoding}.urdf"))
        assert load_scenario(tmp_path / f"{encoding}.yaml").model.endswith(f"{encoding}.urdf")


# -- item 11: long runs and large logs -------------------------------------------------------

def test_a_large_log_or_a_long_run_is_warned_about_before_it_starts():
    from diagrams.config.validation import run_warnings

    smoke = load_scenario(SCENARIOS / "smoke.yaml")
    assert run_warnings(smoke) == []
    fine = dataclasses.replace(smoke, log_period=1e-6)  # 1e6 samples of at least 100 channels: 1e8 numbers
    (line,) = run_warnings(fine)
    assert line.startswith("log_period: 1e-06 s over 1 s logs 1e+06 samples of at least 100 channels (1e+08 values, "
                           "0.8 GB in memory")
    assert "GB in memory" in line
    long = dataclasses.replace(smoke, duration=1e5, log_period=1.0, contacts=[])
    assert run_warnings(long) == ["duration: 100000 s takes about 2.78 h to 1.16 days of wall time (the shipped "
                                  "scenarios run at 1x to 10x real time); the progress bar says the rate of this one"]


def test_a_log_that_cannot_fit_in_memory_is_refused():
    """1e-12 s over 6 s is 6e12 samples: petabytes, on any machine."""
    with pytest.raises(ScenarioError, match=r"^log_period: 1e-12 s over duration 6 s logs 6e\+12 samples of at least "
                                            r"\d+ channels, .* GB, more than this machine's memory"):
        load_scenario(data="log_period: 1.0e-12\n")


@pytest.mark.slow
def test_the_cli_says_the_warnings_before_anything_else(tmp_path):
    not_a_directory = tmp_path / "file"
    not_a_directory.write_text("")
    done = cli("run", SCENARIOS / "smoke.yaml", "--out", not_a_directory, "--set", "log_period=1e-6")
    lines = done.stderr.strip().splitlines()
    assert lines[0].startswith("warning: log_period: 1e-06 s over 1 s logs 1e+06 samples"), done.stderr
    assert done.returncode == 2  # the --out error; nothing was simulated


class FakeBar:
    def __init__(self):
        self.n, self.postfixes, self.refreshes = 0.0, [], 0

    def set_postfix_str(self, text, refresh=True):
        self.postfixes.append(text)

    def update(self, dt):
        self.n += dt

    def refresh(self):
        self.refreshes += 1


class FakeContext:
    def __init__(self, t):
        self.t = t

    def get_time(self):
        return self.t


def test_the_progress_bar_moves_by_wall_time_when_the_run_crawls():
    """A 1e9 s run (or one stuck in tiny steps) advances less than 1 % in hours: the bar is
    redrawn at the latest every PROGRESS_REFRESH_S of wall time after its delay, with the
    simulated time and the rate."""
    from diagrams.build import PROGRESS_DELAY_S, PROGRESS_REFRESH_S, _progress_monitor

    now = [100.0]
    bar = FakeBar()
    monitor, _ = _progress_monitor(1e9, clock=lambda: now[0], bar=bar)
    schedule = [(1.0, 10.0), (PROGRESS_DELAY_S + 0.5, 20.0), (PROGRESS_DELAY_S + 1.0, 30.0),
                (PROGRESS_DELAY_S + 0.5 + PROGRESS_REFRESH_S, 40.0)]
    for wall, t in schedule:
        now[0] = 100.0 + wall
        monitor(FakeContext(t))
    assert bar.refreshes == 2 and bar.n == 40.0  # at 3.5 s and 5.5 s of wall time, not at 1 s or 4 s
    assert bar.postfixes == [f"{20.0 / 3.5:.3g}x real time", f"{40.0 / 5.5:.3g}x real time"]
    # every 1 % step still updates at once (tqdm draws those itself)
    monitor(FakeContext(2e7))
    assert bar.n == 2e7 and bar.refreshes == 2 and len(bar.postfixes) == 3


def test_an_inertia_off_by_rounding_is_mended_to_the_nearest_valid_with_a_note(tmp_path):
    """Vendor files print zeros as -2e-22 and moments 0.2 % over the sum of the other two (Romeo's
    shoulder, Tiago's antenna): the loader moves them to the nearest moments a rigid body can
    have, in the file's axes, says so, and the plant uses those; far from valid is still refused."""
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant

    path = write_robot(tmp_path, [BASE, ("l1", 2.0, 0.1), ("l2", 1.0, 0.1)],
                       [("j1", "revolute", "base", "l1"), ("j2", "revolute", "l1", "l2")], [10, 10])
    text = (tmp_path / "robot.urdf").read_text()
    # l1: principal moments 0.1, 0.1, 0.201 (0.5 % over) about axes turned 30 deg about z
    c, s_ = np.cos(np.radians(30)), np.sin(np.radians(30))
    R = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    I = R @ np.diag([0.201, 0.1, 0.1]) @ R.T
    inertia = (f'<inertia ixx="{I[0, 0]:.17g}" iyy="{I[1, 1]:.17g}" izz="{I[2, 2]:.17g}" ixy="{I[0, 1]:.17g}" '
               'ixz="0" iyz="0"/>')
    start = text.index('<mass value="2.0"/>') + len('<mass value="2.0"/>')
    end = text.index("/>", start) + 2
    (tmp_path / "robot.urdf").write_text(text[:start] + inertia + text[end:])
    s = load_scenario(path)
    plant, _, robot = shared_orbital_plant(robot_description(s))
    (note,) = [n for n in robot.notes if "inertia mended" in n]
    assert "link 'l1'" in note and "0.1, 0.1, 0.201 -> 0.1, 0.1, 0.2" in note
    body = plant.GetBodyByName("l1", robot.instance)
    moments = np.linalg.eigvalsh(body.default_rotational_inertia().CopyToFullMatrix3())
    np.testing.assert_allclose(moments, [0.1 + 0.001 / 3, 0.1 + 0.001 / 3, 0.201 - 0.001 / 3], rtol=1e-9)
    axis = np.linalg.eigh(body.default_rotational_inertia().CopyToFullMatrix3())[1][:, 2]
    assert abs(abs(axis @ R[:, 0]) - 1) < 1e-9  # the largest moment still about the file's axis
