"""A run folder explains itself and is never lost: config.toml reproduces the run, run.json
says what made it, one writer at a time, atomic creation, data-only checkpoints, Ctrl-C
and a full disk keep every finished generation."""

from __future__ import annotations

import json
import os
import pickle
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from embevo.experiment.config import load_config
from embevo.experiment.runfolder import FolderError
from embevo.experiment.runner import Run
from embevo.monitor import store as store_module
from embevo.monitor.store import STORE_NAME, Store
from tests.kits.commands import (
    assert_refused,
    assert_stopped,
    embevo,
    generations_done,
    markdown_tables,
    run_in_background,
    snapshot,
)

SMALL = ('[experiment]\nname = "small"\nseed = 3\ngenerations = {generations}\n'
         '[evolution]\nselection = "inheritance"\nback_mutation = true\n'
         '[season]\nseconds = 5.0\n')


def config_file(folder: Path, generations: int = 4, extra: str = "") -> Path:
    path = folder / "small.toml"
    path.write_text(SMALL.format(generations=generations) + extra)
    return path


def records(out: Path) -> tuple:
    store = Store.open_readonly(out / STORE_NAME)
    try:
        return (store.robot_rows(), store.frame_rows(), store.season_rows(),
                store.trajectory_rows())
    finally:
        store.close()


