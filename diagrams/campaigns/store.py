"""The results store of a campaign: ``DIR/results.sqlite`` (stdlib ``sqlite3``).

Tables:

- ``cases``: one row per finished case, keyed by its case id (the hash of
  its scenario and metric list): index, sample, parameters and metrics (JSON),
  ``status`` (``ok`` or ``error``), ``error`` (the exception, for a case that
  raised), the scenario's random seed, wall time, code version, worker, time.
- ``attempts``: every case handed to a worker, per run of the command, so a
  rerun can be checked to have skipped what was stored.
- ``runs``: one row per run of the command (code version, cases to run,
  cases skipped, start and end).
- ``meta``: the campaign file's text and name, so ``report`` needs only DIR.

A case's code is identified by ``source_hash`` (a hash of the package's
source and shipped model files, stored per case beside the readable
``code_version``), not by git: two uncommitted edits, or two copies outside
git, are different code and must not be mixed in one store.

One run of a campaign at a time per store: ``RunLock`` holds
``DIR/results.lock`` (``flock``) for the whole run; a second run is refused
with ``StoreInUse`` before it touches the store. Reading (``report``)
takes no lock.

Only the parent process writes. Each case is one ``INSERT`` in its own
transaction (WAL journal, synchronous FULL), so a campaign interrupted at any
point (Ctrl-C, kill, power loss) keeps every case it had stored, and a case
id is stored at most once (the primary key refuses a second).
"""

from __future__ import annotations

import datetime
import fcntl  # POSIX only, as is pydrake
import functools
import hashlib
import json
import os
import sqlite3
import subprocess
from pathlib import Path

SCHEMA = """
CREATE TABLE IF NOT EXISTS cases (
    case_id TEXT PRIMARY KEY, case_index INTEGER NOT NULL, sample INTEGER NOT NULL,
    parameters TEXT NOT NULL, metrics TEXT, status TEXT NOT NULL, error TEXT,
    seed INTEGER NOT NULL, wall_time_s REAL, code_version TEXT NOT NULL, worker TEXT, finished_at TEXT NOT NULL,
    source_hash TEXT);
CREATE TABLE IF NOT EXISTS attempts (run INTEGER NOT NULL, case_id TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run INTEGER PRIMARY KEY AUTOINCREMENT, started_at TEXT NOT NULL, finished_at TEXT,
    code_version TEXT NOT NULL, executor TEXT NOT NULL, cases_total INTEGER NOT NULL,
    cases_skipped INTEGER NOT NULL, cases_run INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


# What makes up the code that computes a case: the three packages' Python sources and the
# model and configuration files they ship (robot descriptions, meshes, scenarios, campaigns).
# Not images or JSON: those are what runs write, and an output directory inside a package
# must not change the code's identity.
SOURCE_PACKAGES = ("observers", "diagrams", "models")
SOURCE_SUFFIXES = frozenset({".py", ".urdf", ".sdf", ".xacro", ".xml", ".yaml", ".yml",
                             ".obj", ".stl", ".dae", ".mtl", ".ply", ".gltf", ".glb", ".vtk"})
PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder that holds the three packages


def _source_files(root: Path):
    """``(relative posix path, absolute path)`` of every source file under ``root``, sorted by path."""
    files = []
    for package in SOURCE_PACKAGES:
        for folder, dirs, names in os.walk(root / package):
            # caches and hidden folders (__pycache__: bytecode and numba's compiled kernels) are
            # products of the sources, not sources, and change when nothing else did
            dirs[:] = [d for d in dirs if d != "__pycache__" and not d.startswith(".")]
            for name in names:
                path = Path(folder) / name
                if path.suffix.lower() in SOURCE_SUFFIXES and not name.startswith("."):
                    files.append((path.relative_to(root).as_posix(), path))
    # sorted: the listing order of a file system (creation order, hash order) must not matter
    return sorted(files)


@functools.lru_cache(maxsize=None)
def source_hash(root: Path | None = None) -> str:
    """A hash of the package sources under ``root`` (default: this installation): 16 hex digits.

    SHA-256 over every file of ``SOURCE_PACKAGES`` with a suffix of ``SOURCE_SUFFIXES``, by
    relative path and content, in path order. It identifies the code whatever git knows:
    two different uncommitted edits, or copies outside a checkout, hash differently, and the
    same files hash the same anywhere. Cached per process (about 100 files, read once, a few
    ms): the files are read at the first call, so the campaign runner calls it when it is
    imported, as close as it can to when the process imported the code it runs.
    """
    root = Path(root) if root is not None else PACKAGE_ROOT
    digest = hashlib.sha256()
    for relative, path in _source_files(root):
        content = hashlib.sha256(path.read_bytes()).hexdigest()
        digest.update(f"{relative}\0{content}\n".encode())
    return digest.hexdigest()[:16]


@functools.lru_cache(maxsize=None)
def code_version() -> str:
    """The readable version: package version, git commit (``+dirty`` with local changes) when in
    a checkout, and ``source_hash``, e.g. ``0.1.0+g2e78ddd9a0b1+dirty sources 3f09c2d41b7e88a0``.

    Only the source hash identifies the code (the resume check compares it); the rest says
    where the code came from.
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("orbital-contact-observers")
    except PackageNotFoundError:
        v = "unknown"
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        commit = None
    if commit is not None and commit.returncode == 0:
        v = f"{v}+g{commit.stdout.strip()}" + ("+dirty" if dirty.stdout.strip() else "")
    return f"{v} sources {source_hash()}"


class StoreInUse(ValueError):
    """Another run of a campaign holds the store's run lock (``RunLock``)."""


