"""Campaign reliability: one run at a time per store, the code of a case identified
by its sources, pool workers that die with their campaign, one range of seeds.

The runs are the campaign tests' tiny one (0.8 s of the smoke scenario with the paper's
sensor noise); a campaign that must still be running when the test acts on it has more
samples, and is killed once the test is done with it.
"""

import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from diagrams import cli
from diagrams.campaigns.campaign import CampaignError, load_campaign
from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ScenarioError

pytestmark = pytest.mark.slow  # campaigns run, killed and resumed: deselect with -m 'not slow'

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "diagrams" / "campaigns" / "scenarios" / "smoke_paper_sensors.yaml"
SMOKE = ROOT / "diagrams" / "scenarios" / "smoke.yaml"


def campaign_text(samples: int = 2, gains=(20, 40), seed: int = 3, base: Path = BASE) -> str:
    return f"""
name: tiny
scenario: {base}
seed: {seed}
samples: {samples}
parameters:
  - {{name: duration, path: duration, values: [0.8]}}
  - {{name: gain, path: "observers[0].gains.force", values: {list(gains)}}}
metrics: [estimates.bj_all.force_rms_norm]
"""


def count_cases(out: Path) -> int:
    try:
        with sqlite3.connect(f"file:{out / 'results.sqlite'}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet
        return 0


def start_campaign(path: Path, out: Path, workers: int, cwd=None, env=None) -> subprocess.Popen:
    """``orbital-contact campaign`` in a session of its own (so a test can kill all it left)."""
    command = [sys.executable, "-m", "diagrams", "campaign", str(path), "--out", str(out),
               "--workers", str(workers), "--quiet"]
    return subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            cwd=cwd, env=env)