def test_config_toml_reproduces_the_run_exactly(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first = tmp_path / "first"
    assert embevo("run", config_file(tmp_path), "--out", first, "--seed", "8").code == 0
    assert (first / "arena.toml").is_file()
    again = tmp_path / "again"
    assert embevo("run", first / "config.toml", "--out", again).code == 0
    assert records(again) == records(first)
    assert len(records(first)[0]) == 4 * 6


def test_run_json_holds_the_provenance(tmp_path):
    out = tmp_path / "out"
    assert embevo("run", config_file(tmp_path, 2), "--out", out, "--replicates", "2").code == 0
    record = json.loads((out / "run.json").read_text())
    for key in ("embevo", "git_commit", "python", "numpy", "numba", "os", "host"):
        assert key in record
    assert record["seed"] == 3 and record["overrides"] == {"replicates": 2}
    assert record["experiment"] == str(tmp_path / "small.toml")
    (session,) = record["sessions"]
    assert session["outcome"] == "finished" and session["generations_done"] == 2
    assert session["started"] <= session["ended"]


def test_start_lines_and_a_log_line_every_ten_generations_outside_a_terminal(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text('[experiment]\nname = "short"\ngenerations = 20\n'
                    '[season]\nseconds = 1.0\n')
    outcome = embevo("run", path, "--out", tmp_path / "out")
    assert outcome.code == 0, outcome.err
    lines = outcome.err_lines
    assert lines[:4] == [f"config: {path}", "seed: 1", "replicates: 1",
                         f"output: {tmp_path / 'out'}"]
    logs = [line for line in lines if line.startswith("generation ")]
    assert [line.split()[1] for line in logs] == ["10/20", "20/20"]
    assert all("average" in line and "best" in line and "elapsed" in line for line in logs)


def test_a_relative_arena_path_is_taken_from_the_config_folder(tmp_path, monkeypatch):
    studies = tmp_path / "studies"
    studies.mkdir()
    arena = load_config("exp1").world.arena
    assert arena == "complex"
    (studies / "room.toml").write_text('name = "room"\nwidth = 2.0\nheight = 2.0\n'
                                       "[[cylinders]]\ncentre = [1.0, 1.0]\nradius = 0.2\n")
    path = config_file(studies, 1, '[world]\narena = "room.toml"\n')
    monkeypatch.chdir(tmp_path)
    assert embevo("run", path, "--out", tmp_path / "out").code == 0
    assert 'name = "room"' in (tmp_path / "out" / "arena.toml").read_text()


def test_version_option():
    outcome = embevo("--version")
    assert outcome.code == 0 and outcome.out.strip().startswith("embevo 0.")


def test_force_with_a_bad_config_leaves_the_old_run_untouched(tmp_path):
    out = tmp_path / "out"
    assert embevo("run", config_file(tmp_path, 2), "--out", out).code == 0
    before = snapshot(out)
    bad = tmp_path / "bad.toml"
    bad.write_text("[evolution]\nmutation_rate = 1.5\n")
    assert_refused(embevo("run", bad, "--out", out, "--force"), contains="mutation_rate")
    missing_arena = tmp_path / "arena.toml"
    missing_arena.write_text('[world]\narena = "nowhere.toml"\n')
    assert_refused(embevo("run", missing_arena, "--out", out, "--force"), contains="nowhere")
    assert snapshot(out) == before


def test_a_second_writer_of_a_folder_is_refused(tmp_path):
    config = load_config(config_file(tmp_path, 3))
    out = tmp_path / "out"
    first = Run.start(config, out)
    first.step()
    before = (out / "config.toml").read_text()
    with pytest.raises(FolderError, match="another embevo process"):
        Run.start(config, out, force=True)
    with pytest.raises(FolderError, match="another embevo process"):
        Run.resume(out)
    assert_refused(embevo("run", config_file(tmp_path, 3), "--out", out, "--force"),
                   contains="another embevo process")
    first.run()
    first.close()
    assert (out / "config.toml").read_text() == before
    robots = records(out)[0]
    assert [r[1] for r in robots] == sorted(g for g in range(3) for _ in range(6))
    again = Run.resume(out)
    assert again.finished
    again.close()


def test_a_second_process_on_a_running_folder_is_refused(tmp_path):
    path = config_file(tmp_path, 200)
    out = tmp_path / "out"
    process = run_in_background(path, out, 1)
    try:
        for args in (["run", str(path), "--out", str(out), "--force"], ["resume", str(out)]):
            second = subprocess.run([sys.executable, "-m", "embevo", *args],
                                    capture_output=True, text=True, timeout=120)
            assert second.returncode == 2, second.stderr
            assert second.stderr.strip().count("\n") == 0
            assert "another embevo process" in second.stderr
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()


def test_a_store_is_created_whole_or_not_at_all(tmp_path, monkeypatch):
    config = load_config(config_file(tmp_path, 2))
    out = tmp_path / "out"

    def killed(*_args):
        raise KeyboardInterrupt

    monkeypatch.setattr(store_module.os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        Run.start(config, out)
    monkeypatch.undo()
    assert not (out / STORE_NAME).exists()
    assert_refused(embevo("resume", out), contains="holds no run")
    run = Run.start(config, out)
    run.run()
    run.close()
    assert len(records(out)[0]) == 12


def test_resume_on_a_store_without_meta_says_so(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    sqlite3.connect(out / STORE_NAME).executescript(store_module.SCHEMA)
    assert_refused(embevo("resume", out), contains="holds no run")


class Exploit:
    """Unpickling this runs a command: what a crafted run folder would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_checkpoint_cannot_run_code(tmp_path):
    out = tmp_path / "out"
    assert embevo("run", config_file(tmp_path, 2), "--out", out).code == 0
    marker = tmp_path / "pwned"
    db = sqlite3.connect(out / STORE_NAME)
    with db:
        db.execute("UPDATE checkpoint SET generation = 1, state = ?",
                   (pickle.dumps(Exploit(marker)),))
    db.close()
    assert_refused(embevo("resume", out), contains="checkpoint format")
    assert not marker.exists()


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_keeps_the_finished_generations_and_resume_completes(tmp_path, how):
    """Ctrl-C, or SIGTERM as a kill or a job scheduler sends it."""
    path = config_file(tmp_path, 40)
    whole = tmp_path / "whole"
    assert embevo("run", path, "--out", whole).code == 0
    out = tmp_path / "out"
    process = run_in_background(path, out, 3, stderr=subprocess.PIPE, text=True)
    process.send_signal(how)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 128 + how, err
    assert f"embevo resume {out}" in err and "Traceback" not in err
    assert 3 <= generations_done(out) < 40
    assert json.loads((out / "run.json").read_text())["sessions"][0]["outcome"] == "interrupted"
    assert embevo("resume", out).code == 0
    assert records(out) == records(whole)
    sessions = json.loads((out / "run.json").read_text())["sessions"]
    assert [s["outcome"] for s in sessions] == ["interrupted", "finished"]


def test_a_full_disk_stops_the_run_in_one_line_and_resume_continues(tmp_path, monkeypatch):
    path = config_file(tmp_path, 6)
    whole = tmp_path / "whole"
    assert embevo("run", path, "--out", whole).code == 0
    out = tmp_path / "out"
    real_open = Store.open.__func__

    def small_disk(cls, where):
        opened = real_open(cls, where)
        pages = opened.query("PRAGMA page_count")[0][0]
        opened.query(f"PRAGMA max_page_count = {pages + 6}")
        return opened

    monkeypatch.setattr(Store, "open", classmethod(small_disk))
    outcome = embevo("run", path, "--out", out)
    monkeypatch.undo()
    assert_stopped(outcome, contains="full")
    assert f"embevo resume {out}" in outcome.err
    kept = generations_done(out)
    assert 0 < kept < 6
    assert f"the {kept} finished generations are kept" in outcome.err
    assert embevo("resume", out).code == 0
    assert records(out) == records(whole)


def test_figures_that_cannot_be_written_keep_the_records(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "figures").write_text("a file where the figures folder should be\n")
    outcome = embevo("run", config_file(tmp_path, 2), "--out", out)
    assert_stopped(outcome, contains="figures")
    assert len(records(out)[0]) == 12
    assert embevo("plot", out, "--figures", tmp_path / "elsewhere").code == 0
    assert (tmp_path / "elsewhere" / "fitness-robots.png").is_file()


def test_a_killed_run_without_its_wal_resumes_consistently(tmp_path):
    path = config_file(tmp_path, 30)
    whole = tmp_path / "whole"
    assert embevo("run", path, "--out", whole).code == 0
    out = tmp_path / "out"
    process = run_in_background(path, out, 4)
    process.send_signal(signal.SIGKILL)
    process.wait()
    (out / f"{STORE_NAME}-wal").unlink(missing_ok=True)
    (out / f"{STORE_NAME}-shm").unlink(missing_ok=True)
    outcome = embevo("resume", out)
    if outcome.code == 0:
        assert records(out) == records(whole)
    else:
        assert_refused(outcome)


def test_a_run_recorded_before_the_exploration_measures_is_read_and_resumed(tmp_path):
    """A store without the coverage, loop share and joint coverage columns (written by
    an embevo from before them): readers show them as missing, and a resume adds them,
    recording them from then on; every other record is that of an uninterrupted run."""
    path = config_file(tmp_path, 4)
    whole = tmp_path / "whole"
    assert embevo("run", path, "--out", whole).code == 0
    out = tmp_path / "old"
    run = Run.start(load_config(path), out)
    run.step()
    run.step()
    run.close("interrupted")
    db = sqlite3.connect(out / STORE_NAME)
    for table, column in (("robots", "coverage"), ("robots", "loop_share"),
                          ("seasons", "joint_coverage")):
        db.execute(f"ALTER TABLE {table} DROP COLUMN {column}")
    db.commit()
    db.close()
    report = embevo("report", out, "--markdown")
    assert report.code == 0, report.err
    first = markdown_tables(report.out)[0][0]
    assert (first["coverage %"], first["loops %"], first["navigating"]) == ("-", "-", "0/1")
    assert embevo("resume", out).code == 0
    mine, theirs = records(out), records(whole)
    assert [r[:-2] for r in mine[0]] == [r[:-2] for r in theirs[0]]
    assert [r[-2:] for r in mine[0] if r[1] < 2] == [(None, None)] * 12
    assert [r[-2:] for r in mine[0] if r[1] >= 2] == [r[-2:] for r in theirs[0] if r[1] >= 2]
    assert [r[-1] for r in mine[2]] == [None, None] + [r[-1] for r in theirs[2][2:]]
    assert [r[:-1] for r in mine[2]] == [r[:-1] for r in theirs[2]]
    assert mine[1] == theirs[1] and mine[3] == theirs[3]


def test_an_output_folder_deleted_mid_run_is_said_and_not_made_again(tmp_path):
    """`rm -rf OUT` while the run goes: the run stops at its next record saying its records
    are lost (exit 2), never prints `records: ...` for a file that is gone, and does not
    make the folder again."""
    import shutil

    config = config_file(tmp_path, generations=40)
    out = tmp_path / "out"
    process = run_in_background(config, out, until=2, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    try:
        assert process.poll() is None
        shutil.rmtree(out)
        stdout, stderr = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 2, stderr
    assert "was deleted while the run was writing it" in stderr
    assert "records:" not in stdout and "Traceback" not in stderr
    assert not out.exists()


def test_records_digest_of_a_run_folder_equals_that_of_the_same_run_made_by_it(tmp_path):
    """studies/records_digest.py takes a run folder too (it once ended in a traceback):
    the digest of a folder written by `embevo run` equals the digest of the same config
    run by the script, and a folder with no run is one line."""
    script = Path(__file__).resolve().parents[2] / "studies" / "records_digest.py"
    config = config_file(tmp_path, generations=2)
    out = tmp_path / "out"
    assert embevo("run", config, "--out", out).code == 0

    def digest(*argv) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, str(script), *map(str, argv)],
                              capture_output=True, text=True, timeout=600)

    of_folder, of_run = digest(out), digest(config, "--generations", "2")
    assert of_folder.returncode == 0 and of_run.returncode == 0, of_folder.stderr
    assert of_folder.stdout == of_run.stdout and "robots" in of_folder.stdout
    empty = digest(tmp_path / "nothing-here")
    assert empty.returncode != 0 and len(empty.stderr.strip().splitlines()) == 1
    assert "Traceback" not in empty.stderr
