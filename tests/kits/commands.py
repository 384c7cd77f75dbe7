"""Running the `embevo` command in-process as a user would (through `main`, so usage
errors take the real path), and checking that a refused command changed nothing."""

from __future__ import annotations

import contextlib
import hashlib
import io
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from embevo.cli import main
from embevo.monitor.store import STORE_NAME, Store


@dataclass(frozen=True)
class Outcome:
    code: int
    out: str
    err: str

    @property
    def err_lines(self) -> list[str]:
        return [line for line in self.err.splitlines() if line.strip()]


def markdown_tables(text: str) -> list[list[dict[str, str]]]:
    """The Markdown tables of a command's output, each as its rows keyed by header."""
    tables, header = [], None
    for line in text.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
            tables.append([])
        elif set(line) - {"|", "-"}:
            tables[-1].append(dict(zip(header, cells, strict=True)))
    return tables


def embevo(*argv: str | Path) -> Outcome:
    """Run `embevo ARGV` in this process; its exit code and what it printed."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in argv])
            code = 0
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
    return Outcome(code, out.getvalue(), err.getvalue())


def snapshot(folder: Path) -> dict[str, tuple[int, str]]:
    """Every file and folder under `folder`: its size and content hash."""
    found: dict[str, tuple[int, str]] = {}
    for path in sorted(folder.rglob("*")):
        key = path.relative_to(folder).as_posix()
        if path.is_dir():
            found[key] = (-1, "dir")
        else:
            data = path.read_bytes()
            found[key] = (len(data), hashlib.sha256(data).hexdigest())
    return found


def assert_refused(outcome: Outcome, *, contains: str = "") -> None:
    """Exit 2, one line on standard error starting `error:`, nothing on standard output,
    no traceback."""
    assert outcome.code == 2, (outcome.code, outcome.err, outcome.out)
    assert "Traceback" not in outcome.err + outcome.out
    assert len(outcome.err_lines) == 1, outcome.err
    assert outcome.err_lines[0].startswith("error: "), outcome.err
    assert outcome.out == "", outcome.out
    assert contains.lower() in outcome.err.lower(), (contains, outcome.err)


def assert_stopped(outcome: Outcome, *, contains: str = "") -> None:
    """A command that had started (and logged) and then stopped on a user-fixable problem:
    exit 2, no traceback, and its last line, the only error line, says why."""
    assert outcome.code == 2, (outcome.code, outcome.err)
    assert "Traceback" not in outcome.err + outcome.out
    errors = [line for line in outcome.err_lines if line.startswith("error: ")]
    assert len(errors) == 1 and outcome.err_lines[-1] == errors[0], outcome.err
    assert contains.lower() in errors[0].lower(), (contains, errors[0])


def generations_done(out: Path) -> int:
    """Finished generations of the run in `out` (0 while it has no store)."""
    if not (out / STORE_NAME).exists():
        return 0
    store = Store.open_readonly(out / STORE_NAME)
    try:
        return store.generations_done()
    finally:
        store.close()


def run_in_background(config: Path, out: Path, until: int, **popen) -> subprocess.Popen:
    """`embevo run CONFIG --out OUT` as its own process, returned once it has finished
    `until` generations (or after two minutes)."""
    process = subprocess.Popen([sys.executable, "-m", "embevo", "run", str(config), "--out",
                                str(out)], **{"stdout": subprocess.DEVNULL,
                                              "stderr": subprocess.DEVNULL, **popen})
    deadline = time.monotonic() + 120
    while (time.monotonic() < deadline and process.poll() is None
           and generations_done(out) < until):
        time.sleep(0.02)
    return process
