"""Campaigns: loading and rejection, executors that agree, a crash-safe store, failing cases.

A tiny campaign (0.8 s runs, paper sensor noise, 2 gains x 2 samples, a
random force component) runs in process, on a 2-process pool, on a Dask
LocalCluster and in a campaign process killed mid-run; every run must give
the same numbers per case.
"""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pydrake.common.yaml import yaml_load_typed

from diagrams import cli
from diagrams.campaigns.campaign import CampaignError, load_campaign
from diagrams.campaigns.runner import run_campaign
from diagrams.campaigns.store import ResultsStore
from diagrams.config.loading import scenario_from_data
from diagrams.config.scenario import Scenario, ScenarioError
from diagrams.systems.sensors import SENSOR_PRESETS

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "diagrams" / "campaigns" / "scenarios" / "smoke_paper_sensors.yaml"
CAMPAIGNS = sorted((ROOT / "diagrams" / "campaigns").glob("*.yaml"))
SCENARIOS = sorted((ROOT / "diagrams" / "scenarios").glob("*.yaml")) + sorted(
    (ROOT / "diagrams" / "campaigns" / "scenarios").glob("*.yaml"))

TINY = f"""
name: tiny
scenario: {BASE}
seed: 3
samples: 2
parameters:
  - {{name: duration, path: duration, values: [0.8]}}  # s: the contact ends at 0.7 s
  - name: gain
    paths: ["observers[0].gains.force", "observers[0].gains.moment", "observers[1].gains.moment"]
    values: [20, 40]
  - name: force_x
    path: contacts[0].force[0]
    distribution: {{kind: uniform, low: -12, high: -8}}
metrics:
  - estimates.bj_all.force_rms_norm
  - estimates.cj_decoupled.force_rms_norm
  - estimates.bj_all.peak_force_outside_contact
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny campaign's file, and its results run in this process (the reference)."""
    directory = tmp_path_factory.mktemp("tiny")
    (directory / "tiny.yaml").write_text(TINY)
    loaded = load_campaign(directory / "tiny.yaml")
    run = run_campaign(loaded, directory / "reference", workers=1, progress=False)
    assert (run.ran, run.errors) == (4, 0)
    return directory / "tiny.yaml", loaded, stored_metrics(directory / "reference")


def stored_metrics(out) -> dict:
    with ResultsStore(out, create=False) as store:
        return {r["case_id"]: r["metrics"] for r in store.cases()}


def test_tiny_campaign_cases_are_paired_and_vary(tiny):
    _, loaded, reference = tiny
    cases = loaded.cases
    assert [c.parameters["gain"] for c in cases] == [20, 20, 40, 40]
    assert all(json.loads(c.scenario_json)["duration"] == 0.8 for c in cases)
    # Sample k has the same draws (and scenario seed) at every grid point.
    assert cases[0].seed == cases[2].seed != cases[1].seed == cases[3].seed
    assert cases[0].parameters["force_x"] == cases[2].parameters["force_x"] != cases[1].parameters["force_x"]
    assert -12 <= cases[0].parameters["force_x"] <= -8
    assert json.loads(cases[0].scenario_json)["contacts"][0]["force"][0] == cases[0].parameters["force_x"]
    values = [reference[c.case_id]["estimates.bj_all.force_rms_norm"] for c in cases]
    assert all(v > 0 for v in values) and len(set(values)) == 4  # the gain, the noise and the force all matter


@pytest.mark.slow
def test_local_pool_and_dask_give_the_same_results_as_one_worker(tiny, tmp_path):
    from distributed import LocalCluster

    path, loaded, reference = tiny
    run = run_campaign(loaded, tmp_path / "pool", workers=2, progress=False)
    assert (run.ran, run.errors) == (4, 0)
    assert stored_metrics(tmp_path / "pool") == reference
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        run = run_campaign(loaded, tmp_path / "dask", executor="dask", address=cluster.scheduler_address,
                           progress=False)
    assert (run.ran, run.errors) == (4, 0)
    assert stored_metrics(tmp_path / "dask") == reference
    with ResultsStore(tmp_path / "dask") as store:
        workers = {r["worker"].rsplit(":", 1)[1] for r in store.cases()}
    assert str(os.getpid()) not in workers  # the cases ran in the cluster's worker processes


