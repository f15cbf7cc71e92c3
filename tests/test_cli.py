"""``orbital-contact run``: outputs on success, exit 2 and nothing written on a bad scenario."""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "diagrams" / "scenarios" / "smoke.yaml"
TWO_CONTACTS = ROOT / "diagrams" / "scenarios" / "two_sustained_contacts.yaml"


def run_cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "diagrams", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "smoke"
    proc = run_cli("run", str(SMOKE), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_run_writes_timeseries_metrics_and_plot(smoke_run):
    out, proc = smoke_run
    assert sorted(p.name for p in out.iterdir()) == [".orbital-contact-run.json", "forces.png", "metrics.json",
                                                     "timeseries.csv"]
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    expected = (["t"] + [f"true_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]
                + [f"bj_all_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]
                + [f"cj_decoupled_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]
                + [f"base_joints_r{i}" for i in range(13)] + [f"centroid_joints_r{i}" for i in range(13)])
    assert header == expected
    data = np.array(rows[1:], float)
    assert np.all(np.isfinite(data))
    t = data[:, 0]
    np.testing.assert_allclose(t[-1], 1.0)
    in_contact = (t >= 0.3) & (t < 0.7)
    np.testing.assert_array_equal(data[in_contact, 1:4], np.tile([-10, 5, 8], (in_contact.sum(), 1)))
    assert np.all(data[~in_contact, 1:7] == 0)

    metrics = json.loads((out / "metrics.json").read_text())
    for name in ("bj_all", "cj_decoupled"):
        m = metrics["estimates"][name]
        assert set(m["rms"]) == {"fx", "fy", "fz", "mx", "my", "mz"}
        # Noiseless, true velocity: the estimate is exact once settled.
        assert m["force_rms_norm"] < 0.01 * np.linalg.norm([-10, 5, 8])
        assert max(m["max_abs"][c] for c in ("fx", "fy", "fz")) < 0.1
        assert m["peak_force_outside_contact"] < 0.1
    assert (out / "forces.png").stat().st_size > 10_000
    assert "force error RMS" in proc.stdout



@pytest.mark.slow
def test_run_prints_one_isolation_line_per_true_contact_and_the_count(tmp_path):
    """Two pushes in sequence (paper noise, seed 0): one line per true contact with its index and
    true body, the body isolated, the point error and sigma, that contact's own force error (its
    entry of the metrics, not a pooled number; for the first, also that of its force fitted on its
    own window, before the second began) and when the isolator's list took it up; the
    second contact's detection line says the flag was already up; then the count."""
    out = tmp_path / "two"
    proc = run_cli("run", str(TWO_CONTACTS), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    entries = json.loads((out / "metrics.json").read_text())["isolation"]["contacts"]
    lines = re.findall(r"^  contact (\d+) on (\w+): isolated on (\w+), margin (?:>= )?[\d.]+ sigma, point error "
                       r"([\d.]+) cm \(sigma ([\d.]+) cm\), force error ([\d.]+) N \(([\d.]+)%\)"
                       r"(?: \(on its own window ([\d.]+) N, ([\d.]+)%\))?, detected at ([\d.]+) s$", proc.stdout, re.M)
    assert [line[:3] for line in lines] == [("0", "link4", "link4"), ("1", "link7", "link7")], proc.stdout
    for (_, _, _, point, sigma, force, relative, own, own_relative, detected), entry in zip(lines, entries):
        assert float(point) == pytest.approx(100 * entry["point_error_m"], abs=0.051)
        assert float(sigma) == pytest.approx(100 * entry["point_sigma_m"], abs=0.051)
        assert float(force) == pytest.approx(entry["force_error_N"], abs=0.0051)
        assert float(relative) == pytest.approx(100 * entry["force_error_relative"], abs=0.051)
        assert float(detected) == pytest.approx(entry["detected_s"], abs=5.1e-4)
        # the first contact's force from its own window, before the second: shown where it differs
        if own:
            assert float(own) == pytest.approx(entry["own_force_error_N"], abs=0.0051)
            assert float(own_relative) == pytest.approx(100 * entry["own_force_error_relative"], abs=0.051)
    assert lines[0][7] and not lines[1][7]  # the newest's own window is the joint fit's
    assert lines[0][5] != lines[1][5]  # each contact's own force error
    assert "  contact at 3.5 s: flag already up (an earlier contact)\n" in proc.stdout
    assert "  isolation: 2 contacts reported, 2 true, 0 extra isolated\n" in proc.stdout

BAD_CASES = {
    "unknown key": ("duration: 1.0\nfoo: 1\n", "foo: unknown field"),
    "wrong type": ("duration: fast\n", "duration: expected a number"),
    "unknown body": ("contacts: [{body: link8, force: [1, 0, 0], start: 0.1, end: 0.2}]\n", "contacts[0].body: unknown body 'link8'"),
    "unknown observer": ("observers: [{name: a}]\nestimates: [{name: e, observer: b}]\n", "estimates[0].observer: unknown observer 'b'"),
    "negative gain": ("observers: [{name: a, gains: {moment: -3}}]\n", "observers[0].gains.moment: must be a positive"),
    "contact outside the run": ("duration: 1.0\ncontacts: [{body: link7, force: [1, 0, 0], start: 0.5, end: 1.5}]\n",
                                "contacts[0].end: 1.5 s is after the end of the run"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_scenario_exits_2_and_writes_nothing(tmp_path, case):
    text, message = BAD_CASES[case]
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(text)
    out = tmp_path / "out"
    proc = run_cli("run", str(scenario), "--out", str(out))
    assert proc.returncode == 2
    assert message in proc.stderr
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


@pytest.mark.slow
def test_run_refuses_a_foreign_directory_and_clears_its_own_stale_files(tmp_path, smoke_run):
    import shutil

    from diagrams import cli

    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("mine")
    proc = run_cli("run", str(SMOKE), "--out", str(foreign))
    assert proc.returncode == 2 and ("is not empty and holds files that are not from a run (thesis.tex); "
                                     "choose an empty or new directory") in proc.stderr
    assert sorted(p.name for p in foreign.iterdir()) == ["thesis.tex"]
    previous = tmp_path / "previous"
    shutil.copytree(smoke_run[0], previous)
    (previous / "replay.html").write_text("an old replay")  # from an earlier run with --html
    assert cli.main(["run", str(SMOKE), "--out", str(previous), "--quiet"]) == 0
    assert sorted(p.name for p in previous.iterdir()) == [".orbital-contact-run.json", "forces.png", "metrics.json",
                                                          "timeseries.csv"]


def test_a_failure_while_running_is_one_line_and_exit_4(tmp_path, monkeypatch, capsys):
    import diagrams.build
    from diagrams import cli

    def broken(*args, **kwargs):
        raise RuntimeError("the integrator gave up at t = 0.2 s")

    monkeypatch.setattr(diagrams.build, "simulate", broken)
    assert cli.main(["run", str(SMOKE), "--out", str(tmp_path / "out")]) == 4
    err = capsys.readouterr().err
    assert err == ("error: run failed: RuntimeError: the integrator gave up at t = 0.2 s "
                   "(--debug for the traceback)\n")
    assert not (tmp_path / "out").exists()
    with pytest.raises(RuntimeError, match="gave up"):
        cli.main(["--debug", "run", str(SMOKE), "--out", str(tmp_path / "out")])


def test_set_overrides_a_field_checked_like_the_file(tmp_path, capsys):
    from diagrams import cli
    from diagrams.config.loading import load_scenario
    from diagrams.config.paths import apply_overrides
    from pydrake.common.yaml import yaml_load_data

    raw = yaml_load_data(SMOKE.read_text())
    s = apply_overrides(raw, ["random_seed=3", "observers[1].gains.joints=50", "contacts[0].force=[1, 2, 3]",
                              "sensors=paper"])
    expected = load_scenario(data=SMOKE.read_text().replace("random_seed: 0", "random_seed: 3")
                             .replace("force: [-10, 5, 8]", "force: [1, 2, 3]") + "sensors: paper\n")
    expected.observers[1].gains.joints = 50
    assert s == expected
    assert raw == yaml_load_data(SMOKE.read_text())  # the file's data is left as it was
    for override, message in [
            ("observers[1].gains.joint=50", "--set observers[1].gains.joint=50: unknown field 'joint' in observers[1].gains"),
            ("observers[5].gains.joints=50", "--set observers[5].gains.joints=50: index [5] is out of range"),
            ("random_seed", "--set random_seed: expected PATH=VALUE"),
            ("observers[1].gains.joints=-1", "observers[1].gains.joints: must be a positive")]:
        assert cli.main(["run", str(SMOKE), "--out", str(tmp_path / "out"), "--set", override]) == 2
        assert message in capsys.readouterr().err, override
    assert not (tmp_path / "out").exists()


def test_scenario_text_merges_over_the_file_then_set_applies(tmp_path, capsys):
    """``--scenario-text`` as Drake's hardware_sim: mappings merge key by key, lists replace; it is
    checked like the file, and ``--set`` applies after it."""
    from diagrams import cli
    from diagrams.config.loading import load_scenario

    text = ("{sensors: paper, sensor_parameters: {camera: {sigma: 0.02}}, "
            "observers: [{name: cj, kind: centroid_joints}], estimates: []}")
    s = cli._load(SMOKE, ["random_seed=4"], text)
    expected = load_scenario(data=SMOKE.read_text().replace("random_seed: 0", "random_seed: 4")
                             + "sensors: paper\nsensor_parameters: {camera: {sigma: 0.02}}\n"
                               "observers: [{name: cj, kind: centroid_joints}]\nestimates: []\n")
    assert s == expected
    assert s.sensor_parameters.star_tracker.sigma == 1.04e-4  # merged: the preset's other fields stay
    assert [o.name for o in s.observers] == ["cj"]  # a list replaces the file's
    for snippet, message in [
            ("{observers: [{name: cj, kind: cj}]}", "observers[0].kind: must be one of"),
            ("{duration: 1.0, bogus: 2}", "bogus: unknown field; allowed fields: model, robot, duration"),
            ("[1, 2]", "--scenario-text: expected a mapping of scenario fields"),
            ("{a: [", "--scenario-text: not valid YAML")]:
        assert cli.main(["run", str(SMOKE), "--out", str(tmp_path / "out"), "--scenario-text", snippet]) == 2
        assert message in capsys.readouterr().err, snippet
    assert not (tmp_path / "out").exists()


def test_usage_error_exits_2(tmp_path):
    proc = run_cli("run", str(SMOKE))
    assert proc.returncode == 2 and "--out" in proc.stderr


@pytest.mark.slow
def test_isolation_study_writes_cases_summary_and_histogram(tmp_path):
    out = tmp_path / "study"
    proc = run_cli("isolation-study", "--cases", "2", "--seed", "3", "--workers", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    with open(out / "cases.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    assert set(rows[0]) >= {"true_body", "body", "status", "candidates", "margin", "noiseless_margin", "identifiable",
                            "point_error_m", "detection_delay_s"}
    assert all(r["status"] in ("isolated", "ambiguous", "no_fit", "not_run") for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases"] == 2 and 0.0 <= summary["all"]["correct_link_rate"] <= 1.0
    assert summary["identifiable"]["cases"] + summary["ambiguous_by_geometry"]["cases"] == 2
    for key in ("correct_link_rate", "median_point_error_m", "p95_point_error_m", "wrong_isolated_rate"):
        assert key in summary["identifiable"]
    assert "true_link_in_candidates_rate" in summary["ambiguous_by_geometry"]
    assert sum(v["cases"] for v in summary["per_link"].values()) == 2
    assert (out / "histogram.png").stat().st_size > 5_000
    assert "2/2 cases" in proc.stderr  # the progress line
    assert json.loads((out / ".orbital-contact-run.json").read_text())["kind"] == "isolation-study"
    # Its own marked directory: resumed, not refused (--keep-old-cases: sources edited meanwhile
    # change the code version, which is not what this checks).
    again = run_cli("isolation-study", "--cases", "2", "--seed", "3", "--workers", "1", "--out", str(out), "--quiet",
                    "--keep-old-cases")
    assert again.returncode == 0, again.stderr


@pytest.mark.slow
def test_isolation_study_rejects_bad_arguments(tmp_path):
    proc = run_cli("isolation-study", "--cases", "0", "--out", str(tmp_path / "x"))
    assert proc.returncode == 2 and "--cases" in proc.stderr
    assert not (tmp_path / "x").exists()


STUDY_BAD = [
    (["--contacts", "4"], "error: --contacts must be one of 1, 2, 3, got '4'"),
    (["--contacts", "two"], "error: --contacts must be one of 1, 2, 3, got 'two'"),
    (["--contacts", "0"], "error: --contacts must be one of 1, 2, 3, got '0'"),
    (["--arrival", "staggered"], "error: --arrival must be one of sequential, simultaneous, got 'staggered'"),
    (["--noise-scale", "0"], "error: --noise-scale must be a positive number"),
    (["--noise-scale", "-0.5"], "error: --noise-scale must be a positive number"),
    (["--noise-scale", "nan"], "error: --noise-scale must be a positive number"),
    (["--noise-scale", "loud"], "error: --noise-scale must be a positive number"),
]


@pytest.mark.parametrize("args, message", STUDY_BAD, ids=[" ".join(a) for a, _ in STUDY_BAD])
def test_isolation_study_rejects_bad_contacts_arrival_and_noise_scale(tmp_path, capsys, args, message):
    """Exit 2 with one line naming the option and what it allows, before anything runs."""
    from diagrams import cli

    out = tmp_path / "x"
    assert cli.main(["isolation-study", "--cases", "2", "--contacts", "2", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.slow
def test_same_scenario_and_seed_give_identical_files_in_two_processes(tmp_path):
    text = (ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml").read_text()
    text = text.replace("duration: 6.0", "duration: 1.0").replace("start: 2.5, end: 3.5", "start: 0.4, end: 0.8")
    scenario = tmp_path / "noisy.yaml"
    scenario.write_text(text)
    outputs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        proc = run_cli("run", str(scenario), "--out", str(out), "--quiet")
        assert proc.returncode == 0, proc.stderr
        outputs.append((out / "timeseries.csv").read_bytes())
    assert outputs[0] == outputs[1]
    assert len(outputs[0]) > 100_000
