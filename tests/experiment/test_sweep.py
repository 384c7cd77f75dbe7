"""Sweeps on Dask give exactly the records of `embevo run --replicates`, on a local cluster
and on real scheduler and worker processes, through a killed worker and an interrupted
sweep; bad grids are refused before anything is written; the comparison statistics are
scipy's; the logbook is the records."""

from __future__ import annotations

import csv
import json
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from embevo.experiment import runfolder
from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run
from embevo.experiment.study import Study, grid_points, parse_grid
from embevo.experiment.sweep import (
    TASK_PREFIX,
    TASK_ROBOTS,
    batch_size,
    clear_dead_tasks,
    plan_tasks,
    task_folder,
    task_replicates,
)
from embevo.monitor.compare import compare
from embevo.monitor.store import STORE_NAME, Store
from embevo.monitor.sweep_store import RECORD_TABLES, SWEEP_STORE_NAME, SweepStore
from tests.kits.commands import assert_refused, embevo, markdown_tables, snapshot

TINY = ('[experiment]\nname = "tiny"\nseed = 5\ngenerations = {generations}\n'
        '[evolution]\nselection = "inheritance"\nback_mutation = true\n'
        '[season]\nseconds = {seconds}\n')
RATES = "evolution.mutation_rate=0.01,0.05"
EMBEVO = [sys.executable, "-m", "embevo"]


def tiny(folder: Path, generations: int = 3, seconds: float = 2.0) -> Path:
    path = folder / "tiny.toml"
    path.write_text(TINY.format(generations=generations, seconds=seconds))
    return path


def sweep_records(out: Path) -> dict[str, list[tuple]]:
    store = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
    try:
        return {table: store.rows(table) for table in RECORD_TABLES}
    finally:
        store.close()


def run_records(config, out: Path) -> dict[str, list[tuple]]:
    run = Run.start(config, out)
    run.run()
    run.close()
    store = Store.open_readonly(out / STORE_NAME)
    try:
        return {"robots": store.robot_rows(), "seasons": store.season_rows(),
                "frames": store.frame_rows(), "trajectories": store.trajectory_rows()}
    finally:
        store.close()


def assert_same_as_runs(out: Path, spec: Study, where: Path) -> None:
    """Every grid point's records equal those of one `run --replicates N` of its config."""
    records = sweep_records(out)
    for point in grid_points(spec):
        alone = run_records(point.config, where / f"alone-{point.point}")
        for table in RECORD_TABLES:
            mine = [row[1:] for row in records[table] if row[0] == point.point]
            assert mine == alone[table], (table, point.label)
            assert len(mine) > 0 or table == "trajectories"


def wait_for_tasks(out: Path, sweep: subprocess.Popen) -> int:
    """Wait until the sweep writing `out` has recorded a replicate; how many it has."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and sweep.poll() is None:
        if (out / SWEEP_STORE_NAME).exists():
            store = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
            recorded = len(store.recorded())
            store.close()
            if recorded >= 1:
                return recorded
        time.sleep(0.05)
    return 0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_tasks_cover_every_replicate_once_and_keep_workers_busy():
    tasks = plan_tasks(points=3, replicates=30, workers=2)
    covered = [(t.point, b) for t in tasks for b in t.replicates]
    assert sorted(covered) == [(p, b) for p in range(3) for b in range(30)]
    assert len(tasks) >= 4 * 2
    assert batch_size(1, 5, 64) == 1 and batch_size(1, 30, 1) == 8


LOCAL_SWEEP = """
import sys
from pathlib import Path
from embevo.experiment.study import Study, parse_grid
from embevo.experiment.sweep import Sweep, dask_client

if __name__ == "__main__":
    config, out = sys.argv[1], Path(sys.argv[2])
    spec = Study.of("t", [config], [parse_grid("{rates}")], 3)
    sweep = Sweep.start(spec, out)
    with dask_client(None, 2, False) as (client, workers):
        assert workers == 2
        sweep.run(client, workers, 1)
    sweep.close()