def _count(out) -> int:
    try:
        with sqlite3.connect(f"file:{out / 'results.sqlite'}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet
        return 0


@pytest.mark.slow
def test_killed_campaign_resumes_without_losing_or_repeating_cases(tiny, tmp_path):
    path, loaded, reference = tiny
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "diagrams", "campaign", str(path), "--out", str(out), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(command, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 180
    while _count(out) < 1:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "no case finished"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the campaign process and its workers
    proc.wait()
    proc.stdout.close()
    proc.stderr.close()
    stored = stored_metrics(out)
    assert 1 <= len(stored) < 4
    # --keep-old-cases: in a working tree edited meanwhile the sources' hash changes between the
    # two runs, and a resume across code is not what this checks (test_campaign_store.py does).
    rerun = subprocess.run(command + ["--keep-old-cases"], capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    with ResultsStore(out) as store:
        rows, runs, attempts = store.cases(), store.runs(), store.attempts()
    ids = [r["case_id"] for r in rows]
    assert sorted(ids) == sorted(c.case_id for c in loaded.cases)  # every case, once
    assert {r["case_id"]: r["metrics"] for r in rows} == reference
    assert [r["cases_skipped"] for r in runs] == [0, len(stored)]
    rerun_attempts = {case_id for run, case_id in attempts if run == runs[1]["run"]}
    assert rerun_attempts == set(ids) - set(stored)  # nothing stored was run again
    assert runs[1]["cases_run"] == 4 - len(stored)


def test_resuming_cases_of_other_code_refuses_unless_asked_to_keep_them(tiny, tmp_path, monkeypatch, capsys):
    import shutil

    from diagrams.campaigns import runner as campaign_runner

    path, loaded, reference = tiny
    out = tmp_path / "resumed"
    shutil.copytree(path.parent / "reference", out)
    # The source hash decides (tests/test_campaign_store.py: two real copies of the code).
    monkeypatch.setattr(campaign_runner, "source_hash", lambda: "ffffffffffffffff")
    monkeypatch.setattr(campaign_runner, "code_version", lambda: "9.9+gnewer sources ffffffffffffffff")
    assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "stored cases of this campaign were computed by other code" in err
    assert "this is 9.9+gnewer sources ffffffffffffffff" in err
    assert "--keep-old-cases" in err
    assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet", "--keep-old-cases"]) == 0
    assert stored_metrics(out) == reference  # kept, nothing run again


def test_cases_of_a_store_from_before_the_source_hash_count_as_other_code(tiny, tmp_path, capsys):
    """A store written before cases had a source hash: their code is unknown, so a resume refuses
    them (naming their version) unless asked to keep them; the column is added on the way."""
    import shutil

    path, loaded, reference = tiny
    out = tmp_path / "old"
    shutil.copytree(path.parent / "reference", out)
    with sqlite3.connect(out / "results.sqlite") as db:  # the schema and version strings of before
        db.execute("ALTER TABLE cases DROP COLUMN source_hash")
        db.execute("UPDATE cases SET code_version = '0.1.0+g2e78ddd9a0b1+dirty'")
    assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "computed by other code (0.1.0+g2e78ddd9a0b1+dirty; this is " in err
    assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet", "--keep-old-cases"]) == 0
    assert stored_metrics(out) == reference


def test_the_dask_executor_without_dask_says_which_extra_to_install(tiny, tmp_path, monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "distributed" else real(name, *a))
    out = tmp_path / "dask"
    assert cli.main(["campaign", str(tiny[0]), "--out", str(out), "--executor", "dask",
                     "--address", "tcp://127.0.0.1:1", "--quiet"]) == 2
    assert "pip install 'orbital-contact-observers[dask]'" in capsys.readouterr().err
    assert not (out / "results.sqlite").exists() or _count(out) == 0


def test_a_store_held_by_another_run_is_one_line(tiny, tmp_path, monkeypatch, capsys):
    import shutil

    path, _, _ = tiny
    out = tmp_path / "held"
    shutil.copytree(path.parent / "reference", out)
    monkeypatch.setattr(ResultsStore, "LOCK_TIMEOUT_S", 0.2)
    holder = sqlite3.connect(out / "results.sqlite", isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")  # another campaign command in the middle of a write
    try:
        assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    assert capsys.readouterr().err == (f"error: {out}/results.sqlite is in use by another campaign run; wait for it "
                                       f"to finish or choose another --out (no stored case is lost)\n")


@pytest.mark.slow
def test_a_case_that_raises_is_stored_with_its_error_and_the_others_complete(tiny, tmp_path, monkeypatch):
    import diagrams.build

    path, loaded, reference = tiny
    bad = loaded.cases[3]
    real = diagrams.build.simulate

    def simulate(scenario, **kwargs):
        if scenario.random_seed == bad.seed and scenario.observers[0].gains.force == 40:
            raise RuntimeError("injected failure")
        return real(scenario, **kwargs)

    monkeypatch.setattr(diagrams.build, "simulate", simulate)
    out = tmp_path / "errors"
    assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 1
    with ResultsStore(out) as store:
        rows = {r["case_id"]: r for r in store.cases()}
    assert len(rows) == 4
    assert rows[bad.case_id]["status"] == "error" and rows[bad.case_id]["metrics"] is None
    assert "RuntimeError: injected failure" in rows[bad.case_id]["error"]
    assert all(r["status"] == "ok" and r["metrics"] == reference[i] for i, r in rows.items() if i != bad.case_id)
    assert cli.main(["report", str(out), "--quiet"]) == 0
    assert "injected failure" in (out / "errors.csv").read_text()
    # Without the fault, --retry-errors runs that case alone.
    monkeypatch.setattr(diagrams.build, "simulate", real)
    assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet", "--retry-errors"]) == 0
    assert stored_metrics(out) == reference


def test_report_writes_tables_and_plots(tiny, tmp_path):
    import shutil

    path, loaded, reference = tiny
    out = tmp_path / "report"
    shutil.copytree(path.parent / "reference", out)
    text = path.read_text() + """
plots:
  - {kind: versus, name: rms, x: gain, y: [estimates.bj_all.force_rms_norm, estimates.cj_decoupled.force_rms_norm]}
  - {kind: scatter, name: against, x: estimates.cj_decoupled.force_rms_norm, y: [estimates.bj_all.force_rms_norm],
     x_span: [0.0, 1.0]}
"""
    with ResultsStore(out) as store:  # the same cases, with a plot in the campaign
        store.set_meta(campaign_text=text)
    assert cli.main(["report", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases_stored"] == summary["cases_ok"] == 4
    grid = {row["gain"]: row for row in summary["grid"]}
    metric = "estimates.bj_all.force_rms_norm"
    for gain in (20, 40):
        values = [reference[c.case_id][metric] for c in loaded.cases if c.parameters["gain"] == gain]
        assert grid[gain][f"{metric} mean"] == pytest.approx(sum(values) / 2)
    best = summary["plots"]["rms"]["best"][metric]
    assert best["mean"] == min(grid[g][f"{metric} mean"] for g in (20, 40))
    assert (out / "rms.png").stat().st_size > 10_000
    assert (out / "against.png").stat().st_size > 10_000
    points = summary["plots"]["against"]["points"]  # one per grid point, the means it draws
    assert sorted(p["gain"] for p in points) == [20, 40]
    assert all(p[f"{metric} mean"] == grid[p["gain"]][f"{metric} mean"] for p in points)
    assert len((out / "cases.csv").read_text().splitlines()) == 5


BAD = [
    ("parameters[0].path: unknown field 'gainz' in observers[0].gains; allowed: force, moment, joints",
     "parameters: [{path: 'observers[0].gains.gainz', values: [10]}]"),
    ("parameters[0].path: index [5] is out of range", "parameters: [{path: 'contacts[5].body', values: [link3]}]"),
    ("parameters[0].path: unknown field 'observer'", "parameters: [{path: observer.kind, values: [base_joints]}]"),
    ("parameters[0].values: empty", "parameters: [{path: random_seed, values: []}]"),
    ("parameters[0].range: empty range", "parameters: [{path: duration, range: {start: 1, stop: 1, num: 3}}]"),
    ("parameters[0].range.num: must be at least 1", "parameters: [{path: duration, range: {start: 1, stop: 2}}]"),
    ("parameters[0].range.scale: must be one of linear, log", "parameters: [{path: duration, range: {start: 1, stop: 2, num: 2, scale: cubic}}]"),
    ("parameters[0].distribution.kind: must be one of", "parameters: [{path: duration, distribution: {kind: gaussian}}]"),
    ("parameters[0].distribution.high: must be above low", "parameters: [{path: duration, distribution: {kind: uniform, low: 2, high: 1}}]"),
    ("parameters[0].distribution.std: normal needs", "parameters: [{path: duration, distribution: {kind: normal, mean: 1}}]"),
    ("parameters[0].distribution.low: log_uniform needs low > 0", "parameters: [{path: duration, distribution: {kind: log_uniform, low: 0, high: 1}}]"),
    ("parameters[0]: give exactly one of values, range, distribution", "parameters: [{path: duration, values: [1], range: {start: 1, stop: 2, num: 2}}]"),
    ("parameters[0].distribution.links[0]: unknown body 'link9'", "parameters: [{path: 'contacts[0]', distribution: {kind: surface_contact, links: [link9]}}]"),
    ("parameters: case 0 (gain=-1) is not a valid scenario: observers[0].gains.force: must be a positive", "parameters: [{name: gain, path: 'observers[0].gains.force', values: [-1]}]"),
    ("parameters[0].values: expected a list", "parameters: [{path: duration, values: 3}]"),
    ("metrics[0]: unknown metric 'force_rms'", "metrics: [estimates.bj_all.force_rms]"),
    ("metrics[0]: unknown estimate 'bj_dec'", "metrics: [estimates.bj_dec.force_rms_norm]"),
    ("metrics[0]: detection metrics need a detector", "metrics: [detection.false_alarms]"),
    ("parameterz: unknown field; allowed fields", "parameterz: []"),
    ("samples: must be at least 1", "samples: 0"),
    ("executor.kind: must be one of local, dask", "executor: {kind: slurm}"),
    ("executor.address: the dask executor needs", "executor: {kind: dask}"),
    ("plots[0].x: must name a parameter", "plots: [{kind: versus, x: gains, y: [estimates.bj_all.force_rms_norm]}]"),
    ("plots[0]: uses metric 'estimates.cj_all.force_rms_norm', which is not in metrics",
     "plots: [{kind: scatter, x: estimates.cj_all.force_rms_norm, y: [estimates.bj_all.force_rms_norm]}]"),
    ("plots[0].x_span: must be [low, high] with low < high", "plots: [{kind: scatter, x: estimates.bj_all.force_rms_norm, "
     "y: [estimates.bj_all.force_rms_norm], x_span: [2, 1]}]"),
    ("metrics[0]: velocity-filter metrics need base_velocity: kalman", "metrics: [filters.kalman_filter.jump_p95_m_s]"),
]


@pytest.mark.parametrize("message, change", BAD, ids=[m.split(":")[0] + str(i) for i, (m, _) in enumerate(BAD)])
def test_malformed_campaigns_are_rejected_naming_the_field(tiny, message, change):
    path = tiny[0]
    base = {"name: tiny", f"scenario: {BASE}", "metrics: [estimates.bj_all.force_rms_norm]"}
    key = change.split(":")[0]
    lines = [line for line in base if line.split(":")[0] != key] + [change]
    with pytest.raises(CampaignError) as e:
        load_campaign(data="\n".join(lines), base_dir=path.parent)
    assert str(e.value).startswith(message), str(e.value)
    assert isinstance(e.value, ScenarioError)


def test_bad_campaign_on_the_command_line_exits_2_and_writes_nothing(tiny, tmp_path, capsys):
    path = tiny[0]
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("observers[0].gains.moment", "observers[0].gains.momentum"))
    assert cli.main(["campaign", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "parameters[1].paths[1]: unknown field 'momentum' in observers[0].gains" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("path", CAMPAIGNS, ids=lambda p: p.name)
def test_shipped_campaigns_load(path):
    loaded = load_campaign(path)
    sizes = {"gain_tradeoff": 70, "detection_roc": 180, "isolation_accuracy": 200, "filter_quality": 200, "impacts": 60,
             "isolation_two_contacts_sequential": 200, "isolation_three_contacts_sequential": 200,
             "isolation_two_contacts_simultaneous": 200, "isolation_three_contacts_simultaneous": 200,
             "multi_contact": 12}
    assert len(loaded.cases) == sizes[loaded.campaign.name]
    assert len({c.case_id for c in loaded.cases}) == len(loaded.cases)
    assert loaded.campaign.plots


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_scenario_from_data_is_drakes_typed_load(path):
    """The one-parse loader gives exactly what yaml_load_typed gives."""
    from pydrake.common.yaml import yaml_load_data

    text = path.read_text()
    raw = yaml_load_data(text)
    preset = raw.get("sensors", "ideal")
    expected = yaml_load_typed(schema=Scenario, data=text,
                               defaults=Scenario(sensors=preset, sensor_parameters=SENSOR_PRESETS[preset]()))
    assert scenario_from_data(raw) == expected


def test_a_worker_reuses_its_diagram_across_seeds_with_the_numbers_of_a_fresh_build(tiny):
    """Cases that differ only in the seed share one built diagram in a worker; the
    result is the one a freshly built diagram gives."""
    import collections

    from diagrams.campaigns import runner as campaign_runner

    path, _, _ = tiny
    text = path.read_text().split("  - name: force_x")[0] + "metrics: [estimates.bj_all.force_rms_norm]"
    loaded = load_campaign(data=text, base_dir=path.parent)  # the tiny campaign without its random force
    first, second = loaded.cases[0], loaded.cases[1]  # gain 20, samples 0 and 1
    assert json.loads(first.scenario_json) | {"random_seed": 0} == json.loads(second.scenario_json) | {"random_seed": 0}
    campaign_runner._local.cache = collections.OrderedDict()
    reused = [campaign_runner.run_case(c.payload()) for c in (first, second)]
    assert len(campaign_runner._local.cache) == 1  # one build for both seeds
    campaign_runner._local.cache = collections.OrderedDict()
    fresh = campaign_runner.run_case(second.payload())
    assert reused[1]["metrics"] == fresh["metrics"]
    assert reused[0]["metrics"] != reused[1]["metrics"]  # the seed does change the numbers


def test_scale_parameters_multiply_the_base_values(tiny):
    """``scale: true``: noise scale factors on the preset's sigmas, vectors scaled componentwise."""
    text = f"""
name: noise
scenario: {BASE}
parameters:
  - name: noise
    paths: [sensor_parameters.gyro.white_noise, sensor_parameters.joint_encoders.sigma,
            sensor_parameters.gyro.initial_bias]
    values: [0.5, 3]
    scale: true
metrics: [estimates.bj_all.force_rms_norm]
"""
    loaded = load_campaign(data=text)
    paper = SENSOR_PRESETS["paper"]()
    for case, factor in zip(loaded.cases, (0.5, 3)):
        sp = scenario_from_data(json.loads(case.scenario_json)).sensor_parameters
        assert sp.gyro.white_noise == factor * paper.gyro.white_noise
        assert sp.joint_encoders.sigma == factor * paper.joint_encoders.sigma
        assert sp.gyro.initial_bias == [factor * b for b in paper.gyro.initial_bias]
        assert sp.accelerometer == paper.accelerometer  # what no path names is the preset's
    kind = f"""
name: kind
scenario: {BASE}
parameters: [{{path: "observers[0].kind", values: [2], scale: true}}]
metrics: [estimates.bj_all.force_rms_norm]
"""
    with pytest.raises(CampaignError, match=r"^parameters\[0\]\.path: scale needs a number .* 'base_joints'"):
        load_campaign(data=kind)


TWO_CONTACTS = ROOT / "diagrams" / "campaigns" / "scenarios" / "random_two_contacts_simultaneous.yaml"
SURFACE = "{kind: surface_contact, links: [link4, link5, link6]"
DISTINCT_BAD = [
    ("parameters[1].distribution.distinct_from: only kind surface_contact takes it",
     f"- {{path: 'contacts[1].force[0]', distribution: {{kind: uniform, low: 1, high: 2, distinct_from: ['contacts[0]']}}}}"),
    ("parameters[1].distribution.distinct_from[0]: index [2] is out of range",
     f"- {{path: 'contacts[1]', distribution: {SURFACE}, distinct_from: ['contacts[2]']}}}}"),
    ("parameters[1].distribution.distinct_from[0]: must name a contact of the case, e.g. contacts[0]; got 'contacts[0].body'",
     f"- {{path: 'contacts[1]', distribution: {SURFACE}, distinct_from: ['contacts[0].body']}}}}"),
    ("parameters[1].distribution.distinct_from[0]: malformed path",
     f"- {{path: 'contacts[1]', distribution: {SURFACE}, distinct_from: ['contacts[']}}}}"),
    ("parameters[1].distribution.distinct_from[0]: contacts[1] is the contact this parameter draws",
     f"- {{path: 'contacts[1]', distribution: {SURFACE}, distinct_from: ['contacts[1]']}}}}"),
    ("parameters[1].distribution.distinct_from[1]: contacts[0] is listed twice",
     f"- {{path: 'contacts[1]', distribution: {SURFACE}, distinct_from: ['contacts[0]', 'contacts[0]']}}}}"),
    ("parameters[1].distribution.links: too few bodies (1) for a contact on a body distinct from the 1 contacts",
     "- {path: 'contacts[1]', distribution: {kind: surface_contact, links: [link4], distinct_from: ['contacts[0]']}}"),
    ("parameters[0].distribution.distinct_from[0]: contacts[1] is set by parameters[1], after this one",
     f"- {{path: 'contacts[1].body', values: [link5]}}"),
]


@pytest.mark.parametrize("message, second", DISTINCT_BAD, ids=[str(i) for i in range(len(DISTINCT_BAD))])
def test_distinct_from_is_checked_naming_the_field(message, second):
    first = (f"- {{path: 'contacts[0]', distribution: {SURFACE}, distinct_from: ['contacts[1]']}}}}"
             if "after this one" in message else f"- {{path: 'contacts[0]', distribution: {SURFACE}}}}}")
    text = f"""
name: distinct
scenario: {TWO_CONTACTS}
parameters:
  {first}
  {second}
metrics: ['isolation.contacts[0].status']
"""
    with pytest.raises(CampaignError) as e:
        load_campaign(data=text)
    assert str(e.value).startswith(message), str(e.value)


def test_two_sequential_contacts_expand_on_distinct_bodies_at_the_base_times():
    """``isolation-study --contacts 2 --arrival sequential``: two contacts per case on distinct
    bodies (drawn, not fixed), 2.0-3.6 s and 2.8-3.6 s of a 3.8 s run, contact 0 that of the
    one-contact study's case; every per-contact metric for both and the case's counts."""
    from diagrams.campaigns.isolation_study import study_campaign

    loaded = study_campaign(40, 5, contacts=2, arrival="sequential")
    one = study_campaign(40, 5)
    seconds = set()
    for case, single in zip(loaded.cases, one.cases):
        scenario = json.loads(case.scenario_json)
        first, second = scenario["contacts"]
        assert scenario["duration"] == 3.8
        assert (first["start"], first["end"], second["start"], second["end"]) == (2.0, 3.6, 2.8, 3.6)
        assert first["body"] != second["body"]
        seconds.add(second["body"])
        assert {k: first[k] for k in ("body", "point", "force")} == {
            k: json.loads(single.scenario_json)["contacts"][0][k] for k in ("body", "point", "force")}
        assert case.seed == single.seed
        scenario_from_data(scenario)  # a valid scenario
    assert len(seconds) >= 6  # the second body is drawn too
    metrics = loaded.campaign.metrics
    for i in (0, 1):
        for field in ("true_body", "body", "status", "candidates", "margin", "noiseless_margin", "identifiable",
                      "correct_body", "point_error_m", "point_sigma_m", "force_error_N", "force_error_relative",
                      "stability"):
            assert f"isolation.contacts[{i}].{field}" in metrics
        assert f"detection.contacts[{i}].delay_s" in metrics
    assert {"isolation.extra_isolated", "isolation.count_reported"} <= set(metrics)


@pytest.mark.parametrize("contacts, arrival, times, duration", [
    (3, "sequential", [(2.0, 4.4), (2.8, 4.4), (3.6, 4.4)], 4.6),
    (2, "simultaneous", [(2.0, 2.8)] * 2, 3.0),
    (3, "simultaneous", [(2.0, 2.8)] * 3, 3.0)])
def test_the_other_study_campaigns_expand_on_distinct_bodies(contacts, arrival, times, duration):
    from diagrams.campaigns.isolation_study import study_campaign

    for case in study_campaign(15, 1, contacts=contacts, arrival=arrival).cases:
        scenario = json.loads(case.scenario_json)
        assert scenario["duration"] == duration
        assert [(c["start"], c["end"]) for c in scenario["contacts"]] == times
        assert len({c["body"] for c in scenario["contacts"]}) == contacts


def test_the_study_noise_scale_is_a_grid_value_on_the_same_contacts():
    """``--noise-scale 0.1``: the same cases with ``sensor_noise_scale`` 0.1; 1 leaves the
    campaign file's cases (and their ids) as they are."""
    from diagrams.campaigns.isolation_study import CAMPAIGN, study_campaign

    file_ids = [c.case_id for c in load_campaign(CAMPAIGN, overrides={"samples": 3, "seed": 5}).cases]
    assert [c.case_id for c in study_campaign(3, 5, noise_scale=1.0).cases] == file_ids
    scaled = study_campaign(3, 5, contacts=2, noise_scale=0.1).cases
    plain = study_campaign(3, 5, contacts=2).cases
    for a, b in zip(plain, scaled):
        sa, sb = json.loads(a.scenario_json), json.loads(b.scenario_json)
        assert sb.pop("sensor_noise_scale") == 0.1 and "sensor_noise_scale" not in sa
        assert sa == sb and b.parameters["noise_scale"] == 0.1
