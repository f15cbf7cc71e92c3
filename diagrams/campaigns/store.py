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

Only the parent process writes. Each case is one ``INSERT`` in its own
transaction (WAL journal, synchronous FULL), so a campaign interrupted at any
point (Ctrl-C, kill, power loss) keeps every case it had stored, and a case
id is stored at most once (the primary key refuses a second).
"""

from __future__ import annotations

import datetime
import functools
import json
import sqlite3
import subprocess
from pathlib import Path

SCHEMA = """
CREATE TABLE IF NOT EXISTS cases (
    case_id TEXT PRIMARY KEY, case_index INTEGER NOT NULL, sample INTEGER NOT NULL,
    parameters TEXT NOT NULL, metrics TEXT, status TEXT NOT NULL, error TEXT,
    seed INTEGER NOT NULL, wall_time_s REAL, code_version TEXT NOT NULL, worker TEXT, finished_at TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS attempts (run INTEGER NOT NULL, case_id TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run INTEGER PRIMARY KEY AUTOINCREMENT, started_at TEXT NOT NULL, finished_at TEXT,
    code_version TEXT NOT NULL, executor TEXT NOT NULL, cases_total INTEGER NOT NULL,
    cases_skipped INTEGER NOT NULL, cases_run INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


@functools.lru_cache(maxsize=None)
def code_version() -> str:
    """The package version, and the git commit (``+dirty`` with local changes) when in a checkout."""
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
        return v
    if commit.returncode != 0:
        return v
    return f"{v}+g{commit.stdout.strip()}" + ("+dirty" if dirty.stdout.strip() else "")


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
        """Store one finished case (``result`` from ``diagrams.campaigns.runner.run_case``), in one transaction."""
        self._transaction(
            "INSERT INTO cases (case_id, case_index, sample, parameters, metrics, status, error, seed, wall_time_s,"
            " code_version, worker, finished_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (case.case_id, case.index, case.sample, json.dumps(case.parameters),
             json.dumps(result["metrics"]) if result.get("metrics") is not None else None,
             result["status"], result.get("error"), case.seed, result.get("wall_time_s"), code_version(),
             result.get("worker"), _now()))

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
