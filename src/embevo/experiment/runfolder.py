"""A run's output folder: what it holds, who may write it, and how it explains itself.

A run folder holds `records.sqlite` (the store), `config.toml` (the resolved config:
`embevo run OUT/config.toml` reproduces the run), `arena.toml` (the arena it ran in, which
that config names), `run.json` (provenance: versions, host, times, command line) and
`figures/`. One process writes a folder at a time: a writer holds an exclusive lock on
the folder itself, which the operating system drops when the process ends, however it
ends.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import fcntl
import json
import os
import platform
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import tomli_w

from embevo import __version__
from embevo.experiment.config import Config

CONFIG_NAME, ARENA_NAME, PROVENANCE_NAME = "config.toml", "arena.toml", "run.json"


class FolderError(RuntimeError):
    """An output folder that cannot be used; the message is one line."""


def check_out(out: Path) -> None:
    """Refuse an output path that cannot become a run folder, before anything is written."""
    if str(out) in ("", "."):
        raise FolderError("the output folder must be named (got an empty path or '.')")
    if out.exists() and not out.is_dir():
        raise FolderError(f"{out} is a file, not a folder")
    ancestor = out
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise FolderError(f"{out} lies under {ancestor}, which is a file")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise FolderError(f"{ancestor} cannot be written (no permission, or a read-only disk)")


def check_new(out: Path, store_name: str, force: bool, refusal: str) -> None:
    """Refuse `out` before anything is built: a path that cannot be a folder, or one that
    already holds records (`store_name`) when not `force`; `refusal` says what to do."""
    check_out(out)
    if (out / store_name).exists() and not force:
        raise FolderError(refusal)


def claim(out: Path, store_name: str, force: bool, refusal: str) -> FolderLock:
    """Make `out`, lock it, and (with `force`) clear the records it holds: the first
    writes, once everything is validated. A folder that gained records meanwhile is
    refused without `force`."""
    out.mkdir(parents=True, exist_ok=True)
    lock = FolderLock(out)
    if (out / store_name).exists():
        if not force:
            lock.release()
            raise FolderError(refusal)
        clear(out, store_name)
    return lock


@contextlib.contextmanager
def claimed(out: Path, store_name: str, force: bool, refusal: str, write: Callable[[], None],
            record: dict) -> Iterator[tuple[FolderLock, dict]]:
    """`out` claimed for a new writer, once everything is validated (`check_new` first):
    locked (its records cleared with `force`), `write` done (the writer's config), a
    session begun in `run.json`; the block gets the lock and the session's record. If the
    block raises, the lock is released; otherwise whatever the block made holds it."""
    lock = claim(out, store_name, force, refusal)
    try:
        write()
        yield lock, begin_session(out, record)
    except BaseException:
        lock.release()
        raise


class FolderLock:
    """An exclusive lock on a run folder, held while a process writes it."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self._fd: int | None = os.open(out, os.O_RDONLY)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._fd)
            self._fd = None
            raise FolderError(f"{out} is being written by another embevo process; wait for "
                              "it to end (or stop it) and try again") from None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def atomic_write(path: Path, text: str) -> None:
    """`text` in `path`, whole or not at all (written beside it, then renamed)."""
    partial = path.with_name(path.name + ".partial")
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, path)


def resolved_config(config: Config) -> dict:
    """The config as `config.toml` holds it: every field, the arena named as the
    folder's own `arena.toml`."""
    data = config.model_dump(mode="json", exclude_none=True)
    data["world"]["arena"] = ARENA_NAME
    return data


def write_config(out: Path, config: Config, arena_layout: dict) -> None:
    """`config.toml` and `arena.toml`: together they reproduce the run."""
    header = ("# The resolved config of this run: `embevo run THIS_FILE` reproduces it.\n"
              f"# Written by embevo {__version__}; the arena is ./{ARENA_NAME}.\n\n")
    atomic_write(out / ARENA_NAME, f"# The arena of this run.\n\n{tomli_w.dumps(arena_layout)}")
    atomic_write(out / CONFIG_NAME, header + tomli_w.dumps(resolved_config(config)))


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def git_commit() -> str | None:
    """The commit of the checkout embevo runs from, or None (installed from a wheel)."""
    here = Path(__file__).resolve().parent
    if not any((p / ".git").exists() for p in here.parents):
        return None
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        found = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                               text=True, timeout=5, check=False)
        if found.returncode == 0:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                   cwd=here, capture_output=True, text=True, timeout=5,
                                   check=False).stdout.strip()
            return found.stdout.strip() + ("-dirty" if dirty else "")
    return None


def provenance(experiment: str, overrides: dict[str, object], seed: int) -> dict:
    """What made this run: versions, host, command line; its sessions are added later."""
    import numba
    import numpy

    return {
        "embevo": __version__, "git_commit": git_commit(),
        "python": platform.python_version(), "numpy": numpy.__version__,
        "numba": numba.__version__, "os": platform.platform(), "host": socket.gethostname(),
        "experiment": experiment, "overrides": overrides, "seed": seed, "sessions": [],
    }


def begin_session(out: Path, record: dict | None = None) -> dict:
    """Add a session (this process: command line, start time) to `run.json` and write it;
    `record` starts a new file, otherwise the folder's own is extended."""
    if record is None:
        record = read_provenance(out)
    record["sessions"].append({"command": list(sys.argv), "started": _now(), "ended": None,
                               "outcome": "running"})
    atomic_write(out / PROVENANCE_NAME, json.dumps(record, indent=2))
    return record


def end_session(out: Path, record: dict, outcome: str, done: int,
                what: str = "generations_done") -> None:
    """Close this process's session in `run.json` with its outcome and how much is done."""
    record["sessions"][-1].update(ended=_now(), outcome=outcome, **{what: done})
    with contextlib.suppress(OSError):
        atomic_write(out / PROVENANCE_NAME, json.dumps(record, indent=2))


def read_provenance(out: Path) -> dict:
    """The folder's `run.json`, or a fresh record saying it was missing."""
    try:
        record = json.loads((out / PROVENANCE_NAME).read_text(encoding="utf-8"))
        if isinstance(record, dict) and isinstance(record.get("sessions"), list):
            return record
    except (OSError, ValueError):
        pass
    return {"note": f"{PROVENANCE_NAME} was missing or damaged when resumed", "sessions": []}


def clear(out: Path, store_name: str) -> None:
    """Remove a previous run's files from `out` (for --force), after all was validated."""
    for name in (store_name, f"{store_name}-wal", f"{store_name}-shm", CONFIG_NAME, ARENA_NAME,
                 PROVENANCE_NAME):
        (out / name).unlink(missing_ok=True)
    figures = out / "figures"
    if figures.is_dir():
        for path in figures.iterdir():
            if path.is_file() and path.suffix in (".png", ".svg", ".gif"):
                path.unlink()
