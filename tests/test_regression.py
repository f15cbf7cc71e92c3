"""The comparison scenario's outputs against stored reference outputs.

``data/paper_fig3_fig4_reference.npz`` holds the residuals and the four
estimates of ``paper_fig3_fig4.yaml`` (every 4th sample). Speed-ups must not
change the numbers beyond round-off: every signal agrees to 1e-12 of its own
largest magnitude. It is run with the ``cold`` start of the
bias-estimating velocity filter and of the MEKF (the scenario itself starts
them converged, with the paper's velocity filter).

The reference is computed with the contact forces switched by events at their
windows' edges, so no integrator step straddles an edge; it is the accurate
one (against the same run at integrator accuracy 1e-10 it is off by at most
8.3e-9 of a signal's peak). A change of the numbers beyond 1e-12 is a change
of behaviour, to be explained, never a tolerance to widen.
"""

import dataclasses

from pathlib import Path

import numpy as np

from diagrams.build import simulate
from diagrams.config.loading import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_comparison_outputs_match_the_stored_reference():
    reference = np.load(ROOT / "tests" / "data" / "paper_fig3_fig4_reference.npz")
    s = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    s = dataclasses.replace(
        s, kalman_filter=dataclasses.replace(s.kalman_filter, model="bias_estimating", initialization="cold"),
        attitude_filter=dataclasses.replace(s.attitude_filter, initialization="cold"))
    r = simulate(s)
    np.testing.assert_array_equal(r.t[::4], reference["t"])
    for name in reference.files:
        if name == "t":
            continue
        expected = reference[name]
        np.testing.assert_allclose(r[name][::4], expected, rtol=0, atol=1e-12 * np.abs(expected).max(),
                                   err_msg=name)
