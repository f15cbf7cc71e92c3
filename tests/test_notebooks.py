"""Every notebook runs top to bottom (short durations via ORBITAL_CONTACT_QUICK), and what it
prints holds the physics it shows."""

import re
from pathlib import Path

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

pytestmark = pytest.mark.slow  # each notebook executed top to bottom: deselect with -m 'not slow'

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
FORCE = np.linalg.norm([-10, 5, 8])  # N, the end-effector contact of the quickstart and the comparison


def _numbers(pattern: str, text: str) -> list:
    found = re.findall(pattern, text)
    assert found, f"the notebook did not print {pattern!r}"
    return [float(x) if not isinstance(x, tuple) else tuple(float(v) for v in x) for x in found]


def _quickstart(text):
    """Noiseless, true velocity: the estimate is within 1% once settled, and swapping the
    observer kind changes it by less than 1% of the force."""
    assert _numbers(r"force error after 5 time constants: ([\d.e-]+) N", text)[0] < 0.01 * FORCE
    assert _numbers(r"largest difference: ([\d.e-]+) N", text)[0] < 0.01 * FORCE


def _observer_comparison(text):
    """The centroid-joints decoupled estimate beats the base-joints one on every seed; the
    ratio grows with the velocity filter's jumps, and is near 1 when they are tiny."""
    assert _numbers(r"decoupled: ([\d.]+)\n", text)[0] > 1
    sweep = _numbers(r"scale\s+([\d.]+): p95 jump ([\d.]+) mm/s, decoupled ratio bj/cj ([\d.]+)", text)
    jumps, ratios = [j for _, j, _ in sweep], [r for _, _, r in sweep]
    assert jumps == sorted(jumps) and ratios == sorted(ratios) and ratios[-1] > 3 * ratios[0]
    assert ratios[0] < 1.1  # sub-mm/s jumps: the two estimates are alike
    seeds = re.search(r"decoupled RMS ratio base-joints / centroid-joints: \[([\d. ]+)\]", text)
    assert seeds and min(float(x) for x in seeds.group(1).split()) > 1


def _contact_isolation(text):
    """Fig. 5: detected, isolated on link 4 within 3 point sigmas; with more noise the answer
    becomes ambiguous and keeps link 4 among the candidates, never a confident other body. Two
    contacts in sequence: each isolated on its own body within 3 point sigmas, none extra."""
    assert re.search(r"isolated on link4 \(true link4\)", text)
    error, sigma = _numbers(r"point error ([\d.]+) cm \(its sigma ([\d.]+) cm\)", text)[0]
    assert error < 3 * sigma
    for status, listed in re.findall(r"noise x\s*\d+: (\w+)\s+margin\s+[\d.]+\s+(.*)", text):
        assert status in ("isolated", "ambiguous") and (status == "isolated" or "link4" in listed)
    rows = re.findall(r"^(\d+)\s+(\w+)\s+isolated\s+(\w+)\s+([\d.]+)\s+([\d.]+)\s+[\d.]+\s+[\d.]+\s+[\d.]+$", text, re.M)
    assert [(index, true, body) for index, true, body, _, _ in rows] == [("0", "link4", "link4"), ("1", "link7", "link7")]
    assert all(float(error) < 3 * float(sigma) for *_, error, sigma in rows)
    assert "isolation: 2 contacts reported, 2 true, 0 extra isolated" in text


def _sect7_experiments(text):
    """Sect. 7.1: all residuals within 3% RMS for both observers; 7.2: every impact detected
    during it or right after, no false alarm."""
    for observer, all_rms in re.findall(r"(\w+): force RMS error ([\d.]+) % with all residuals", text):
        assert float(all_rms) < 3.0, observer
    assert "false alarms: 0" in text
    for start, end, detected in _numbers(r"contact ([\d.]+)-([\d.]+) s, .*?detected at ([\d.]+) s", text):
        assert start <= detected <= end + 0.03


def _recorded_logs(text):
    """A recorded Fig. 5 run estimated from its log: bit for bit; with jitter, drops and a
    dropout the same detection and isolation, the force error within 10 %."""
    assert _numbers(r"round trip: \d+ signals, max difference ([\d.e-]+)", text)[0] == 0
    clean, messy = (re.search(rf"{kind} log: detected at ([\d.]+) s, (\w+) on (\w+)", text).groups()
                    for kind in ("clean", "messy"))
    assert clean[1:] == messy[1:] == ("isolated", "link4") and abs(float(clean[0]) - float(messy[0])) <= 0.01
    assert _numbers(r"force error messy / clean: ([\d.]+)", text)[0] <= 1.1


def _campaigns(text):
    """The second run of the same campaign into the same store runs nothing."""
    runs = re.findall(r"CampaignRun\(total=(\d+), skipped=(\d+), ran=(\d+)", text)
    assert len(runs) >= 2 and runs[1][0] == runs[1][1] and runs[1][2] == "0"


def _own_robot(text):
    """A Panda from its URDF on a bus: every estimate within 1 % 6/K after its force starts;
    the UR5's decoupled forearm estimate flagged rank 5 before the run, the others valid."""
    errors = _numbers(r"largest force error after 6/K ([\d.]+) %", text)
    assert len(errors) == 6 and max(errors) < 1.0
    assert "UR5 cj_forearm_decoupled: rank 5 of 6, NOT VALID" in text
    assert len(re.findall(r"UR5 \w+: rank 6 of 6, valid", text)) == 5


def _real_contacts(text):
    """The solver's impact: detected within 30 ms, no false alarm, isolated on link 4 within
    2 cm; the centroid-joints moment rows pass the angular impulse within 2 %. The bounce: two
    contacts listed, on link 4 and on the wrist."""
    assert int(_numbers(r"detected after (\d+) ms", text)[0]) <= 30
    assert "false alarms: 0" in text
    assert re.search(r"isolation: isolated on link4 \(solver: link4\)", text)
    assert _numbers(r"point error ([\d.]+) cm", text)[0] < 2.0
    ratio = _numbers(r"centroid_joints: force-row impulse ratio [\d.]+, moment-row angular impulse ratio ([\d.]+)", text)
    assert abs(ratio[0] - 1) < 0.02
    # The bounce: two impacts 0.1 s apart, two contacts of the list, each on its own body.
    assert re.search(r"isolator's contact 0 from 2\.5\d* s to [\d.]+ s: isolated on link4", text)
    assert re.search(r"isolator's contact 1 from 2\.6\d* s to [\d.]+ s: isolated on link7", text)


CHECKS = {"recorded_logs": _recorded_logs, "quickstart": _quickstart, "own_robot": _own_robot, "real_contacts": _real_contacts, "observer_comparison": _observer_comparison,
          "contact_isolation": _contact_isolation, "sect7_experiments": _sect7_experiments,
          "campaigns": _campaigns}


def test_every_notebook_has_its_check():
    assert sorted(p.stem for p in NOTEBOOKS) == sorted(CHECKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_and_shows_its_physics(path, monkeypatch):
    monkeypatch.setenv("ORBITAL_CONTACT_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"{path.name}: commit notebooks with outputs cleared"
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
    text = "".join(output.get("text", "") for cell in nb.cells if cell.cell_type == "code"
                   for output in cell.outputs if output.get("output_type") == "stream")
    CHECKS[path.stem](text)