"""


def test_a_sweep_on_a_local_cluster_equals_runs_in_one_process(tmp_path):
    """The library's own API on a 2-worker LocalCluster (in a process of its own, so that
    Dask's threads never share the test process with the numba kernels)."""
    script = tmp_path / "local_sweep.py"
    script.write_text(LOCAL_SWEEP.replace("{rates}", RATES))
    done = subprocess.run([sys.executable, str(script), str(tiny(tmp_path)),
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    spec = Study.of("t", [str(tmp_path / "tiny.toml")], [parse_grid(RATES)], 3)
    assert_same_as_runs(tmp_path / "out", spec, tmp_path)


def test_a_subset_of_replicates_records_what_the_whole_run_does(tmp_path):
    config = load_config(tiny(tmp_path))
    data = config.model_dump(mode="json")
    data["experiment"]["replicates"] = 4
    whole = run_records(parse_config(data), tmp_path / "whole")
    part = Run.start(parse_config(data), tmp_path / "part", replicates=[3, 1])
    part.run()
    part.close()
    store = Store.open_readonly(tmp_path / "part" / STORE_NAME)
    mine = store.robot_rows()
    store.close()
    assert mine == [row for row in whole["robots"] if row[0] in (1, 3)]


@pytest.fixture
def dask_processes(tmp_path):
    """A `dask scheduler` and two `dask worker` processes on 127.0.0.1 (no nanny, so a
    killed worker stays dead); stopped by PID."""
    port = free_port()
    bin_dir = Path(sys.executable).parent
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([str(bin_dir / "dask"), "scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = [subprocess.Popen([str(bin_dir / "dask"), "worker", address, "--nthreads", "1",
                                 "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
               for _ in range(2)]
    wait = ("import sys, time\nfrom distributed import Client\n"
            "with Client(sys.argv[1], timeout='30s') as client:\n"
            "    deadline = time.monotonic() + 60\n"
            "    while len(client.scheduler_info()['workers']) < 2:\n"
            "        assert time.monotonic() < deadline, 'the workers never joined'\n"
            "        time.sleep(0.2)\n")
    try:
        subprocess.run([sys.executable, "-c", wait, address], check=True, timeout=120,
                       capture_output=True)
        yield address, workers
    finally:
        for process in [*workers, scheduler]:
            process.send_signal(signal.SIGKILL)
            process.wait()


def test_a_sweep_on_scheduler_and_worker_processes(tmp_path, dask_processes):
    address, _ = dask_processes
    path = tiny(tmp_path)
    done = subprocess.run([*EMBEVO, "sweep", str(path), "--replicates", "3", "--grid", RATES,
                           "--scheduler", address, "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "workers: 2" in done.stderr
    spec = Study.of("tiny", [str(path)], [parse_grid(RATES)], 3)
    assert_same_as_runs(tmp_path / "out", spec, tmp_path)


def test_a_killed_worker_loses_nothing(tmp_path, dask_processes):
    address, workers = dask_processes
    path = tiny(tmp_path, generations=4, seconds=4.0)
    out = tmp_path / "out"
    sweep = subprocess.Popen([*EMBEVO, "sweep", str(path), "--replicates", "6", "--grid", RATES,
                              "--scheduler", address, "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    recorded = wait_for_tasks(out, sweep)
    assert 0 < recorded < 12, "the sweep ended before a worker could be killed"
    workers[0].send_signal(signal.SIGKILL)
    _, err = sweep.communicate(timeout=600)
    assert sweep.returncode == 0, err
    store = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
    recorded = store.recorded()
    robots = store.rows("robots")
    store.close()
    assert recorded == {(p, b) for p in range(2) for b in range(6)}
    keys = [row[:4] for row in robots]
    assert len(keys) == len(set(keys)) == 2 * 6 * 4 * 6
    spec = Study.of("tiny", [str(path)], [parse_grid(RATES)], 6)
    assert_same_as_runs(out, spec, tmp_path)


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL])
def test_an_interrupted_sweep_resumes_to_the_same_store(tmp_path, how):
    """Ctrl-C ends the session noted as interrupted (SIGTERM is taken as Ctrl-C by every
    command: tests/experiment/test_run_folder.py), SIGKILL without a word; each resumes
    to the store of a sweep that ran through."""
    path = tiny(tmp_path, generations=4, seconds=4.0)
    args = ["sweep", str(path), "--replicates", "4", "--grid", RATES, "--workers", "1"]
    whole = tmp_path / "whole"
    assert subprocess.run([*EMBEVO, *args, "--out", str(whole)], capture_output=True,
                          timeout=600).returncode == 0
    out = tmp_path / "out"
    sweep = subprocess.Popen([*EMBEVO, *args, "--out", str(out)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    wait_for_tasks(out, sweep)
    sweep.send_signal(how)
    _, err = sweep.communicate(timeout=120)
    if how != signal.SIGKILL:
        assert sweep.returncode == 130, err
        assert f"embevo sweep --resume {out}" in err and "Traceback" not in err
    store = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
    kept = store.recorded()
    store.close()
    assert 0 < len(kept) < 8, "the sweep was not interrupted mid-way"
    resumed = subprocess.run([*EMBEVO, "sweep", "--resume", str(out), "--workers", "1"],
                             capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    done_lines = [line for line in resumed.stderr.splitlines() if line.startswith("done:")]
    assert sum(int(line.split("replicates ")[1].split()[0].split("..")[1])
               - int(line.split("replicates ")[1].split()[0].split("..")[0]) + 1
               for line in done_lines) == 8 - len(kept)
    assert sweep_records(out) == sweep_records(whole)
    sessions = json.loads((out / "run.json").read_text())["sessions"]
    assert sessions[-1]["outcome"] == "finished"
    if how != signal.SIGKILL:
        assert sessions[0]["outcome"] == "interrupted"


def test_a_resumed_sweep_gains_replicates_that_equal_a_sweep_of_that_many(tmp_path):
    path = tiny(tmp_path)
    args = ["--grid", RATES, "--workers", "1"]
    assert embevo("sweep", path, "--replicates", "3", *args, "--out", tmp_path / "whole").code == 0
    out = tmp_path / "out"
    assert embevo("sweep", path, "--replicates", "2", *args, "--out", out).code == 0
    before = snapshot(tmp_path)
    assert_refused(embevo("sweep", "--resume", out, "--replicates", "1"), contains="only gain")
    assert snapshot(tmp_path) == before
    grown = embevo("sweep", "--resume", out, "--replicates", "3", "--workers", "1")
    assert grown.code == 0, grown.err
    assert [line.split("replicates ")[1].split()[0] for line in grown.err_lines
            if line.startswith("done:")] == ["2..2", "2..2"]
    assert sweep_records(out) == sweep_records(tmp_path / "whole")
    store = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
    assert store.meta()["spec"]["sweep"]["replicates"] == 3
    assert {p.config["experiment"]["replicates"] for p in store.points()} == {3}
    store.close()
    assert "replicates = 3" in (out / "sweep.toml").read_text()


BAD_SWEEPS = [
    (["--grid", "evolution.mutaton_rate=0.1,0.2"], "mutaton_rate"),
    (["--grid", "evolutio.mutation_rate=0.1"], "evolutio"),
    (["--grid", "evolution.mutation_rate=0.1,1.5"], "mutation_rate"),
    (["--grid", "fitness.rules=chapter-exp1,kindness"], "kindness"),
    (["--grid", "evolution.mutation_rate"], "PATH=V1,V2"),
    (["--grid", "=0.1"], "PATH=V1,V2"),
    (["--grid", "experiment.generations=true"], "generations"),
    (["--preset", "exp9"], "exp9"),
    (["--preset", "missing.toml"], "missing.toml"),
    (["--workers", "0"], "--workers"),
    (["--scheduler", "localhost:8786"], "--scheduler"),
    (["--replicates", "0"], "replicates"),
    (["--grid", "evolution.mutation_rate=0.1", "--grid", "evolution.mutation_rate=0.2"],
     "twice"),
    (["--grid", "world.arena=nowhere.toml"], "nowhere.toml"),
    (["--grid", "world.arena=complex,nowhere.toml"], "nowhere.toml"),
    (["--generations", "0"], "--generations"),
    (["--generations", "-2"], "--generations"),
    (["--scheduler", "tcp://127.0.0.1:1"], "no Dask scheduler at tcp://127.0.0.1:1"),
    (["--scheduler", "tcp://127.0.0.1"], "tcp://HOST:PORT"),
    ([arg for path in ("evolution.mutation_rate", "world.noise_sd", "world.false_rate",
                       "radio.loss")
      for arg in ("--grid", f"{path}=" + ",".join(f"0.0{i:03d}" for i in range(56)))],
     "at most 10,000"),
]


@pytest.mark.parametrize(("extra", "named"), BAD_SWEEPS)
def test_a_bad_sweep_is_refused_before_anything_is_written(tmp_path, monkeypatch, extra, named):
    monkeypatch.chdir(tmp_path)
    path = tiny(tmp_path)
    before = snapshot(tmp_path)
    replicates = [] if "--replicates" in extra else ["--replicates", "2"]
    outcome = embevo("sweep", path, *replicates, *extra, "--out", tmp_path / "out")
    assert_refused(outcome, contains=named)
    assert snapshot(tmp_path) == before


def test_a_bad_study_file_is_refused(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text('[sweep]\nname = "s"\npresets = ["exp1"]\nreplicates = "many"\n')
    assert_refused(embevo("sweep", study, "--out", tmp_path / "out"), contains="replicates")
    study.write_text('[sweep]\nname = "s"\npresets = ["exp1"]\nreplicates = 2\n'
                     '[grid]\n"world.arena" = []\n')
    assert_refused(embevo("sweep", study, "--out", tmp_path / "out"), contains="grid")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("content", "named"), [
    (b"[sweep\nname = 's'\n", "not valid TOML"),
    (b"[sweep]\nname = '\xff\xfe'\n", "not a UTF-8 text file"),
])
def test_a_study_file_that_is_not_toml_says_so(tmp_path, content, named):
    study = tmp_path / "study.toml"
    study.write_bytes(content)
    before = snapshot(tmp_path)
    assert_refused(embevo("sweep", study, "--out", tmp_path / "out"), contains=named)
    assert snapshot(tmp_path) == before


def test_resume_of_a_sweep_with_damaged_meta_leaves_its_store_as_it_was(tmp_path):
    path = tiny(tmp_path)
    out = tmp_path / "out"
    assert embevo("sweep", path, "--replicates", "1", "--workers", "1", "--out", out).code == 0
    db = sqlite3.connect(out / "sweep.sqlite")
    with db:
        db.execute("UPDATE meta SET value = '{not json' WHERE key = 'spec'")
    db.execute("PRAGMA journal_mode=DELETE")
    db.close()
    before = snapshot(tmp_path)
    assert_refused(embevo("sweep", "--resume", out))
    assert snapshot(tmp_path) == before


def test_export_keeps_an_existing_file_unless_forced(tmp_path):
    path = tiny(tmp_path)
    out = tmp_path / "out"
    assert embevo("sweep", path, "--replicates", "1", "--workers", "1", "--out", out).code == 0
    kept = tmp_path / "mine.csv"
    kept.write_text("my own table\n")
    assert_refused(embevo("export", out, "--to", kept), contains="--force")
    assert kept.read_text() == "my own table\n"
    assert embevo("export", out, "--to", kept, "--force").code == 0
    assert kept.read_text().startswith("label") or "generation" in kept.read_text()


def test_bootstrap_interval_and_p_value_are_scipys():
    from scipy import stats

    rng = np.random.default_rng(11)
    a, b = rng.normal(4400, 60, 30), rng.normal(4350, 80, 25)
    mine = compare("final average", a, b, seed=3)
    theirs = stats.bootstrap((a, b), lambda x, y, axis: np.median(x, axis=axis)
                             - np.median(y, axis=axis), vectorized=True, n_resamples=9999,
                             method="percentile", rng=np.random.default_rng(3))
    assert (mine.low, mine.high) == tuple(theirs.confidence_interval)
    assert mine.p_value == stats.mannwhitneyu(a, b, alternative="two-sided").pvalue
    assert mine.difference == np.median(a) - np.median(b)
    assert mine.low < mine.difference < mine.high


def test_report_compares_and_export_equals_the_records(tmp_path):
    path = tiny(tmp_path)
    out = tmp_path / "out"
    assert subprocess.run([*EMBEVO, "sweep", str(path), "--replicates", "3", "--grid", RATES,
                           "--workers", "1", "--out", str(out)], capture_output=True,
                          timeout=600).returncode == 0
    (session,) = json.loads((out / "run.json").read_text())["sessions"]
    assert session["outcome"] == "finished" and session["replicates_done"] == 6
    assert "[grid]" in (out / "sweep.toml").read_text()
    table = embevo("report", out, "--markdown")
    assert table.code == 0
    checkpoints, totals = markdown_tables(table.out)
    assert [row["experiment"] for row in totals] == [
        "tiny evolution.mutation_rate=0.01", "tiny evolution.mutation_rate=0.05"]
    assert {row["experiment"] for row in checkpoints} == {row["experiment"] for row in totals}
    terminal = embevo("report", out)
    assert terminal.code == 0, terminal.err
    lines = terminal.out.splitlines()
    assert max(map(len, lines)) <= 100 and "…" not in terminal.out
    words = " ".join(terminal.out.split())
    for row in totals:
        assert f"{row['experiment']}: 3 replicate(s)" in words
    assert "gen 1" in terminal.out and "gen 3" in terminal.out  # the last always shown
    as_csv = embevo("report", out, "--csv")
    assert as_csv.code == 0, as_csv.err
    parsed = list(csv.DictReader(as_csv.out.splitlines()))
    assert [(r["experiment"], r["generation"]) for r in parsed] == [
        (row["experiment"], row["gen"]) for row in checkpoints]
    for mine, theirs in zip(parsed, checkpoints, strict=True):
        assert f"{float(mine['average_median']):.0f}" == theirs["average"].split()[0]
        assert mine["navigating"] == theirs["navigating"].split("/")[0]
    compared = embevo("report", out, "--compare", "0", "1", "--markdown")
    assert compared.code == 0, compared.err
    assert "final average" in compared.out and "Mann-Whitney p" in compared.out
    assert "final navigates (0/1)" in compared.out and "final coverage %" in compared.out
    exported = embevo("export", out, "--to", tmp_path / "log.csv")
    assert exported.code == 0, exported.err
    with (tmp_path / "log.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    robots = sweep_records(out)["robots"]
    assert len(rows) == 2 * 3 * 3
    assert {(row["preset"], row["evolution.mutation_rate"]) for row in rows} == {
        (str(path), "0.01"), (str(path), "0.05")}
    for row in rows:
        mine = [r for r in robots if (r[0], r[1], r[2]) == (int(row["point"]),
                int(row["replicate"]), int(row["generation"]) - 1)]
        fitness = [r[4] for r in mine]
        assert float(row["average"]) == pytest.approx(np.mean(fitness))
        assert float(row["best"]) == max(fitness) and float(row["min"]) == min(fitness)
        assert float(row["distance"]) == pytest.approx(np.mean([r[11] for r in mine]))
        assert float(row["collisions"]) == pytest.approx(np.mean([r[10] for r in mine]))
        assert float(row["coverage"]) == pytest.approx(np.mean([r[-2] for r in mine]))
        assert row["navigates"] in ("0", "1")
    parquet = embevo("export", out, "--format", "parquet", "--to", tmp_path / "log.parquet")
    assert parquet.code == 0, parquet.err
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "log.parquet").num_rows == len(rows)


def test_a_study_file_with_variants_sets_each_variant_one_at_a_time(tmp_path):
    from embevo.experiment.study import load_study

    study = tmp_path / "study.toml"
    study.write_text('[sweep]\nname = "readings"\npresets = ["exp1", "exp3"]\nreplicates = 2\n'
                     '[grid]\n"evolution.mutation_rate" = [0.01, 0.03]\n'
                     '[[variants]]\nname = "literal"\nset = { "fitness.rules" = "chapter-exp1" }\n'
                     '[[variants]]\nname = "per-second"\nset = { "fitness.rules" = '
                     '"chapter-exp1-moving", "fitness.streak_mode" = "per-second" }\n')
    points = grid_points(load_study(study))
    assert [p.label for p in points[:4]] == [
        "exp1 [literal] evolution.mutation_rate=0.01",
        "exp1 [literal] evolution.mutation_rate=0.03",
        "exp1 [per-second] evolution.mutation_rate=0.01",
        "exp1 [per-second] evolution.mutation_rate=0.03"]
    assert len(points) == 8
    rules = points[2].config.fitness.resolved()
    assert rules.streak_mode == "per-second" and rules.clear_needs_moving
    assert points[0].config.fitness.resolved().streak_mode == "block"
    assert points[7].config.experiment.name == "exp3"
    study.write_text('[sweep]\npresets = ["exp1"]\nreplicates = 2\n'
                     '[[variants]]\nname = "x"\nset = { "fitness.kindness" = 1 }\n')
    assert_refused(embevo("sweep", study, "--out", tmp_path / "out"), contains="kindness")


def test_the_reproduction_study_is_valid():
    from embevo.experiment.study import load_study

    points = grid_points(load_study(Path(__file__).resolve().parents[2] / "studies"
                                    / "reproduction.toml"))
    assert len(points) == 4 * 5 + 1
    assert points[-1].label == "exp3 [moving+keep-rate]"
    assert {p.config.experiment.replicates for p in points} == {30}


def test_every_shipped_study_is_valid():
    """Each study file in studies/ builds its grid points; the isolation studies are
    their swarm studies' variants with more replicates' seasons recorded, and the
    chapter's protocol at 1,014 robots runs the local protocols' population and arena."""
    from embevo.experiment.study import load_study

    studies = Path(__file__).resolve().parents[2] / "studies"
    points = {path.stem: grid_points(load_study(path)) for path in studies.glob("*.toml")}
    assert {"reproduction", "swarms-96", "swarms-1014", "swarms-1014-chapter",
            "isolation-96", "isolation-1014"} <= set(points)
    for isolation, swarms, recorded in (("isolation-96", "swarms-96", 10),
                                        ("isolation-1014", "swarms-1014", 5)):
        for mine, theirs in zip(points[isolation], points[swarms], strict=True):
            a, b = mine.config.model_dump(), theirs.config.model_dump()
            assert a["record"]["trajectory_replicates"] == list(range(recorded))
            assert a["mating"] == b["mating"] and a["radio"] == b["radio"]
            assert a["population"] == b["population"] and a["world"] == b["world"]
            assert a["navigation"] == b["navigation"] and a["season"] == b["season"]
    (chapter,), local = points["swarms-1014-chapter"], points["swarms-1014"][0]
    a, b = chapter.config.model_dump(), local.config.model_dump()
    assert a["mating"]["protocol"] == "chapter" and a["radio"]["range"] is None
    assert a["population"] == b["population"] and a["world"] == b["world"]
    assert a["navigation"] == b["navigation"] and a["season"] == b["season"]
    assert a["record"] == b["record"] and a["evolution"] == b["evolution"]


def test_a_task_holds_no_more_replicates_than_fit_one_world():
    tasks = plan_tasks(points=2, replicates=3, workers=1, most=[1, 8])
    assert batch_size(2, 3, 1) == 2
    assert [(t.point, t.replicates) for t in tasks] == [(0, (0,)), (1, (0, 1)), (0, (1,)),
                                                        (1, (2,)), (0, (2,))]


def test_a_task_of_large_populations_holds_few_replicates():
    """A task's work is lost if its worker dies: a thousand robots' replicates go one a
    task, six robots' as many as keep the workers busy."""
    study = Study.model_validate({"sweep": {"name": "swarms", "presets": ["swarm-1000"],
                                            "replicates": 12, "generations": 1}})
    point, = grid_points(study)
    assert task_replicates(point.config.individuals) == 1
    assert task_replicates(96) == TASK_ROBOTS // 96 < batch_size(3, 30, 1)
    assert task_replicates(6) == TASK_ROBOTS // 6
    assert task_replicates(20_000) == 1
    tasks = plan_tasks(2, 12, 2, most=[task_replicates(point.config.individuals)] * 2)
    assert [len(t.replicates) for t in tasks] == [1] * 24
    assert [t.point for t in tasks[:4]] == [0, 1, 0, 1]  # the points in turn


def test_a_dead_tasks_scratch_folder_is_removed_and_a_live_ones_kept(tmp_path, monkeypatch):
    """A killed worker leaves its task's records in the temporary folder; the next task
    removes them, but never a running task's folder (it holds its lock) or what is not a
    task's."""
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    dead = tmp_path / f"{TASK_PREFIX}dead"
    (dead / "run").mkdir(parents=True)
    (dead / "run" / "records.sqlite").write_bytes(b"x" * 1000)
    other = tmp_path / "someone-else"
    other.mkdir()
    with task_folder() as live:
        assert live.parent == tmp_path and live.name.startswith(TASK_PREFIX)
        assert not dead.exists() and other.exists()
        (live / "run").mkdir()
        assert clear_dead_tasks(tmp_path) == []
        assert live.is_dir()
        with pytest.raises(runfolder.FolderError):
            runfolder.FolderLock(live)
    assert not live.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["someone-else"]


def test_a_sweep_of_ten_thousand_robots_runs_its_replicates_one_a_task(tmp_path):
    """Three replicates of 10,086 robots would need 30,258 command tables in one world:
    the sweep takes them (one a task), a run of all three at once is refused."""
    study = Study.model_validate({"sweep": {"name": "big", "presets": ["swarm-10000"],
                                            "replicates": 3, "generations": 1}})
    point, = grid_points(study)
    assert point.config.experiment.replicates == 3
    most = 16_384 // point.config.individuals
    assert most == 1
    assert [t.replicates for t in plan_tasks(1, 3, 2, most=[most])] == [(0,), (1,), (2,)]
    config = tmp_path / "three.toml"
    config.write_text('extends = "swarm-10000"\n[experiment]\nreplicates = 3\n')
    assert_refused(embevo("run", config, "--out", tmp_path / "run"),
                   contains="at most 16384 robots in one run")
    assert not (tmp_path / "run").exists()
