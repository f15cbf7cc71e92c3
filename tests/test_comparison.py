"""The paper's observer comparison (Sect. 6.3, Figs. 3-4)."""

import dataclasses

import numpy as np
import pytest

from diagrams.build import simulate
from diagrams.views.outputs import compute_metrics, contact_windows, estimate_time_constant
from diagrams.config.loading import load_scenario

pytestmark = pytest.mark.slow  # the comparison scenario over several seeds: deselect with -m 'not slow'

COMPARISON = "diagrams/scenarios/paper_fig3_fig4.yaml"


@pytest.mark.parametrize("seed", range(5))
def test_centroid_decoupled_beats_base_joints_decoupled(seed):
    """The centroid-joints decoupled estimate is well ahead (more than 1.5 times more accurate),
    and, the filters having converged before the run, no start-up transient: the
    all-residual estimates' largest force error outside contact is at most 3 times their
    largest during the settled contact (a cold filter's first camera updates made it 5 times
    and more)."""
    s = dataclasses.replace(load_scenario(COMPARISON), random_seed=seed)
    r = simulate(s)
    m = compute_metrics(r)["estimates"]
    bj, cj = m["bj_decoupled"], m["cj_decoupled"]
    # The README's "2.5 times more accurate" (seeds 0-9: 1.75 to 3.87 with the paper's filter).
    assert bj["force_rms_norm"] > 1.5 * cj["force_rms_norm"], (seed, cj["force_rms_norm"], bj["force_rms_norm"])
    assert cj["peak_force_outside_contact"] < bj["peak_force_outside_contact"]
    for name in ("bj_all", "cj_all"):
        settled, outside = contact_windows(r, estimate_time_constant(r, name))
        error = np.linalg.norm((r[name] - r["true_wrench"])[:, :3], axis=1)
        assert error[outside].max() <= 3 * error[settled].max(), (name, error[outside].max(), error[settled].max())


def test_with_true_velocity_and_ideal_sensors_all_four_estimates_agree():
    s = load_scenario(data=open(COMPARISON).read().replace("sensors: paper", "sensors: ideal")
                      .replace("base_velocity: kalman", "base_velocity: truth").replace("attitude: mekf", "attitude: truth"))
    r = simulate(s)
    settled = (r.t >= 2.5 + 5 / 30) & (r.t < 3.5)
    force = np.linalg.norm([-10, 5, 8])
    estimates = [r[e.name][settled, :3] for e in s.estimates]
    for a in estimates:
        for b in estimates:
            assert np.linalg.norm(a - b, axis=1).max() <= 0.01 * force
        assert np.linalg.norm(a - [-10, 5, 8], axis=1).max() <= 0.01 * force
