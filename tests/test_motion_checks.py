"""The scenario's motion against its robot (``diagrams.config.motion_checks``).

Oracles: the model's own joint limits; the simulated robot itself (a held force's settled joint
deflection, the base's turn rate under a joint move with a free base, the plant's clamped
torques), against which the warnings' numbers are checked.
"""

import dataclasses
import logging
import re
from pathlib import Path

import numpy as np
import pytest

from diagrams import cli
from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ContactConfig, JointMotionConfig, ScenarioError

pytest.importorskip("trimesh")
logging.getLogger("drake").setLevel(logging.ERROR)

ARMS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "arms"


@pytest.fixture(scope="module")
def erd():
    from test_own_robot import erd_share

    erd_share()


def test_angles_outside_the_joint_limits_are_refused_naming_the_joint(tmp_path, capsys, erd):
    """The Panda's joint 4 lives in [-176, -4] deg (-3.999 in its URDF): an initial 0 deg, or a move that reaches past
    -4 deg, is refused at load (exit 2, nothing written)."""
    text = (ARMS / "panda_on_bus.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(re.sub(r"initial_joint_positions_deg: \[.*\]", "initial_joint_positions_deg: [0, 0, 0, 0, 0, 90, 0]",
                          text))
    with pytest.raises(ScenarioError, match=r"initial_joint_positions_deg\[3\]: joint 'panda_joint4' at 0 deg is "
                                            r"outside its limits \[-176, -3.999\] deg"):
        load_scenario(bad)
    out = tmp_path / "out"
    assert cli.main(["run", str(bad), "--out", str(out)]) == 2
    assert "panda_joint4" in capsys.readouterr().err and not out.exists()
    s = load_scenario(ARMS / "panda_on_bus.yaml")
    q4 = s.initial_joint_positions_deg[3]
    moving = tmp_path / "move.yaml"
    moving.write_text(text.replace("sample_rate: 0.0", "sample_rate: 200.0")
                      + f"joint_motions: [{{joint: 4, start: 0.1, displacement_deg: {-4.0 - q4 + 1.0}}}]\n")
    with pytest.raises(ScenarioError, match=r"joint_motions\[0\]\.displacement_deg: joint 'panda_joint4' would reach "
                                            r"-3 deg, outside"):
        load_scenario(moving)


def test_the_deflection_warning_is_the_deflection_the_run_settles_to(erd):
    """A push held on the UR5's forearm bends the arm against its 1.5 Hz joint PD: the static
    deflection (Kp^-1 of the contact's centroid-joints joint torques) is where the simulated joints
    settle for a push small enough to keep the arm near q0, with the base free as the prediction
    takes it (critically damped, settled 1.2 s after the push; the warning's "about": within 10 %
    as a vector, the base's slow turn under the push's moment makes the rest); ten times that push
    is warned about with the same prediction, ten times larger."""
    from diagrams.build import simulate
    from diagrams.config.motion_checks import contact_joint_torques, motion_warnings
    from diagrams.config.resolve import robot_description
    from diagrams.systems.controllers import joint_pd_gains
    from diagrams.systems.robot import shared_orbital_plant
    from observers import FreeFloatingDynamics

    base = load_scenario(ARMS / "ur5_on_bus.yaml")
    push = dataclasses.replace(base.contacts[0], force=[4.0, -3.0, 6.0], start=0.1, end=1.4)
    s = dataclasses.replace(base, contacts=[push], estimates=[], duration=1.4,
                            base_control=dataclasses.replace(base.base_control, mode="none"))
    plant, _, robot = shared_orbital_plant(robot_description(s))
    dynamics = FreeFloatingDynamics(plant, robot)
    q0 = np.radians(s.initial_joint_positions_deg)
    kp, _ = joint_pd_gains(dynamics, q0, s.joint_control.frequency_hz, s.joint_control.damping_ratio)
    predicted = np.linalg.solve(kp, contact_joint_torques(s, dynamics, q0)[0])
    assert motion_warnings(s) == []  # about 1.5 deg
    strong = dataclasses.replace(s, contacts=[dataclasses.replace(push, force=[40.0, -30.0, 60.0])])
    (line,) = motion_warnings(strong)
    k = int(np.argmax(np.abs(predicted)))
    assert f"contacts[0]: its force bends joint '{robot.joints[k].name()}' by about " \
           f"{np.degrees(10 * predicted[k]):.3g} deg" in line
    result = simulate(s)
    settled = result["robot_state"][-1, 7:7 + len(q0)] - q0
    assert np.linalg.norm(settled - predicted) < 0.1 * np.linalg.norm(predicted), (settled, predicted)


def test_a_light_base_under_a_moving_arm_is_warned_with_its_turn_rate(erd):
    """The Panda on a 5 kg bus, base control off: a shoulder move turns the base at the warned rate
    (zero angular momentum: -J_w qdot), as the simulated base does during the move's cruise
    (within 10 %: J_w changes along the move); on its 200 kg bus the same move is not warned about."""
    from diagrams.build import simulate
    from diagrams.config.motion_checks import motion_warnings

    heavy = load_scenario(ARMS / "panda_on_bus.yaml")
    move = JointMotionConfig(joint=1, start=0.1, displacement_deg=40.0, max_velocity_deg=30.0, acceleration_deg=200.0)
    free = dataclasses.replace(heavy.base_control, mode="none")
    heavy = dataclasses.replace(heavy, contacts=[], estimates=[], duration=1.2, sample_rate=200.0, joint_motions=[move],
                                base_control=free)
    assert motion_warnings(heavy) == []
    mount = dataclasses.replace(heavy.robot.mount, mass=5.0, inertia_diagonal=[0.1, 0.1, 0.1], size=[0.3, 0.3, 0.3],
                                xyz=[0.0, 0.0, 0.15])
    s = dataclasses.replace(heavy, robot=dataclasses.replace(heavy.robot, mount=mount))
    (line,) = [x for x in motion_warnings(s) if x.startswith("joint_motions[0]")]
    rate = float(re.search(r"turns the base at up to ([0-9.e+-]+) rad/s", line).group(1))
    result = simulate(s)
    n = 7
    w = np.linalg.norm(result["robot_state"][:, 7 + n:7 + n + 3], axis=1)  # the base's angular velocity (W)
    cruise = (result.t > 0.1 + 30.0 / 200.0 + 0.05) & (result.t < 0.1 + 40.0 / 30.0 - 0.05)
    assert cruise.any()
    assert np.median(w[cruise]) == pytest.approx(rate, rel=0.1)


@pytest.mark.slow
def test_a_contact_beyond_the_effort_limits_is_warned_and_the_run_clamps(erd):
    """The UR5's joints take 150 N m (shoulder, elbow) and 28 N m (wrist): a 600 N push at the
    wrist needs more to hold, which is warned about before the run; the run reports the clamp on
    the joint the warning names."""
    from diagrams.build import simulate
    from diagrams.config.motion_checks import motion_warnings
    from diagrams.views.outputs import effort_limit_metrics

    base = load_scenario(ARMS / "ur5_on_bus.yaml")
    push = dataclasses.replace(base.contacts[1], force=[0.0, 600.0, 0.0], start=0.1, end=0.5)
    s = dataclasses.replace(base, contacts=[push], estimates=[], duration=0.5)
    (line,) = [x for x in motion_warnings(s) if "effort limit" in x]
    joint = re.search(r"at joint '([^']+)'", line).group(1)
    clamps = effort_limit_metrics(simulate(s))
    assert clamps["clamped"] and joint in clamps["joints"], (line, clamps)
