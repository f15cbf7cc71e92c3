"""Arms of fewer than 3 joints: too few decoupled rows for a contact, and maps wider than tall.

A contact has 5 unknowns (a force and a point on a surface), so a fit needs at least 6
residual rows to test itself; the 3 + n decoupled rows of a 2-joint arm are 5. The isolator
then fits all 6 + n rows, the paper's Sect. 5.2 method is refused at load, and an estimate of
more unknowns than its rows is never valid. Oracles: noiseless residuals of pushes at exposed
points (their line of action is what the data fix, so the answer must be the pushed point when
the line enters the surface there first), and the singular values of a wide matrix.
"""

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ScenarioError

pytest.importorskip("trimesh")
logging.getLogger("drake").setLevel(logging.ERROR)  # the URDF uses tags Drake ignores

ARMS = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "arms"
SCENARIO = ARMS / "borinot_flying_arm_2.yaml"
TINY = 1e-4  # N, N m: a noise level at which only geometry can make two bodies fit alike


@pytest.fixture(scope="module")
def borinot():
    from test_own_robot import erd_share

    erd_share()
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def locator(borinot):
    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import shared_orbital_plant
    from observers.contacts.isolation import ContactLocator

    plant, scene_graph, robot = shared_orbital_plant(robot_description(borinot))
    return ContactLocator(plant, scene_graph, robot, "centroid_joints")


@pytest.mark.slow
def test_a_two_joint_arm_fits_all_rows_and_isolates_noiseless_pushes(borinot, locator):
    """Pushes at exposed points of every body whose line of action enters the surface there
    first: each is isolated on its body at the pushed point, or ambiguous with its body
    listed; never a confident wrong body. The decoupled rows are refused for the fit."""
    from test_isolation import first_entry_pushes

    assert locator.dynamics.n == 2 and locator.rows_count("decoupled") == 5
    assert locator.fit_rows() == "all" and locator.max_known_contacts("all") == 0
    q = np.radians(borinot.initial_joint_positions_deg)
    with pytest.raises(ValueError, match="do not overdetermine"):
        locator.isolate(np.zeros(8), q, rows="decoupled")
    covariance = TINY ** 2 * np.eye(locator.rows_count("all"))
    rng = np.random.default_rng(30)
    isolated = cases = 0
    for i in range(len(locator.bodies)):
        tested = 0
        for point, residuals, _ in first_entry_pushes(locator, q, i, rng, 8):
            answer = locator.isolate(residuals, q, covariance, rows="all")
            tested += 1
            if answer.status == "isolated":
                assert answer.body == i, (answer.body_name, locator.body_names[i])
                assert np.linalg.norm(answer.point_in_body - point) < 1e-6, (locator.body_names[i], point)
                isolated += 1
            else:
                assert answer.status == "ambiguous", answer.status
                assert i in [c.body for c in answer.ambiguous]
        assert tested >= 3, locator.body_names[i]  # link 1 is small and mostly covered by its neighbours
        cases += tested
    assert isolated >= 0.8 * cases, (isolated, cases)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["surface_fit", "all_residuals"])
def test_a_two_joint_arm_run_isolates_its_push(borinot, method):
    """The whole run on the shipped 2-joint scenario, with either method that works there:
    the push on the second link is isolated on it at its point, and the metrics are written
    (the noiseless margin uses the same rows as the isolator)."""
    from diagrams.build import simulate
    from diagrams.views.outputs import isolation_metrics

    scenario = dataclasses.replace(borinot, isolator=dataclasses.replace(borinot.isolator, method=method))
    result = simulate(scenario)
    (entry,) = isolation_metrics(result)["contacts"]
    assert entry["status"] == "isolated" and entry["body"] == "flying_arm_2__link2", entry
    assert entry["point_error_m"] < 2e-3, entry
    assert entry["identifiable"]


def test_the_sect_5_2_method_and_underdetermined_estimates_are_refused_at_load(tmp_path, borinot):
    """3 + 2 decoupled rows cannot overdetermine a contact (Sect. 5.2's lines) nor determine a
    6-component wrench: both refused at load, naming the key; inspect says what works."""
    from diagrams.views.inspect import format_report, inspect_scenario

    text = SCENARIO.read_text()
    path = tmp_path / "short.yaml"
    path.write_text(text.replace("isolator: {}", "isolator: {method: decoupled}"))
    with pytest.raises(ScenarioError, match=r"isolator\.method: 'decoupled' .* this robot has 2"):
        load_scenario(path)
    path.write_text(text.replace("residuals: decoupled, force_only: true", "residuals: decoupled"))
    with pytest.raises(ScenarioError, match=r"estimates\[1\]\.residuals: the 5 decoupled rows .* 6 unknowns"):
        load_scenario(path)
    report = inspect_scenario(borinot)
    assert report["isolation_rows"] == "all" and "decoupled" not in report["isolation_methods"]
    assert "surface_fit, all_residuals on the 8 all rows" in format_report(report)


def test_a_map_wider_than_tall_is_never_valid():
    """5 rows for 6 unknowns: one direction is unobserved however well the rest is conditioned.
    Both solvers and inspect's rank report an infinite condition (valid 0), a square full-rank
    map a finite one."""
    import observers.kernels as kernels
    from observers.momentum.wrench_estimator import pseudo_inverse_numpy, rank_and_condition

    rng = np.random.default_rng(3)
    wide, square = rng.normal(size=(5, 6)), rng.normal(size=(6, 6))
    assert rank_and_condition(wide, 1e3) == (5, np.inf)
    assert pseudo_inverse_numpy(wide, 1e-12)[1] == np.inf
    assert kernels.pseudo_inverse(np.vstack([np.zeros((3, 6)), wide]), 3, 6, 1e-12)[1] == np.inf
    for condition in (rank_and_condition(square, 1e3)[1], pseudo_inverse_numpy(square, 1e-12)[1],
                      kernels.pseudo_inverse(square, 0, 6, 1e-12)[1]):
        assert np.isfinite(condition)
    # The minimum-norm solution itself is still the pseudo-inverse's.
    np.testing.assert_allclose(pseudo_inverse_numpy(wide, 1e-12)[0], np.linalg.pinv(wide), atol=1e-12)
