"""A 1,014-robot run (the swarm-1000 preset made short): it resumes to the records of one
that ran through, a sweep's task and `report` read it, the dashboard's views down-sample
it, and its records stay within their stated size."""

from __future__ import annotations

import sqlite3

import pytest

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.sweep import run_task
from embevo.monitor.dashboard import views
from embevo.monitor.store import STORE_NAME, Store
from tests.kits.commands import embevo
from tests.kits.runs import killed_and_resumed, records, run_to_end

ROBOTS = 1014
RECORD_BYTES = 1_500_000
"""The most bytes a generation of 1,014 robots may add to the store besides its recorded
season (docs/swarms.md: about 1.4 MB; the season adds about 1.7 MB at 60 s)."""


def swarm(generations: int = 3, seconds: float = 5.0) -> dict:
    data = load_config("swarm-1000").model_dump(mode="json")
    data["experiment"]["generations"] = generations
    data["season"]["seconds"] = seconds
    return data


@pytest.fixture(scope="module")
def through(tmp_path_factory):
    out = tmp_path_factory.mktemp("swarm") / "through"
    run_to_end(parse_config(swarm()), out)
    return out


def test_a_swarm_resumes_to_the_records_of_one_that_ran_through(through, tmp_path):
    killed_and_resumed(parse_config(swarm()), tmp_path / "killed", 1)
    assert records(tmp_path / "killed") == records(through)
    robots, frames, seasons, _ = records(through)
    assert len(robots) == 3 * ROBOTS and {r[2] for r in robots} == set(range(1, ROBOTS + 1))
    assert max(f[4] for f in frames) > 255  # wide frames, named by their robots above 255
    assert all(s[2] < 40 for s in seasons)  # the local season, far from the chapter's 649 s


def test_a_sweep_task_and_report_read_a_swarm(through):
    rows = run_task(swarm(generations=2), [0])
    assert rows["robots"] == [r for r in records(through)[0] if r[1] < 2]
    report = embevo("report", through, "--csv")
    assert report.code == 0 and report.out.count("\nswarm-1000,1,3,") == 2


def test_the_dashboard_down_samples_a_swarm(through):
    store = Store.open_readonly(through / STORE_NAME)
    try:
        summary = views.run_summary(store)
        page = views.generations(store, 0)
        fitness = store.fitness(0)
    finally:
        store.close()
    shown = summary["shown_robots"]
    assert summary["robots"] == len(shown) == views.SHOWN_ROBOTS and shown[0] == 1
    assert shown[-1] == ROBOTS and shown == sorted(set(shown))
    assert len(page["fitness"]) == len(shown) and {len(r) for r in page["fitness"]} == {3}
    assert page["fitness"][5][1] == fitness[1, shown[5] - 1]
    assert len(page["roles"][0]) == len(shown)
    assert page["average"][2] == pytest.approx(round(float(fitness[2].mean()), 2))


def test_a_swarm_generation_stays_within_its_stated_record_size(through):
    db = sqlite3.connect(f"file:{through / STORE_NAME}?mode=ro", uri=True)
    try:
        per_generation = db.execute(
            "SELECT generation, sum(length(chromosome) + length(mask) + 100) FROM robots "
            "GROUP BY generation").fetchall()
        frames = dict(db.execute("SELECT generation, sum(length(data) + 40) FROM frames "
                                 "GROUP BY generation").fetchall())
    finally:
        db.close()
    for g, robots in per_generation:
        assert robots + frames[g] < RECORD_BYTES


def test_the_swarm_study_and_its_analysis_agree_with_the_records(tmp_path):
    """studies/swarms-6.toml made small: the analysis prints a row per protocol, and what
    it says of kept robots and collided frames is what the records hold."""
    import subprocess
    import sys
    from pathlib import Path

    from tests.kits.commands import markdown_tables

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "sweep"
    done = embevo("sweep", root / "studies" / "swarms-6.toml", "--replicates", "2",
                  "--generations", "3", "--grid", "season.seconds=5.0", "--workers", "1",
                  "--out", out)
    assert done.code == 0, done.err
    figure = tmp_path / "swarms.png"
    printed = subprocess.run([sys.executable, root / "studies" / "analyse_swarms.py", out,
                              "--figure", figure], capture_output=True, text=True,
                             check=True).stdout
    assert figure.read_bytes()[:4] == b"\x89PNG"
    verdicts, diversity = markdown_tables(printed)
    assert [r["protocol"] for r in verdicts] == ["chapter", "gossip", "neighbourhood"]
    assert [r["protocol"] for r in diversity] == ["chapter", "gossip", "neighbourhood"]
    db = sqlite3.connect(f"file:{out / 'sweep.sqlite'}?mode=ro", uri=True)
    try:
        points = dict(db.execute("SELECT label, point FROM points").fetchall())
        for row in verdicts:
            point = points[f"exp3 [{row['protocol']}] season.seconds=5.0"]
            sent, collided = db.execute("SELECT sum(frames_sent), sum(frames_collided) FROM "
                                        "seasons WHERE point = ?", (point,)).fetchone()
            kept = db.execute("SELECT avg(role = 'keep') FROM robots WHERE point = ?",
                              (point,)).fetchone()[0]
            assert (collided == 0) == row["frames collided %"].startswith("0 ")
            assert (kept == 0) == row["kept (heard no call) %"].startswith("0 ")
    finally:
        db.close()
