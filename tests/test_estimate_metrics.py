"""Estimate errors per contact: a run with contacts on two bodies reports each contact's own error.

Oracle: the prescribed constant forces (noiseless residuals converge to them, eqs. 6 and 21),
against which each contact's settled window is scored independently here.
"""

import logging
from pathlib import Path

import numpy as np
import pytest

from diagrams.config.loading import load_scenario

pytest.importorskip("trimesh")
logging.getLogger("drake").setLevel(logging.ERROR)

UR5 = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "arms" / "ur5_on_bus.yaml"


def test_each_contact_gets_its_own_force_error_and_the_line_names_it():
    """The UR5 run pushes the forearm, then the wrist. The wrist estimate (a wrench at the wrist
    point from all rows) is within 1 % at its own contact, and its error there is the RMS over
    that contact's settled window against the prescribed force; at the forearm contact it is
    not meant to be right, and the pooled number mixes both."""
    from diagrams.build import simulate
    from diagrams.views.outputs import SETTLING_TIME_CONSTANTS, compute_metrics, estimate_time_constant
    from diagrams.views.summary import estimate_line
    from test_own_robot import erd_share

    erd_share()
    result = simulate(load_scenario(UR5))
    metrics = compute_metrics(result)["estimates"]
    wrist = metrics["cj_wrist_all"]
    own, other = sorted(wrist["per_contact"], key=lambda e: not e["own"])
    assert own["body"] == "wrist_3_link" and own["own"] and other["body"] == "forearm_link" and not other["own"]
    contact = result.scenario.contacts[1]
    tau = estimate_time_constant(result, "cj_wrist_all")
    window = (result.t >= contact.start + SETTLING_TIME_CONSTANTS * tau) & (result.t < contact.end)
    error = result["cj_wrist_all"][window, :3] - np.asarray(contact.force)
    rms = np.sqrt(np.mean(np.sum(error ** 2, axis=1)))
    assert own["samples"] == window.sum()
    assert own["force_rms_norm"] == pytest.approx(rms, rel=1e-3)  # the truth drifts only with the base's attitude
    assert own["force_rms_relative"] < 0.01
    assert other["force_rms_relative"] > 0.02  # a wrench at the wrist cannot explain a forearm push
    assert own["force_rms_norm"] < wrist["force_rms_norm"] < other["force_rms_norm"]
    line = estimate_line("cj_wrist_all", wrist)
    assert line.index("its contact on wrist_3_link [1, 1.6) s") < line.index("forearm_link [0.2, 0.8) s")
    assert f"{own['force_rms_norm']:.4f} N ({100 * own['force_rms_relative']:.2f} %)" in line
    # The rank-deficient estimate says so on its line.
    assert "NOT VALID" in estimate_line("cj_forearm_decoupled", metrics["cj_forearm_decoupled"])
