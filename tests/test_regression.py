"""The comparison scenario's outputs against stored reference outputs.

``data/paper_fig3_fig4_reference.npz`` holds the residuals and the four
estimates of ``paper_fig3_fig4.yaml`` (every 4th sample). Speed-ups must not
change the numbers beyond round-off: every signal agrees to 1e-12 of its own
largest magnitude. It is run with today's ``cold`` start of the
bias-estimating velocity filter and of the MEKF (the scenario itself starts
them converged, with the paper's velocity filter).

History. The first reference was computed before the performance work
(AutoDiff mass-matrix derivatives, commit ede6d40), and every change since
matched it to 1e-12 until the contact forces became event-switched (issue
17, third round): the integrator no longer steps across a window's edge, so
the numbers moved by up to 1.6e-6 of a signal's peak (the decoupled
centroid estimate; 5e-8 to 2.4e-7 for the others). That was the old
scheme's error: against the same run at integrator accuracy 1e-10 (where
both schemes agree to 2.5e-10), the old default run was off by up to 2.5e-6
and the new one is off by at most 8.3e-9 (``benchmarks/RESULTS.md``). This
reference is the new scheme's.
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
