"""The observer stack on recorded logs (issue 33): a recorded run estimated from its CSV and its
MCAP log reproduces the run bit for bit; a jittered log with drops keeps the answers; bad logs
are refused with exit 2, one line naming the channel and the time, nothing written."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from diagrams.build import simulate
from diagrams.cli import main
from diagrams.config.loading import load_scenario
from diagrams.logs.channels import LogError
from diagrams.logs.csv_format import write_csv_log
from diagrams.logs.estimate import estimate_from_log
from diagrams.logs.perturb import perturb_log
from diagrams.logs.recording import record_run, write_log
from diagrams.logs.truth import truth_path, truth_signals, write_truth
from diagrams.views.outputs import compute_metrics

ROOT = Path(__file__).resolve().parents[1]
FIG5 = ROOT / "diagrams" / "scenarios" / "paper_fig5.yaml"
SMOKE = ROOT / "diagrams" / "scenarios" / "smoke.yaml"


@pytest.fixture(scope="module")
def fig5(tmp_path_factory):
    """paper_fig5 recorded to CSV and MCAP with its truth."""
    d = tmp_path_factory.mktemp("fig5")
    s = load_scenario(FIG5)
    result, log, channels, robot = record_run(s)
    for name in ("run.csv", "run.mcap"):
        write_log(d / name, log, channels, s, robot)
        write_truth(truth_path(d / name), result.t, truth_signals(result))
    return s, result, log, channels, robot, d


@pytest.mark.slow
def test_recording_does_not_change_the_run(fig5):
    s, recorded, *_ = fig5
    plain = simulate(s)
    for name, value in plain.signals.items():
        np.testing.assert_array_equal(recorded[name], value, err_msg=name)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["run.csv", "run.mcap"])
def test_round_trip_reproduces_the_run_bit_for_bit(fig5, name):
    s, run, _, _, _, d = fig5
    estimated, health = estimate_from_log(s, d / name, truth_path(d / name))
    stack = [n for n in estimated.signals if not n.startswith("log_held_")]
    assert {"centroid_joints_residuals", "cj_decoupled_true_point", "detector_contact", "isolator_contacts",
            "mekf_attitude", "kalman_velocity"} <= set(stack)
    for n in stack:  # residuals, estimates, detector, isolator, filters: bit for bit
        np.testing.assert_array_equal(estimated[n], run[n], err_msg=n)
    assert all(h["held"] == 0 and h["nan_samples"] == 0 for h in health.values())
    a, b = compute_metrics(run), compute_metrics(estimated)
    assert a["detection"] == b["detection"] and a["isolation"] == b["isolation"]
    assert a["estimates"] == b["estimates"]


@pytest.mark.slow
def test_jitter_and_dropped_samples_keep_the_answers(fig5, tmp_path):
    """1 ms RMS stamp jitter and 2 % dropped samples (seeded by the scenario's seed): detection and
    isolation answers unchanged, the estimate's force error within 10 % of the clean log's."""
    s, run, log, channels, robot, d = fig5
    rng = np.random.default_rng(s.random_seed)
    messy_log, dropped = perturb_log(log, rng, jitter_s=1e-3, drop_fraction=0.02)
    write_csv_log(tmp_path / "messy.csv", messy_log, channels)
    clean, _ = estimate_from_log(s, d / "run.csv", truth_path(d / "run.csv"))
    messy, health = estimate_from_log(s, tmp_path / "messy.csv", truth_path(d / "run.csv"))
    # the drops are held and flagged, and the few samples jittered past half a period onto a taken instant
    assert dropped["joint_positions"] <= health["joint_positions"]["held"] <= dropped["joint_positions"] + 0.01 * 900
    assert 0.9e-3 < health["joint_positions"]["jitter_rms_s"] < 1.1e-3
    assert messy["log_held_joint_positions"].sum() > 0
    a, b = compute_metrics(clean), compute_metrics(messy)
    for contact_a, contact_b in zip(a["detection"]["contacts"], b["detection"]["contacts"]):
        assert contact_b["detected_at"] is not None
        assert abs(contact_b["detected_at"] - contact_a["detected_at"]) <= 0.01
    for contact_a, contact_b in zip(a["isolation"]["contacts"], b["isolation"]["contacts"]):
        assert (contact_b["status"], contact_b["body"]) == (contact_a["status"], contact_a["body"]) == \
            ("isolated", "link4")
    for name, entry in a["estimates"].items():
        assert b["estimates"][name]["force_rms_norm"] <= 1.1 * entry["force_rms_norm"], name


@pytest.fixture(scope="module")
def smoke_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("smoke")
    rc = main(["run", str(SMOKE), "--out", str(d / "run"), "--quiet", "--record", str(d / "smoke.csv")])
    assert rc == 0
    return d / "smoke.csv"


def _estimate(tmp_path, log, capsys, scenario=SMOKE):
    out = tmp_path / "out"
    rc = main(["estimate", str(scenario), "--log", str(log), "--out", str(out), "--quiet", "--no-truth"])
    err = capsys.readouterr().err.strip()
    return rc, err, out


def _rewrite(src: Path, dst: Path, edit) -> Path:
    lines = src.read_text().split("\n")
    dst.write_text("\n".join(edit(lines)))
    return dst


def _header(lines):
    return next(i for i, line in enumerate(lines) if line.startswith("t [s]"))


def _swap_columns(lines, a, b):
    out = []
    for line in lines:
        if line.startswith("#") or not line:
            out.append(line)
            continue
        cells = line.split(",")
        cells[a], cells[b] = cells[b], cells[a]
        out.append(",".join(cells))
    return out


def _drop_column(lines, k):
    return [line if line.startswith("#") or not line else ",".join(c for j, c in enumerate(line.split(",")) if j != k)
            for line in lines]


def _set_rows(lines, rows, column, value):
    h = _header(lines)
    for r in rows:
        cells = lines[h + 1 + r].split(",")
        cells[column] = value
        lines[h + 1 + r] = ",".join(cells)
    return lines


BAD_LOGS = {
    # name: (edit of the CSV lines, words the one line must hold)
    "wrong joint count": (lambda L: _drop_column(L, 7), ["joint_positions", "6 components", "7"]),
    "joint order": (lambda L: _swap_columns(L, 1, 2), ["joint_positions", "order", "joint2", "joint1"]),
    "unit": (lambda L: [l.replace("joint_positions.joint1 [rad]", "joint_positions.joint1 [deg]")
                        for l in L], ["joint_positions.joint1", "[deg]", "[rad]"]),
    "missing channel": (lambda L: _drop_column(_drop_column(_drop_column(L, 22), 22), 22), ["gyro", "missing"]),
    "truncated": (lambda L: L[:-40] + [L[-40][:25]], ["truncated", "t = 0.8"]),
    "conflicting duplicate": (lambda L: L[:_header(L) + 11] + [",".join([L[_header(L) + 11].split(",")[0]] + ["1.0"] * (len(L[_header(L) + 11].split(",")) - 1))] + L[_header(L) + 11:],
                              ["two different samples", "t = 0.05 s"]),
    "long NaN gap": (lambda L: _set_rows(L, range(100, 120), 3, "nan"), ["joint_positions", "0.5", "0.595", "20 samples"]),
    "gap": (lambda L: L[:_header(L) + 101] + L[_header(L) + 131:], ["no usable sample", "t = 0.5"]),
    "slow channel": (lambda L: L[:_header(L) + 1] + L[_header(L) + 1::2], ["logged every 0.01", "100 Hz", "200 Hz"]),
    "degrees": (lambda L: _set_rows(L, [50], 2, "30.0"), ["joint_positions.joint2", "t = 0.25 s", "limits"]),
}


@pytest.mark.parametrize("defect", list(BAD_LOGS))
def test_a_bad_log_exits_2_naming_the_channel_and_time(smoke_csv, tmp_path, capsys, defect):
    edit, words = BAD_LOGS[defect]
    bad = _rewrite(smoke_csv, tmp_path / "bad.csv", edit)
    rc, err, out = _estimate(tmp_path, bad, capsys)
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    for word in words:
        assert word in err, (word, err)
    assert not out.exists()  # nothing half-written


def test_messy_but_usable_logs_are_flagged(smoke_csv, tmp_path, capsys):
    """Out of order, a repeated row, single NaN and a dropped row: estimated, each counted."""
    def edit(L):
        h = _header(L)
        L = _set_rows(L, [30], 1, "nan")
        rows = L[h + 1:]
        rows[10], rows[11] = rows[11], rows[10]  # out of order
        rows.insert(20, rows[20])  # the same sample twice
        del rows[60]  # dropped
        return L[:h + 1] + rows
    log = _rewrite(smoke_csv, tmp_path / "messy.csv", edit)
    rc, err, out = _estimate(tmp_path, log, capsys)
    assert rc == 0, err
    h = json.loads((out / "metrics.json").read_text())["log"]["channels"]["joint_positions"]
    assert (h["reordered"], h["duplicates"], h["nan_samples"], h["held"]) == (1, 1, 1, 2)
    assert "true_fx" not in (out / "timeseries.csv").read_text().split("\n")[0]  # no truth: no truth columns


def test_a_truncated_mcap_log_exits_2(tmp_path, capsys):
    pytest.importorskip("mcap_ros2")
    s = dataclasses.replace(load_scenario(SMOKE), duration=0.3, contacts=[])
    result, log, channels, robot = record_run(s)
    write_log(tmp_path / "run.mcap", log, channels, s, robot)
    data = (tmp_path / "run.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    estimated, _ = estimate_from_log(s, tmp_path / "run.mcap")
    np.testing.assert_array_equal(estimated["centroid_joints_residuals"], result["centroid_joints_residuals"])
    with pytest.raises(LogError, match="truncated or corrupt MCAP"):
        estimate_from_log(s, tmp_path / "cut.mcap")


def test_estimate_writes_a_replay_of_the_measured_robot(smoke_csv, tmp_path):
    """--html: the replay draws the robot as measured and the estimates, and no true force."""
    out = tmp_path / "out"
    assert main(["estimate", str(SMOKE), "--log", str(smoke_csv), "--out", str(out), "--quiet", "--html"]) == 0
    page = (out / "replay.html").read_text()
    assert "bj_all" in page and "cj_decoupled" in page and "true force" not in page
    assert json.loads((out / "metrics.json").read_text())["log"]["truth"].endswith("smoke.truth.csv")


def test_record_and_estimate_refuse_a_continuous_scenario(smoke_csv, tmp_path, capsys):
    rc = main(["run", str(SMOKE), "--out", str(tmp_path / "run"), "--quiet", "--set", "sample_rate=0",
               "--record", str(tmp_path / "x.csv")])
    assert rc == 2 and "sample_rate" in capsys.readouterr().err and not (tmp_path / "run").exists()
    rc = main(["estimate", str(SMOKE), "--log", str(smoke_csv), "--out", str(tmp_path / "out"), "--set",
               "sample_rate=0"])
    err = capsys.readouterr().err
    assert rc == 2 and "sample_rate" in err and not (tmp_path / "out").exists()


def test_policies_on_one_channel():
    """A channel at twice the rate is resampled to the nearest sample per instant; a jittered
    stamp that lands on a taken instant moves to the free one beside it; a stamp refuses with
    its time; a missing star tracker sample keeps its sample time (the filter only predicts)."""
    from diagrams.logs.channels import Channel, ChannelSamples
    from diagrams.logs.policies import grid_channel

    T, duration = 0.01, 0.1
    gyro = Channel("gyro", ("x", "y", "z"), "rad/s", T)
    t = np.arange(0, duration, T / 2)
    fast = grid_channel(gyro, ChannelSamples(t, np.column_stack([t] * 3)), 0.0, duration, 3, 0.25)
    np.testing.assert_array_equal(fast.values[:, 0], t[::2])
    # the half-way samples not used, but the last, which rounds past the run's end
    assert fast.health["decimated"] == len(t) // 2 - 1 and fast.health["held"] == 0
    t = np.arange(0, duration, T)
    jittered = t.copy()
    jittered[4] += 0.6 * T  # onto instant 5, taken by sample 5
    moved = grid_channel(gyro, ChannelSamples(jittered, np.column_stack([t] * 3)), 0.0, duration, 3, 0.25)
    np.testing.assert_array_equal(moved.values[:, 0], t)
    assert moved.fresh.all()
    with pytest.raises(LogError, match=r"gyro: sample 3 has no finite time stamp \(after t = 0.01 s\)"):
        grid_channel(gyro, ChannelSamples(np.where(t == t[2], np.nan, t), np.zeros((len(t), 3))), 0.0, duration, 3, 0.25)


def test_a_dropped_star_tracker_sample_is_an_outage(tmp_path):
    from diagrams.logs.channels import Channel, ChannelSamples
    from diagrams.logs.policies import grid_channel
    from diagrams.systems.playback import MeasurementPlayback
    from pydrake.systems.analysis import Simulator

    T = 0.25
    tracker = Channel("star_tracker", ("w", "x", "y", "z"), "1", T)
    t = np.array([0.0, 0.25, 0.75])  # 0.5 dropped
    values = np.array([[1.0, 0, 0, 0], [0.0, 1, 0, 0], [0.0, 0, 1, 0]])
    grid = grid_channel(tracker, ChannelSamples(t, values), 0.0, 1.0, 2, 0.25)
    playback = MeasurementPlayback([grid])
    simulator = Simulator(playback)
    seen = []
    for stop in (0.3, 0.6, 0.9):
        simulator.AdvanceTo(stop)
        c = simulator.get_context()
        seen.append((playback.GetOutputPort("star_tracker_sample_time").Eval(c)[0],
                     playback.GetOutputPort("star_tracker_held").Eval(c)[0]))
    assert seen == [(0.25, 0.0), (0.25, 1.0), (0.75, 0.0)]


def test_mcap_joint_names_must_be_the_robots(tmp_path):
    pytest.importorskip("mcap_ros2")
    s = dataclasses.replace(load_scenario(SMOKE), duration=0.2, contacts=[])
    result, log, channels, robot = record_run(s)
    from diagrams.logs.estimate import log_config
    from diagrams.logs.mcap_format import write_mcap_log

    names = [j.name() for j in robot.joints]
    write_mcap_log(tmp_path / "swapped.mcap", log, channels, log_config(s).topics, [names[1], names[0]] + names[2:])
    with pytest.raises(LogError, match="joint_positions: .* another order .* 'joint2', the robot's is 'joint1'"):
        estimate_from_log(s, tmp_path / "swapped.mcap")


def test_without_the_logs_extra_csv_works_and_mcap_names_the_extra(smoke_csv, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mcap", None)  # import mcap fails, as without the extra
    monkeypatch.setitem(sys.modules, "mcap_ros2", None)
    s = load_scenario(SMOKE)
    estimate_from_log(s, smoke_csv)
    with pytest.raises(LogError, match=r"pip install 'orbital-contact-observers\[logs\]'"):
        estimate_from_log(s, tmp_path / "any.mcap")


@pytest.mark.slow
def test_a_users_robot_file_round_trips(tmp_path):
    """The robot of a model file (the Panda URDF on a bus, paper sensors, both filters, detector
    and isolator): its log, joints named as in the file, reproduces the run bit for bit."""
    s = load_scenario(ROOT / "diagrams" / "scenarios" / "arms" / "panda_on_bus_paper_sensors.yaml")
    s = dataclasses.replace(s, duration=2.05, contacts=[])  # past the detector's calibration window
    run, log, channels, robot = record_run(s)
    assert channels[0].components[0] == "panda_joint1"
    write_log(tmp_path / "panda.csv", log, channels, s, robot)
    estimated, _ = estimate_from_log(s, tmp_path / "panda.csv")
    for n in ("centroid_joints_residuals", "detector_thresholds", "isolator_status", "mekf_attitude",
              "kalman_velocity"):
        np.testing.assert_array_equal(estimated[n], run[n], err_msg=n)