def wait_for(condition, proc: subprocess.Popen, what: str, timeout: float = 180.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"the campaign ended before {what}: {proc.stderr.read().decode()}"
        assert time.monotonic() < deadline, f"no {what}"
        time.sleep(0.05)


def kill_session(proc: subprocess.Popen) -> None:
    """SIGKILL whatever is left of ``proc``'s session (the test's cleanup, not what is tested)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()
    proc.stderr.close()


# -- 1. one run at a time per store ----------------------------------------------------

def test_the_run_lock_is_exclusive_and_released(tmp_path):
    from diagrams.campaigns.store import RunLock, StoreInUse

    with RunLock(tmp_path / "store"):
        with pytest.raises(StoreInUse, match=rf"in use by another campaign run \(pid {os.getpid()}\)"):
            RunLock(tmp_path / "store").acquire()  # another open file: flock refuses it, even in one process
    with RunLock(tmp_path / "store"):  # released at the end of the run
        pass


def test_a_second_campaign_on_a_store_in_use_exits_2_and_touches_nothing(tmp_path, capsys):
    """The second command is refused before it reads the store (it used to run the first's cases
    again, then die on their ids); ``report`` still reads the store; a SIGKILLed run leaves
    no stale lock."""
    path = tmp_path / "tiny.yaml"
    path.write_text(campaign_text(samples=20))  # 40 cases: still running while the test acts
    out = tmp_path / "out"
    first = start_campaign(path, out, workers=1)
    try:
        wait_for(lambda: count_cases(out) >= 1, first, "case stored")
        assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
        assert capsys.readouterr().err == (
            f"error: {out}/results.sqlite is in use by another campaign run (pid {first.pid}); wait for it to "
            f"finish or choose another --out (no stored case is lost)\n")
        with sqlite3.connect(f"file:{out / 'results.sqlite'}?mode=ro", uri=True) as db:
            runs = db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            attempted = {row[0] for row in db.execute("SELECT DISTINCT run FROM attempts")}
        assert (runs, attempted) == (1, {1})  # the second command started no run and attempted nothing
        assert cli.main(["report", str(out), "--quiet"]) == 0  # reading needs no lock
        assert first.poll() is None  # the first run was not disturbed
    finally:
        kill_session(first)
    from diagrams.campaigns.store import RunLock

    with RunLock(out):  # the kernel dropped the killed run's lock
        pass


# -- 2. the code of a case is its sources ----------------------------------------------

def copy_packages(target: Path, *, caches: bool = False) -> Path:
    """The three packages copied to ``target`` (outside git); ``caches``: with numba's compiled
    kernels (``__pycache__``, times kept, so the copy does not compile them again)."""
    ignore = None if caches else shutil.ignore_patterns("__pycache__")
    for package in ("observers", "diagrams", "models"):
        shutil.copytree(ROOT / package, target / package, ignore=ignore, symlinks=True)
    return target


def flip_one_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[-2] ^= 0x01  # a byte of the last line (a comment or code: the hash cannot tell)
    path.write_bytes(bytes(data))


def test_the_source_hash_tells_two_copies_one_byte_apart(tmp_path, monkeypatch):
    from diagrams.campaigns import store

    a, b, c = (copy_packages(tmp_path / name) for name in "abc")
    flip_one_byte(b / "diagrams" / "campaigns" / "report.py")
    (c / "observers" / "__pycache__").mkdir(exist_ok=True)
    (c / "observers" / "__pycache__" / "kernels.cpython-311.pyc").write_bytes(b"compiled")  # not a source
    (c / "diagrams" / "summary.json").write_text("{}")  # a run's output, not a source
    assert store.source_hash(a) == store.source_hash(c) != store.source_hash(b)
    flip_one_byte(c / "models" / "paper_robot.urdf")  # a shipped model is code too
    assert store.source_hash.__wrapped__(c) != store.source_hash(a)
    # The order in which the file system lists files does not matter.
    real_walk = os.walk

    def reversed_walk(top, **kwargs):
        for folder, dirs, names in real_walk(top, **kwargs):
            dirs.reverse()
            yield folder, dirs, list(reversed(names))

    monkeypatch.setattr(store.os, "walk", reversed_walk)
    assert store.source_hash.__wrapped__(a) == store.source_hash(a)


def test_resuming_under_other_sources_is_refused_though_git_cannot_tell_them_apart(tmp_path):
    """Two copies outside git (once both ``0.1.0``, as two uncommitted edits were both
    ``+dirty``): the second's resume of the first's store is refused naming both versions,
    unless ``--keep-old-cases``."""
    a = copy_packages(tmp_path / "a", caches=True)
    path = tmp_path / "one.yaml"
    path.write_text(campaign_text(samples=1, gains=(20,)))
    out = tmp_path / "out"

    def campaign(copy: Path, *extra) -> subprocess.CompletedProcess:
        env = os.environ | {"PYTHONPATH": str(copy)}  # this copy's packages, before the installed ones
        command = [sys.executable, "-m", "diagrams", "campaign", str(path), "--out", str(out), "--workers", "1",
                   "--quiet", *extra]
        return subprocess.run(command, cwd=copy, env=env, capture_output=True, text=True, timeout=300)

    assert campaign(a).returncode == 0
    b = tmp_path / "b"
    shutil.copytree(a, b, symlinks=True)  # after a's run: with the kernels it compiled
    flip_one_byte(b / "diagrams" / "campaigns" / "report.py")
    refused = campaign(b)
    assert refused.returncode == 2, refused.stderr
    from diagrams.campaigns.store import source_hash

    hash_a, hash_b = source_hash(a), source_hash(b)
    lines = refused.stderr.splitlines()
    assert len(lines) == 1 and "stored cases of this campaign were computed by other code" in lines[0]
    assert f"sources {hash_a}; this is " in lines[0] and f"sources {hash_b})" in lines[0]
    assert "--keep-old-cases" in lines[0]
    with sqlite3.connect(f"file:{out / 'results.sqlite'}?mode=ro", uri=True) as db:
        assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 1  # refused before anything was written
        assert db.execute("SELECT source_hash FROM cases").fetchall() == [(hash_a,)]
    kept = campaign(b, "--keep-old-cases")
    assert kept.returncode == 0, kept.stderr


# -- 3. pool workers die with their campaign --------------------------------------------

def children(pid: int) -> list[int]:
    """The live child processes of ``pid`` (from /proc: the parent pid is field 4 of stat)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:  # gone meanwhile
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie no longer does: an orphan's reaper may be slow, or absent)."""
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def is_pool_worker(pid: int) -> bool:
    try:
        return b"spawn_main" in (Path("/proc") / str(pid) / "cmdline").read_bytes()
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the workers in /proc")
def test_pool_workers_do_not_outlive_a_sigkilled_campaign(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(campaign_text(samples=20))
    out = tmp_path / "out"
    proc = start_campaign(path, out, workers=2)
    try:
        workers = []

        def started():
            workers[:] = [p for p in children(proc.pid) if is_pool_worker(p)]
            return len(workers) == 2 and count_cases(out) >= 1  # both workers past their start

        wait_for(started, proc, "two workers and a stored case")
        os.kill(proc.pid, signal.SIGKILL)  # the campaign process alone, as `kill -9 PID` does
        proc.wait()
        deadline = time.monotonic() + 10  # PR_SET_PDEATHSIG: at once; the watchdog: within a second
        while any(alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [p for p in workers if alive(p)], "pool workers outlived their campaign"
    finally:
        kill_session(proc)


# -- 4. one range of seeds ------------------------------------------------------------------

RANGE = "must be an integer from 0 to 4294967295 (2**32 - 1)"


@pytest.mark.parametrize("seed", [2**32 + 5, 2**63, 2**64, -1])
def test_an_out_of_range_scenario_seed_is_one_line_and_exit_2(seed, tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["run", str(SMOKE), "--out", str(out), "--set", f"random_seed={seed}", "--quiet"]) == 2
    assert capsys.readouterr().err == f"error: random_seed: {RANGE}, got {seed}\n"
    assert not out.exists()
    text = SMOKE.read_text().replace("random_seed: 0", f"random_seed: {seed}")
    with pytest.raises(ScenarioError) as e:
        load_scenario(data=text)
    assert str(e.value) == f"random_seed: {RANGE}, got {seed}"


def test_the_largest_seed_is_accepted():
    assert load_scenario(data=SMOKE.read_text().replace("random_seed: 0", "random_seed: 4294967295")).random_seed \
        == 2**32 - 1
    loaded = load_campaign(data=campaign_text(samples=3, seed=2**32 - 1))
    assert all(0 <= c.seed < 2**31 - 1 for c in loaded.cases)  # drawn scenario seeds stay in the range


@pytest.mark.parametrize("seed", [2**32, 2**63, -1])
def test_an_out_of_range_campaign_seed_is_one_line_and_exit_2(seed, tmp_path, capsys):
    path = tmp_path / "tiny.yaml"
    path.write_text(campaign_text(seed=seed))
    out = tmp_path / "out"
    assert cli.main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
    assert capsys.readouterr().err == f"error: seed: {RANGE}, got {seed}\n"
    assert not out.exists()
    assert cli.main(["isolation-study", "--cases", "1", "--seed", str(seed), "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err == f"error: seed: {RANGE}, got {seed}\n"
    assert not out.exists()


@pytest.mark.parametrize("parameter, message", [
    ("{path: random_seed, values: [9223372036854775808]}",
     f"parameters: case 0 (random_seed=9223372036854775808) is not a valid scenario: random_seed: {RANGE}, "
     f"got 9223372036854775808"),
    ("{path: random_seed, distribution: {kind: integer, low: 0, high: 4294967296}}",
     "parameters[0].distribution.high: random_seed must be from 0 to 4294967295 (2**32 - 1), got 4294967296"),
    ("{path: random_seed, distribution: {kind: choice, values: [1, 4294967296]}}",
     "parameters[0].distribution.values[1]: random_seed must be from 0 to 4294967295 (2**32 - 1), got 4294967296"),
])
def test_a_parameter_that_sets_an_out_of_range_seed_is_refused_at_load(parameter, message, tmp_path, capsys):
    text = f"name: seeds\nscenario: {BASE}\nparameters: [{parameter}]\nmetrics: [estimates.bj_all.force_rms_norm]\n"
    with pytest.raises(CampaignError) as e:
        load_campaign(data=text)
    assert str(e.value) == message
    path = tmp_path / "seeds.yaml"
    path.write_text(text)
    assert cli.main(["campaign", str(path), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 2
    assert capsys.readouterr().err == f"error: {message}\n"
    assert not (tmp_path / "out").exists()
