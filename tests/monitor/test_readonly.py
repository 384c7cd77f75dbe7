"""`report`, `plot` and `animate` work on a run folder the user may only read: a read-only
mount (root, as in CI, in a private mount namespace) or a folder without write bits."""

from __future__ import annotations

import os
import shutil
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from embevo.monitor.store import STORE_NAME, Store
from tests.kits.commands import embevo, run_in_background, snapshot

SMALL = ('[experiment]\nname = "small"\ngenerations = {generations}\n'
         '[season]\nseconds = 5.0\n')


def as_reader(folder: Path, view: Path, *args: str) -> subprocess.CompletedProcess:
    """`embevo ARGS` run where `view` shows `folder` read-only."""
    command = [sys.executable, "-m", "embevo", *args]
    if os.geteuid() == 0:
        view.mkdir(exist_ok=True)
        script = (f'mount --bind "{folder}" "{view}" && mount -o remount,bind,ro "{view}" '
                  '&& exec "$@"')
        command = ["unshare", "-m", "sh", "-c", script, "sh", *command]
    else:
        shutil.copytree(folder, view, dirs_exist_ok=True)
        for path in [view, *view.rglob("*")]:
            path.chmod(0o555 if path.is_dir() else 0o444)
    return subprocess.run(command, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("ro")
    (folder / "small.toml").write_text(SMALL.format(generations=2))
    assert embevo("run", folder / "small.toml", "--out", folder / "run").code == 0
    return folder / "run"


def test_readers_work_on_a_read_only_run(finished, tmp_path):
    view = tmp_path / "view"
    before = snapshot(finished)
    report = as_reader(finished, view, "report", str(view), "--markdown")
    assert report.returncode == 0, report.stderr
    assert report.stdout.splitlines()[3].startswith("| small | 1 | 2 |")
    plots = as_reader(finished, view, "plot", str(view), "--figures", str(tmp_path / "fig"))
    assert plots.returncode == 0, plots.stderr
    assert (tmp_path / "fig" / "fitness-robots.png").stat().st_size > 0
    gif = as_reader(finished, view, "animate", str(view), "--generation", "2",
                    "--figures", str(tmp_path / "fig"))
    assert gif.returncode == 0, gif.stderr
    assert (tmp_path / "fig" / "season-r0-g2.gif").read_bytes()[:6] == b"GIF89a"
    refused = as_reader(finished, view, "plot", str(view))
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1
    assert "--figures" in refused.stderr
    assert snapshot(finished) == before


def test_readers_work_on_a_read_only_killed_run(tmp_path):
    (tmp_path / "long.toml").write_text(SMALL.format(generations=300))
    out = tmp_path / "run"
    process = run_in_background(tmp_path / "long.toml", out, 3)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert (out / f"{STORE_NAME}-wal").exists()
    report = as_reader(out, tmp_path / "view", "report", str(tmp_path / "view"))
    assert report.returncode == 0, report.stderr


def test_a_reader_cannot_write_through_its_connection(finished):
    store = Store.open_readonly(finished / STORE_NAME)
    try:
        with pytest.raises(sqlite3.OperationalError, match="readonly"):
            store._db.execute("CREATE TABLE intruder (x)")
    finally:
        store.close()
    assert not (finished / f"{STORE_NAME}-wal").exists()


def test_a_run_into_a_folder_that_cannot_be_written_is_refused(finished, tmp_path):
    view = tmp_path / "view"
    refused = as_reader(finished, view, "run", "exp1", "--out", str(view / "new"))
    assert refused.returncode == 2, refused.stderr
    assert refused.stderr.count("\n") == 1 and "cannot be written" in refused.stderr
    assert "Traceback" not in refused.stderr
