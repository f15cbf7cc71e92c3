"""``orbital-contact isolation-study SCENARIO``: the study's fair draws on a user's robot.

Oracles: the scenario file itself (its bodies with collision geometry, its joint angles, its
contacts' timing and force magnitude bound what the draws may be), the robot's geometry (every
drawn point is exposed and the force pushes into the surface), and the isolation of a drawn case
on that robot (the answer is on the true body when the case is identifiable).
"""

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from diagrams import cli
from diagrams.config.loading import load_scenario

pytestmark = pytest.mark.slow  # isolation studies on the real arms: deselect with -m 'not slow'

pytest.importorskip("trimesh")
logging.getLogger("drake").setLevel(logging.ERROR)

ARMS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "arms"
BORINOT = ARMS / "borinot_flying_arm_2.yaml"


@pytest.fixture(scope="module")
def borinot():
    from test_own_robot import erd_share

    erd_share()
    return load_scenario(BORINOT)


def test_the_study_draws_on_the_scenarios_robot_about_its_set_up(borinot):
    """Every case is the scenario with its contact replaced: a body of this robot that has a
    surface, an exposed point on it at the case's joint angles, a pushing force from half to twice
    the scenario's magnitude, the scenario's timing; the joint angles scatter about its own."""
    from diagrams.campaigns.isolation_study import study_campaign
    from diagrams.campaigns.surface_contacts import study_locator
    from diagrams.config.loading import scenario_from_data
    from diagrams.config.resolve import robot_description

    loaded = study_campaign(12, 7, scenario=BORINOT)
    locator = study_locator(robot_description(borinot))
    magnitude = np.linalg.norm(borinot.contacts[0].force)
    bodies = set()
    angles = []
    for case in loaded.cases:
        s = scenario_from_data(json.loads(case.scenario_json))
        assert s.model == borinot.model and s.isolator == borinot.isolator and s.sample_rate == borinot.sample_rate
        (c,) = s.contacts
        assert (c.start, c.end) == (borinot.contacts[0].start, borinot.contacts[0].end)
        assert 0.5 * magnitude - 1e-12 <= np.linalg.norm(c.force) <= 2.0 * magnitude + 1e-12
        i = locator.body_names.index(c.body)
        q = np.radians(s.initial_joint_positions_deg)
        assert locator.exposed(i, np.asarray(c.point), q)[0]
        point, normal, _ = locator._project(i, np.asarray(c.point)[None])
        R = locator.dynamics.body_pose_in_base(q, locator.bodies[i]).rotation().matrix()
        assert (R.T @ np.asarray(c.force)) @ normal[0] < 0  # pushes into the surface (base at identity: W = B)
        bodies.add(c.body)
        angles.append(s.initial_joint_positions_deg)
    assert bodies <= set(locator.body_names) and len(bodies) >= 2
    assert np.allclose(np.mean(angles, axis=0), borinot.initial_joint_positions_deg, atol=5.0)
    # The same seed gives the same cases.
    assert [c.scenario_json for c in study_campaign(12, 7, scenario=BORINOT).cases] == \
        [c.scenario_json for c in loaded.cases]


def test_a_drawn_case_runs_and_is_scored_on_that_robot(borinot):
    """One case of the study simulated: its row names a body of the robot, and an identifiable
    contact is never isolated on another body."""
    from diagrams.campaigns.isolation_study import study_campaign
    from diagrams.campaigns.report import isolation_rows
    from diagrams.campaigns.runner import run_case

    case = study_campaign(1, 11, scenario=BORINOT).cases[0]
    result = run_case(case.payload())
    assert result["status"] == "ok", result.get("error")
    (row,) = isolation_rows([{"case_index": 0, "seed": case.seed, "status": "ok", "metrics": result["metrics"]}])
    assert row["true_body"] in ("borinot__base_link", "flying_arm_2__link1", "flying_arm_2__link2")
    if row["identifiable"]:
        assert row["status"] != "isolated" or row["body"] == row["true_body"], row


@pytest.mark.parametrize("change, args, message", [
    (("isolator: {}\n", ""), (), r"SCENARIO: .* has no isolator"),
    (None, ("--contacts", "2"), r"SCENARIO: .* has 1 contacts; --contacts 2"),
    (None, ("--arrival", "simultaneous"), r"--arrival: with SCENARIO"),
])
def test_a_scenario_the_study_cannot_use_is_refused_before_anything_is_written(tmp_path, capsys, borinot, change,
                                                                               args, message):
    import re

    path = tmp_path / "s.yaml"
    text = BORINOT.read_text()
    path.write_text(text.replace(*change) if change else text)
    out = tmp_path / "out"
    assert cli.main(["isolation-study", str(path), "--cases", "2", "--out", str(out), *args]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not out.exists()
