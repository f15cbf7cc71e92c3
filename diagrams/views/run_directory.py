"""The output directory of a command (``run --out``, ``isolation-study --out``): checked before
the work, written atomically, marked as ours.

``OutputDirectory(path, kind, files)`` is opened before anything is simulated, so that a
directory that cannot be used costs nothing:

- it refuses (``OutputDirectoryError``, one line naming the option) a path that is not a
  directory, cannot be created or written, or is not empty and is not marked as output of the
  same command: a user's own ``metrics.json`` is never taken for a previous run's. A directory
  holding our files but no marker (written before the marker existed) is refused too: nothing
  tells it apart from a user's files of the same names.
- it creates its staging directory *inside* the output directory
  (``.orbital-contact-staging.<pid>.<host>.<random>``), so the final ``os.replace`` is a rename
  on one file system: an output directory that is a mount point, or whose parent is read-only,
  works. Creating it is the writability check.
- it removes the staging directories of processes that are gone (killed while writing), and
  leaves those of live processes or other hosts (a shared file system) alone; neither kind makes
  it refuse. (A dead process's pid taken by a new process keeps its directory until that one
  ends: left, never refused.)

``commit(written)`` moves the marker (``.orbital-contact-run.json``: the tool, the kind, the
command, the scenario, the code version, the files) and then the files in. ``close()`` (or
leaving the ``with`` block) removes the staging directory and, when nothing was committed, the
directories it created: a failed run leaves nothing behind.
"""

from __future__ import annotations

import datetime
import json
import os
import re
import shutil
import socket
import tempfile
from pathlib import Path

MARKER = ".orbital-contact-run.json"
STAGING_PREFIX = ".orbital-contact-staging."
# mkdtemp's random part is 8 characters of [a-z0-9_]; the host may hold dots, so it is matched greedily.
_STAGING = re.compile(re.escape(STAGING_PREFIX) + r"(?P<pid>\d+)\.(?P<host>.*)\.[a-z0-9_]{8}")


class OutputDirectoryError(Exception):
    """What is wrong with an output directory, as the one line the command prints."""


def _host() -> str:
    # A file-name-safe host: it tells our staging directories from those of another machine
    # writing to the same shared directory, whose pids mean nothing here.
    return re.sub(r"[^A-Za-z0-9.-]", "-", socket.gethostname()) or "host"


def staging_owner(name: str) -> tuple[int, str] | None:
    """The pid and host in a staging directory's name, or None for any other name."""
    m = _STAGING.fullmatch(name)
    return (int(m["pid"]), m["host"]) if m else None


def process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0: only checks that the process exists
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def remove_stale_staging(directory: Path) -> list[Path]:
    """Remove the staging directories in ``directory`` left by processes of this host that are
    gone; return them."""
    removed = []
    host = _host()
    for entry in directory.iterdir():
        owner = staging_owner(entry.name)
        if owner is None or owner[1] != host or owner[0] == os.getpid() or process_alive(owner[0]):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


def _listing(names) -> str:
    names = sorted(names)
    return ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")


def _a(kind: str) -> str:
    return ("an " if kind[0] in "aeiou" else "a ") + kind


