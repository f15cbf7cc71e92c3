"""Output directories: checked before simulating, staged inside themselves,
marked as ours, stale staging cleaned; the live view's URLs and the help of --html and --host."""

import errno
import json
import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "diagrams" / "scenarios" / "smoke.yaml"
RUN_FILES = [".orbital-contact-run.json", "forces.png", "metrics.json", "timeseries.csv"]


def _permission_bits_enforced() -> bool:
    """False for root (``os.geteuid() == 0``) unless it has dropped CAP_DAC_OVERRIDE: tried, as
    the code under test does."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        os.chmod(d, 0o555)
        try:
            os.mkdir(os.path.join(d, "x"))
        except PermissionError:
            return True
        finally:
            os.chmod(d, 0o755)
    return False


AS_ROOT = not _permission_bits_enforced()


@pytest.fixture
def no_simulation(monkeypatch):
    """Any simulation fails the test: the checks must come before it."""
    import diagrams.build

    def simulate(*args, **kwargs):
        raise AssertionError("simulated before the output directory was checked")

    monkeypatch.setattr(diagrams.build, "simulate", simulate)


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    return err


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def staging_name(pid: int) -> str:
    """A staging directory's name as a run of process ``pid`` on this host makes it (spelt out
    here, not imported: the test reads what is on disk)."""
    host = re.sub(r"[^A-Za-z0-9.-]", "-", socket.gethostname())
    return f".orbital-contact-staging.{pid}.{host}.abcd1234"


# Item 12: writability, before simulating; staging inside --out.

def test_an_out_that_cannot_be_created_is_refused_before_simulating(tmp_path, capsys, no_simulation):
    """A regular file on the way (what root, who ignores permission bits, still cannot write)."""
    from diagrams import cli

    (tmp_path / "file").write_text("not a directory")
    out = tmp_path / "file" / "out"
    assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 2
    err = one_error_line(capsys)
    assert err == f"error: --out {out} cannot be created ({tmp_path / 'file'} is a file, not a directory)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@pytest.mark.skipif(AS_ROOT, reason="permission bits not enforced (root with CAP_DAC_OVERRIDE); the regular-file case covers it")
def test_a_read_only_out_is_refused_before_simulating(tmp_path, capsys, no_simulation):
    from diagrams import cli

    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 2
        assert one_error_line(capsys) == (f"error: --out {out} is not writable (Permission denied); "
                                          "choose a directory you can write\n")
        nested = out / "new"  # a directory to be made in a read-only parent
        assert cli.main(["run", str(SMOKE), "--out", str(nested), "--quiet"]) == 2
        assert one_error_line(capsys).startswith(f"error: --out {nested} cannot be created (Permission denied")
        assert list(out.iterdir()) == []
        from diagrams.views.run_directory import OutputDirectoryError, check_writable

        with pytest.raises(OutputDirectoryError, match=r"DIRECTORY .* is not writable \(Permission denied\)"):
            check_writable(out, "DIRECTORY")  # report's check of a campaign directory
    finally:
        out.chmod(0o755)


def test_outputs_are_staged_inside_out_so_a_mount_point_works(tmp_path, monkeypatch):
    """``--out`` as a mount point: a rename from anywhere outside it crosses devices. The fake
    ``os.replace`` says EXDEV for those, as the kernel does; staging inside DIR never meets it."""
    import diagrams.views.outputs
    from diagrams import cli

    out = (tmp_path / "mnt").resolve()
    out.mkdir()
    real_replace, real_write = os.replace, diagrams.views.outputs.write_outputs
    staged_in = []

    def replace(src, dst):
        if Path(src).resolve().is_relative_to(out) != Path(dst).resolve().is_relative_to(out):
            raise OSError(errno.EXDEV, "Invalid cross-device link", str(src), None, str(dst))
        real_replace(src, dst)

    def write_outputs(result, directory):
        staged_in.append(Path(directory).parent)
        return real_write(result, directory)

    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(diagrams.views.outputs, "write_outputs", write_outputs)
    assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 0
    assert staged_in == [out]
    assert sorted(p.name for p in out.iterdir()) == RUN_FILES
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mnt"]  # nothing staged beside it


@pytest.mark.skipif(AS_ROOT, reason="permission bits not enforced (root with CAP_DAC_OVERRIDE); the mount-point test covers staging")
def test_a_writable_out_in_a_read_only_parent_works(tmp_path):
    from diagrams import cli

    parent = tmp_path / "parent"
    out = parent / "out"
    out.mkdir(parents=True)
    parent.chmod(0o555)
    try:
        assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 0
        assert sorted(p.name for p in out.iterdir()) == RUN_FILES
    finally:
        parent.chmod(0o755)


# Item 13: the marker; a directory of the user's own files is refused.

def test_a_run_marks_its_directory_and_an_empty_one_is_fine(tmp_path):
    from diagrams import cli
    from diagrams.campaigns.store import code_version

    out = tmp_path / "empty"
    out.mkdir()
    argv = ["run", str(SMOKE), "--out", str(out), "--quiet", "--set", "random_seed=1"]
    assert cli.main(argv) == 0
    assert sorted(p.name for p in out.iterdir()) == RUN_FILES
    marker = json.loads((out / ".orbital-contact-run.json").read_text())
    assert marker["tool"] == "orbital-contact" and marker["kind"] == "run"
    assert marker["command"] == ["orbital-contact", *argv]
    assert marker["scenario"] == str(SMOKE) and marker["code_version"] == code_version()
    assert marker["files"] == ["forces.png", "metrics.json", "timeseries.csv"]
    before = (out / "metrics.json").stat().st_mtime_ns
    assert cli.main(argv) == 0  # our own directory: replaced
    assert (out / "metrics.json").stat().st_mtime_ns >= before
    assert sorted(p.name for p in out.iterdir()) == RUN_FILES


def test_a_directory_of_the_users_own_metrics_is_refused_and_left_alone(tmp_path, capsys, no_simulation):
    from diagrams import cli

    out = tmp_path / "mine"
    out.mkdir()
    (out / "metrics.json").write_text('{"my": "numbers"}')
    (out / "timeseries.csv").write_text("t,x\n0,1\n")
    assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 2
    err = one_error_line(capsys)
    assert err.startswith(f"error: --out {out} holds metrics.json, timeseries.csv but no .orbital-contact-run.json")
    assert "choose an empty or new directory" in err
    (out / "notes.txt").write_text("mine")
    assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 2
    assert one_error_line(capsys) == (f"error: --out {out} is not empty and holds files that are not from a run "
                                      "(metrics.json, notes.txt, timeseries.csv); choose an empty or new directory\n")
    assert (out / "metrics.json").read_text() == '{"my": "numbers"}'
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "notes.txt", "timeseries.csv"]


def test_a_directory_of_another_command_is_refused(tmp_path, capsys, no_simulation):
    from diagrams import cli

    out = tmp_path / "study"
    out.mkdir()
    (out / ".orbital-contact-run.json").write_text(json.dumps({"tool": "orbital-contact", "kind": "isolation-study"}))
    (out / "summary.json").write_text("{}")
    assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 2
    assert one_error_line(capsys) == (f"error: --out {out} holds the output of `orbital-contact isolation-study`, "
                                      "not of `run`; choose an empty or new directory\n")


def test_isolation_study_refuses_the_users_own_summary_before_running(tmp_path, capsys, monkeypatch):
    import diagrams.campaigns.isolation_study
    from diagrams import cli

    def run_study(*args, **kwargs):
        raise AssertionError("the study ran before its output directory was checked")

    monkeypatch.setattr(diagrams.campaigns.isolation_study, "run_study", run_study)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.json").write_text('{"my": "summary"}')
    assert cli.main(["isolation-study", "--cases", "1", "--out", str(out), "--quiet"]) == 2
    assert one_error_line(capsys).startswith(f"error: --out {out} holds summary.json but no .orbital-contact-run.json")
    assert (out / "summary.json").read_text() == '{"my": "summary"}'
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]


def test_isolation_study_marks_its_directory_first_and_a_failure_leaves_nothing(tmp_path, capsys, monkeypatch):
    import diagrams.campaigns.isolation_study
    from diagrams import cli

    out = tmp_path / "new" / "study"
    seen = []

    def run_study(cases, seed, directory, **kwargs):
        seen.append(sorted(p.name for p in directory.iterdir() if not p.name.startswith(".orbital-contact-staging")))
        raise RuntimeError("the pool could not start")

    monkeypatch.setattr(diagrams.campaigns.isolation_study, "run_study", run_study)
    assert cli.main(["isolation-study", "--cases", "1", "--out", str(out), "--quiet"]) == 4
    assert seen == [[".orbital-contact-run.json"]]  # in place before the store
    assert list(tmp_path.iterdir()) == []  # the directories it made, gone with the marker


# Item 14: stale staging directories of dead processes.

def test_a_stale_staging_directory_is_removed_and_does_not_make_a_run_refuse(tmp_path):
    from diagrams import cli

    out = tmp_path / "out"
    stale = out / staging_name(dead_pid())
    stale.mkdir(parents=True)
    (stale / "metrics.json").write_text('{"half": ')  # killed while writing
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        live = out / staging_name(sleeper.pid)  # another run, still writing
        live.mkdir()
        assert cli.main(["run", str(SMOKE), "--out", str(out), "--quiet"]) == 0
        assert not stale.exists()
        assert live.is_dir()
        assert sorted(p.name for p in out.iterdir() if p != live) == RUN_FILES
    finally:
        sleeper.kill()
        sleeper.wait()


def test_staging_names_carry_the_owner():
    from diagrams.views.run_directory import process_alive, staging_owner

    assert staging_owner(".orbital-contact-staging.4242.lab-pc.local.k3_9xyza") == (4242, "lab-pc.local")
    assert staging_owner(".staging-4242") is None and staging_owner("metrics.json") is None
    assert process_alive(os.getpid()) and not process_alive(dead_pid())


# Item 15: the live view's URLs; --html's port and --host in the help.

def test_live_view_urls_for_every_interface_name_the_machine_not_only_localhost():
    from diagrams.views.visualization import live_view_line, live_view_urls

    addresses = ["192.0.2.2", "fd00::2"]
    assert live_view_urls("*", 7000, "lab-pc", addresses) == [
        "http://lab-pc:7000", "http://192.0.2.2:7000", "http://[fd00::2]:7000", "http://localhost:7000"]
    assert live_view_urls("0.0.0.0", 7000, "lab-pc", addresses) == [  # binds IPv4 only
        "http://lab-pc:7000", "http://192.0.2.2:7000", "http://localhost:7000"]
    assert live_view_urls("::", 7000, "localhost", []) == ["http://localhost:7000"]
    assert live_view_urls(None, 7000) == ["http://localhost:7000"]
    assert live_view_urls("127.0.0.1", 7000) == ["http://127.0.0.1:7000"]
    assert live_view_urls("fd00::2", 7000) == ["http://[fd00::2]:7000"]
    assert live_view_line("*", 7000, "lab-pc", ["192.0.2.2"]) == (
        "live view: http://lab-pc:7000, http://192.0.2.2:7000, http://localhost:7000 "
        "(--host '*': listening on every interface, open to the network)")
    assert live_view_line(None, 7000) == "live view: http://localhost:7000"


def test_machine_addresses_leave_out_loopback_and_link_local():
    import ipaddress

    from diagrams.views.visualization import machine_addresses

    for a in machine_addresses():
        ip = ipaddress.ip_address(a)
        assert not (ip.is_loopback or ip.is_link_local or ip.is_unspecified), a


def test_run_help_says_html_opens_a_local_port_and_what_host_binds(capsys):
    from diagrams import cli

    with pytest.raises(SystemExit) as exit_:
        cli.main(["run", "--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert ("also write DIR/replay.html, a self-contained 3D replay; to record it, a Meshcat server listens on a "
            "free local TCP port (localhost, or --host) while the run goes, and closes when it ends") in text
    assert "interface the Meshcat server of --meshcat or --html binds to" in text
    assert "'*' for every interface: open to the network" in text


def test_a_host_the_view_cannot_listen_on_is_exit_2(tmp_path, capsys, no_simulation):
    from diagrams import cli

    out = tmp_path / "out"
    assert cli.main(["run", str(SMOKE), "--out", str(out), "--html", "--host", "192.0.2.254", "--quiet"]) == 2
    assert one_error_line(capsys).startswith("error: --host 192.0.2.254: the view's server cannot listen there")
    assert not out.exists()