class RunLock:
    """The lock of one run of a campaign on a store directory: ``DIR/results.lock``.

    An exclusive ``flock`` on the file, held from before the store is opened until the run
    ends. The kernel drops it when the holder's last descriptor closes, so a run killed by
    SIGKILL or a power loss leaves no stale lock, and nothing has to guess whether a pid in
    a file is still alive. The file itself stays (deleting it would race: a third run could
    lock a new file while a second holds the old one); it holds the last holder's pid, for
    the message. The descriptor is not inherited (PEP 446), so a worker process cannot keep
    the lock after its parent died. Readers (``report``) do not take it.
    """

    NAME = "results.lock"

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        self.path = self.directory / self.NAME
        self._fd = None

    def acquire(self) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip()
            os.close(fd)
            by = f" (pid {holder})" if holder.isdigit() else ""
            raise StoreInUse(f"{self.directory}/results.sqlite is in use by another campaign run{by}; wait for it "
                             f"to finish or choose another --out (no stored case is lost)") from None
        except BaseException:
            os.close(fd)
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # drops the flock
            self._fd = None

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc):
        self.release()


class ResultsStore:
    """``DIR/results.sqlite``; open with ``ResultsStore(directory)``."""

    LOCK_TIMEOUT_S = 30.0  # how long to wait for another process's write before giving up

    def __init__(self, directory: str | Path, *, create: bool = True):
        self.path = Path(directory) / "results.sqlite"
        if not create and not self.path.exists():
            raise FileNotFoundError(f"{self.path}: no campaign results here")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # isolation_level=None: we open and commit every transaction ourselves.
        self.db = sqlite3.connect(self.path, isolation_level=None, timeout=self.LOCK_TIMEOUT_S)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        self.db.executescript(SCHEMA)
        if create:
            self._add_source_hash_column()

    def _add_source_hash_column(self) -> None:
        """A store written before cases had ``source_hash`` gets the column, NULL in its old rows:
        their code is unknown, so a resume treats them as another code's."""

        def has_column():
            return "source_hash" in {row[1] for row in self.db.execute("PRAGMA table_info(cases)")}

        if has_column():  # every store of now: no write lock taken to find that out
            return
        self.db.execute("BEGIN IMMEDIATE")
        try:
            if not has_column():  # asked again under the lock: another process may have added it
                self.db.execute("ALTER TABLE cases ADD COLUMN source_hash TEXT")
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _transaction(self, sql: str, args=()):
        self.db.execute("BEGIN IMMEDIATE")
        try:
            cursor = self.db.execute(sql, args)
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        return cursor

    # -- campaign ---------------------------------------------------------------
    def set_meta(self, **values) -> None:
        for key, value in values.items():
            self._transaction("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, value))

    def meta(self) -> dict:
        return dict(self.db.execute("SELECT key, value FROM meta"))

    # -- runs ------------------------------------------------------------------------
    def start_run(self, executor: str, total: int, skipped: int) -> int:
        cursor = self._transaction(
            "INSERT INTO runs (started_at, code_version, executor, cases_total, cases_skipped) VALUES (?, ?, ?, ?, ?)",
            (_now(), code_version(), executor, total, skipped))
        return cursor.lastrowid

    def finish_run(self, run: int, cases_run: int) -> None:
        self._transaction("UPDATE runs SET finished_at = ?, cases_run = ? WHERE run = ?", (_now(), cases_run, run))

    def runs(self) -> list[dict]:
        cursor = self.db.execute("SELECT * FROM runs ORDER BY run")
        names = [d[0] for d in cursor.description]
        return [dict(zip(names, row)) for row in cursor]

    def record_attempts(self, run: int, case_ids) -> None:
        self.db.execute("BEGIN IMMEDIATE")
        self.db.executemany("INSERT INTO attempts (run, case_id) VALUES (?, ?)", [(run, c) for c in case_ids])
        self.db.execute("COMMIT")

    def attempts(self) -> list[tuple[int, str]]:
        return list(self.db.execute("SELECT run, case_id FROM attempts ORDER BY rowid"))

    # -- cases -----------------------------------------------------------------------
    def finished_ids(self, *, include_errors: bool = True) -> set[str]:
        sql = "SELECT case_id FROM cases" + ("" if include_errors else " WHERE status = 'ok'")
        return {row[0] for row in self.db.execute(sql)}

    def delete_errors(self) -> int:
        return self._transaction("DELETE FROM cases WHERE status = 'error'").rowcount

    def add_case(self, case, result: dict) -> None:
        """Store one finished case (``result`` from ``diagrams.campaigns.runner.run_case``), in one transaction.

        The code is the one the worker reports (``source_hash``, ``code_version`` of the process that
        computed the case: a Dask worker may have another installation), else this process's.
        """
        self._transaction(
            "INSERT INTO cases (case_id, case_index, sample, parameters, metrics, status, error, seed, wall_time_s,"
            " code_version, worker, finished_at, source_hash) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (case.case_id, case.index, case.sample, json.dumps(case.parameters),
             json.dumps(result["metrics"]) if result.get("metrics") is not None else None,
             result["status"], result.get("error"), case.seed, result.get("wall_time_s"),
             result.get("code_version") or code_version(), result.get("worker"), _now(),
             result.get("source_hash") or source_hash()))

    def cases(self) -> list[dict]:
        """Every stored case, in case order, with ``parameters`` and ``metrics`` decoded."""
        cursor = self.db.execute("SELECT * FROM cases ORDER BY case_index")
        names = [d[0] for d in cursor.description]
        rows = []
        for row in cursor:
            r = dict(zip(names, row))
            r["parameters"] = json.loads(r["parameters"])
            r["metrics"] = json.loads(r["metrics"]) if r["metrics"] is not None else None
            rows.append(r)
        return rows