def read_marker(directory: Path) -> dict | None:
    """The marker of ``directory`` (a dict), or None when there is none or it is not ours."""
    try:
        marker = json.loads((Path(directory) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    return marker if isinstance(marker, dict) and marker.get("tool") == "orbital-contact" else None


def check_contents(path: Path, kind: str, files, option: str = "--out") -> None:
    """Raise ``OutputDirectoryError`` unless the existing directory ``path`` is empty (staging
    directories aside) or holds only ``files`` and a marker of ``kind``."""
    names = {p.name for p in path.iterdir() if staging_owner(p.name) is None}
    if not names:
        return
    ours = names & set(files)
    others = names - set(files) - {MARKER}
    if MARKER in names:
        marker = read_marker(path)
        if marker is None:
            raise OutputDirectoryError(f"{option} {path} holds a {MARKER} that is not orbital-contact's; "
                                       "choose an empty or new directory")
        if marker.get("kind") != kind:
            raise OutputDirectoryError(f"{option} {path} holds the output of `orbital-contact {marker.get('kind')}`, "
                                       f"not of `{kind}`; choose an empty or new directory")
        if others:
            raise OutputDirectoryError(f"{option} {path} holds files that are not from {_a(kind)} ({_listing(others)}); "
                                       "move them away or choose an empty or new directory")
        return
    if ours and not others:
        raise OutputDirectoryError(f"{option} {path} holds {_listing(ours)} but no {MARKER}: written by an earlier "
                                   f"version of orbital-contact, or not by it; move them away or choose an empty "
                                   "or new directory")
    raise OutputDirectoryError(f"{option} {path} is not empty and holds files that are not from {_a(kind)} "
                               f"({_listing(names - {MARKER})}); choose an empty or new directory")


def check_writable(path: Path, option: str) -> None:
    """Raise ``OutputDirectoryError`` unless a file can be created in the existing directory
    ``path`` (tried, not guessed from permission bits: root, read-only mounts, ACLs)."""
    try:
        shutil.rmtree(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}.{_host()}.", dir=path))
    except OSError as e:
        raise OutputDirectoryError(f"{option} {path} is not writable ({e.strerror}); "
                                   "choose a directory you can write") from None


class OutputDirectory:
    """See the module docstring. ``files``: the names the command writes into the directory."""

    def __init__(self, path, kind: str, files, option: str = "--out", command=None, scenario=None):
        self.path, self.kind, self.files, self.option = Path(path), kind, tuple(files), option
        self.command, self.scenario = command, scenario
        self.staging: Path | None = None
        self.created: list[Path] = []  # the directories this made, outermost first
        self.committed = False
        self.was_empty = True  # no directory, or an empty one (staging directories aside)

    def open(self) -> OutputDirectory:
        path, option = self.path, self.option
        try:
            if path.exists() and not path.is_dir():
                raise OutputDirectoryError(f"{option} {path} exists and is not a directory")
            if path.is_dir():
                remove_stale_staging(path)
                check_contents(path, self.kind, self.files, option)
                self.was_empty = not any(staging_owner(p.name) is None for p in path.iterdir())
        except OSError as e:  # an unreadable parent or directory
            raise OutputDirectoryError(f"{option} {path} cannot be read ({e.strerror})") from None
        missing = []
        for p in (path, *path.parents):
            if p.exists():
                break
            missing.append(p)
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as e:  # a read-only parent, a file on the way
            self._remove_created(reversed(missing))
            blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
            why = f"{blocking} is a file, not a directory" if blocking is not None else e.strerror
            raise OutputDirectoryError(f"{option} {path} cannot be created ({why})") from None
        self.created = list(reversed(missing))
        try:
            # The pid and host in the name let a later run tell a dead process's leftovers from a live one's.
            self.staging = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}.{_host()}.", dir=path))
        except OSError as e:
            self._remove_created(self.created)
            raise OutputDirectoryError(f"{option} {path} is not writable ({e.strerror}); "
                                       "choose a directory you can write") from None
        return self

    def marker(self, written) -> dict:
        from diagrams.campaigns.store import code_version

        return {"tool": "orbital-contact", "kind": self.kind, "command": self.command, "scenario": self.scenario,
                "code_version": code_version(),
                "written_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "files": sorted(Path(f).name for f in written)}

    def commit(self, written=(), obsolete=()) -> list[Path]:
        """Move ``written`` (files in the staging directory) in, after the marker; remove the
        ``obsolete`` names (a previous run's files this one does not write). Return the files."""
        marker = self.staging / MARKER
        marker.write_text(json.dumps(self.marker(written), indent=2) + "\n")
        # The marker first: a process killed among the renames leaves a directory the next run
        # recognises as its own (and replaces), not one it must refuse.
        os.replace(marker, self.path / MARKER)
        moved = []
        for f in written:
            os.replace(f, self.path / Path(f).name)
            moved.append(self.path / Path(f).name)
        for name in obsolete:
            (self.path / name).unlink(missing_ok=True)
        self.committed = True
        return moved

    def discard_marker(self) -> None:
        """Undo a ``commit()`` of the marker alone into a directory that was empty, when the
        work after it wrote nothing: a failed command leaves nothing behind."""
        if not (self.committed and self.was_empty):
            return
        if {p.name for p in self.path.iterdir() if staging_owner(p.name) is None} == {MARKER}:
            (self.path / MARKER).unlink(missing_ok=True)
            self.committed = False

    def _remove_created(self, created) -> None:
        for p in sorted(created, key=lambda p: len(p.parts), reverse=True):
            try:
                p.rmdir()  # only if empty: never anything another process put there meanwhile
            except OSError:
                pass

    def close(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if not self.committed:
            self._remove_created(self.created)
            self.created = []

    def __enter__(self) -> OutputDirectory:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()
