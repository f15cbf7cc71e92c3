"""``orbital-contact inspect``: the robot and what a run can observe, checked against the blocks
that will run and against the kinematic structure."""

import dataclasses
import json
from pathlib import Path

import numpy as np

from diagrams.config.loading import load_scenario
from diagrams.config.scenario import EstimateConfig
from diagrams.views.inspect import inspect_scenario

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "diagrams" / "scenarios" / "smoke.yaml"


def _with_link1_estimates(s):
    extra = [EstimateConfig(name=f"{o.name}_link1", observer=o.name, residuals="decoupled", body="link1")
             for o in s.observers]
    return dataclasses.replace(s, estimates=s.estimates + extra)


def test_estimate_maps_match_what_the_estimators_report_at_the_start():
    """The condition inspect reports for each estimate is the one its WrenchEstimator outputs at
    t = 0, and ``valid`` follows its max_condition (base-joints decoupled on link 1 is rank 3)."""
    from diagrams.build import build_diagram, make_simulator

    s = _with_link1_estimates(load_scenario(SMOKE))
    report = {e["name"]: e for e in inspect_scenario(s)["estimates"]}
    built = build_diagram(s)
    simulator = make_simulator(built)
    simulator.Initialize()
    for name, estimator in built.estimators.items():
        logged = estimator.condition_number_port.Eval(estimator.GetMyContextFromRoot(simulator.get_context()))[0]
        assert (np.isinf(logged) and np.isinf(report[name]["condition"])) or \
            np.isclose(logged, report[name]["condition"], rtol=1e-12), name
    assert report["base_joints_link1"]["rank"] == 3 and not report["base_joints_link1"]["valid"]
    assert report["centroid_joints_link1"]["rank"] == 6 and report["centroid_joints_link1"]["valid"]


def test_isolation_ranks_follow_the_kinematic_structure():
    """Base-joints decoupled rows see a wrench on link 1 only through the base moment (3 rows) and
    joint 1's torque, which is the moment about joint 1's axis through the base: rank 3. The
    centroid-joints rows see it in every transformed torque: rank 6 on every body (the paper's
    point, Sect. 5). The joints come in the observers' order."""
    report = inspect_scenario(load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig5.yaml"))
    assert [j["name"] for j in report["joints"]] == [f"joint{k}" for k in range(1, 8)]
    assert report["base"] == "base" and report["end_effector"]["frame"] == "ee"
    both = inspect_scenario(load_scenario(SMOKE))  # both observer kinds
    rows = {row["body"]: row for row in both["isolation"]}
    assert rows["link1"]["base_joints"]["rank"] == 3
    assert all(row["centroid_joints"]["rank"] == 6 for row in both["isolation"])
    masses = {b["name"]: b["mass_kg"] for b in both["bodies"]}
    assert masses["base"] == 375.0  # Table 1


def test_cli_inspect_prints_and_writes_json(tmp_path, capsys):
    from diagrams import cli

    out = tmp_path / "inspect.json"
    assert cli.main(["inspect", str(SMOKE), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "joints in the observers' order (q): 1 joint1 (link1)" in printed
    assert json.loads(out.read_text())["model"] == "paper_robot"
    assert cli.main(["inspect", str(SMOKE), "--set", "model=no_such_robot"]) == 2
    assert "model" in capsys.readouterr().err
