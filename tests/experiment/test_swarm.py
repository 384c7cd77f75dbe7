"""A 1,014-robot run (the swarm-1000 preset made short): it resumes to the records of one
that ran through, a sweep's task and `report` read it, the dashboard's views down-sample
it, and its records stay within their stated size."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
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


ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def small_swarm_sweep(tmp_path_factory) -> Path:
    """studies/swarms-6.toml made small: 2 replicates of 3 generations of 5 s seasons
    (replicate 0's seasons recorded, as the preset records them)."""
    out = tmp_path_factory.mktemp("swarms") / "sweep"
    done = embevo("sweep", ROOT / "studies" / "swarms-6.toml", "--replicates", "2",
                  "--generations", "3", "--grid", "season.seconds=5.0", "--workers", "1",
                  "--out", out)
    assert done.code == 0, done.err
    return out


def analysed(script: str, sweep: Path, figure: Path) -> list[list[dict[str, str]]]:
    """The Markdown tables a study script prints for `sweep`, having drawn `figure`."""
    import subprocess
    import sys

    from tests.kits.commands import markdown_tables

    printed = subprocess.run([sys.executable, ROOT / "studies" / script, sweep, "--figure",
                              figure], capture_output=True, text=True, check=True).stdout
    assert figure.read_bytes()[:4] == b"\x89PNG"
    return markdown_tables(printed)


def exp3_evolvable():
    """Experiment 3's evolvable bits (the swarm studies' chromosome layout)."""
    from embevo.genome import ChromosomeLayout

    n, evolution = load_config("exp3").network, load_config("exp3").evolution
    return ChromosomeLayout(n.groups * n.neurons * 2 ** n.inputs).evolvable_mask(
        evolution.regions)


def test_the_swarm_study_and_its_analysis_agree_with_the_records(tmp_path,
                                                                  small_swarm_sweep):
    """The analysis prints a row per protocol, and what it says of kept robots, collided
    frames, the first generation's averages and the last one's collisions is what the
    records hold; the criteria it says fail account for the replicates not navigating."""
    out = small_swarm_sweep
    verdicts, diversity, early, acts = analysed("analyse_swarms.py", out,
                                                tmp_path / "swarms.png")
    for rows in (verdicts, diversity, early, acts):
        assert [r["protocol"] for r in rows] == ["chapter", "gossip", "neighbourhood"]
    for row, verdict in zip(early, verdicts, strict=True):
        assert row["average @10 (range)"] == row["average @20 (range)"] == "-"
        assert row["navigating by 20"] == verdict["navigated at all"]
    for row, verdict in zip(acts, verdicts, strict=True):
        failing = [int(n) for n in row[
            "replicates failing joint / coverage / loops / collisions / metres"].split(" / ")]
        not_navigating = 2 - int(verdict["navigating at the end"].split("/")[0])
        assert len(failing) == 5 and max(failing) <= not_navigating <= sum(failing)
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
        for row in early:
            point = points[f"exp3 [{row['protocol']}] season.seconds=5.0"]
            averages = [a for (a,) in db.execute(
                "SELECT avg(fitness) FROM robots WHERE point = ? AND generation = (SELECT "
                "min(generation) FROM robots) GROUP BY replicate", (point,))]
            assert len(averages) == 2
            assert row["average @1 (range)"] == f"{min(averages):.0f}-{max(averages):.0f}"
        for row in acts:
            point = points[f"exp3 [{row['protocol']}] season.seconds=5.0"]
            last = db.execute("SELECT max(generation) FROM robots").fetchone()[0]
            medians = [float(np.median([c for (c,) in db.execute(
                "SELECT collisions FROM robots WHERE point = ? AND replicate = ? AND "
                "generation = ?", (point, b, last))])) * 12 for b in (0, 1)]
            assert row["collisions a minute"].split()[0] == f"{np.median(medians):.1f}"
    finally:
        db.close()


def isolation_module():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "studies" / "analyse_isolation.py"
    spec = importlib.util.spec_from_file_location("analyse_isolation", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_isolation_by_distance_counts_each_pair_in_its_band():
    """Four robots: two alike side by side, one 3 m off, one 20 m off; the share of
    bits each pair differs in, averaged per band of distance apart."""
    import numpy as np

    isolation = isolation_module()
    bits = np.array([[0, 0, 0, 0], [0, 0, 0, 1], [1, 1, 0, 0], [1, 1, 1, 1]], dtype=np.uint8)
    places = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0], [0.0, 20.0]])
    everyone, by_band, pairs = isolation.differing_by_distance(bits, places)
    # pairs: 01 0.5 m 1/4; 02 3 m 2/4; 12 2.5 m 3/4; 03 20 m 4/4; 13 ~20 m 3/4; 23 ~20.2 m 2/4
    assert isolation.BANDS == (0.0, 1.0, 2.0, 4.0, 8.0, 16.0)
    assert pairs.tolist() == [1, 0, 2, 0, 0, 3]
    assert everyone == pytest.approx((1 + 2 + 3 + 4 + 3 + 2) / 24)
    assert by_band[0] == pytest.approx(0.25) and by_band[2] == pytest.approx(5 / 8)
    assert by_band[5] == pytest.approx(9 / 12)
    assert np.isnan(by_band[1]) and np.isnan(by_band[3])


def test_the_isolation_analysis_reads_replicate_0s_places_and_chromosomes(
        tmp_path, small_swarm_sweep):
    """Only replicate 0's seasons are recorded: a row per protocol and generation shown
    from that replicate, random chromosomes differing in about half their bits in the
    first generation, and the last generation's share over all pairs what the records'
    chromosomes give."""
    import numpy as np

    out = small_swarm_sweep
    (rows,) = analysed("analyse_isolation.py", out, tmp_path / "isolation.png")
    assert [(r["protocol"], r["generation"]) for r in rows] == [
        (p, g) for p in ("chapter", "gossip", "neighbourhood") for g in ("1", "3")]
    assert {r["reps"] for r in rows} == {"1"}
    assert all(35 < float(r["all pairs"].split()[0]) < 65 for r in rows
               if r["generation"] == "1")
    evolvable = exp3_evolvable()
    db = sqlite3.connect(f"file:{out / 'sweep.sqlite'}?mode=ro", uri=True)
    try:
        points = dict(db.execute("SELECT label, point FROM points").fetchall())
        for row in rows:
            if row["generation"] != "3":
                continue
            point = points[f"exp3 [{row['protocol']}] season.seconds=5.0"]
            blobs = db.execute("SELECT chromosome FROM robots WHERE point = ? AND "
                               "replicate = 0 AND generation = 2 ORDER BY robot",
                               (point,)).fetchall()
            bits = np.array([np.frombuffer(b, dtype=np.uint8) for (b,) in blobs])[:, evolvable]
            share = np.mean([(bits[i] != bits[j]).mean() for i in range(6)
                             for j in range(i + 1, 6)])
            assert float(row["all pairs"].split()[0]) == pytest.approx(100 * share, abs=0.05)
    finally:
        db.close()


def test_near_alike_counts_replicates_against_the_farthest_band_all_of_them_reach():
    import numpy as np

    isolation = isolation_module()
    nan = float("nan")
    # all pairs, then the bands 0-1, 1-2, 2-4, 4-8, 8-16, >= 16 m
    shares = [np.array([0.3, 0.1, 0.2, 0.3, 0.4, 0.5, nan]),
              np.array([0.3, 0.4, 0.2, 0.3, 0.4, 0.3, 0.9]),
              np.array([0.3, 0.2, 0.2, 0.3, 0.4, 0.3, 0.1])]
    # against 8-16 m: 0.1 < 0.5, 0.4 > 0.3, 0.2 < 0.3; sign test p = 1 for 2 of 3
    assert isolation.nearer_alike(shares) == "2/3 (p = 1)"
    assert isolation.nearer_alike(shares[1:]) == "1/2 (p = 1)"  # against >= 16 m
    assert isolation.nearer_alike([shares[0]] * 10) == "10/10 (p = 0.002)"
    assert isolation.nearer_alike(shares[:1]) == "1/1"
    assert isolation.median_text(np.array([0.1, nan, 0.3])) == "20.0"
    assert isolation.median_text(np.array([nan])) == "-"


def test_a_population_larger_than_the_most_compared_is_sampled(small_swarm_sweep, monkeypatch):
    """Pairs grow as N^2: beyond MOST_ROBOTS robots a seeded sample is compared, the
    share over all its pairs that of some MOST_ROBOTS of the robots."""
    from itertools import combinations

    import numpy as np

    from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

    isolation = isolation_module()
    monkeypatch.setattr(isolation, "MOST_ROBOTS", 4)
    evolvable = exp3_evolvable()
    sweep = SweepStore.open_readonly(small_swarm_sweep / SWEEP_STORE_NAME)
    try:
        found = isolation.point_isolation(sweep, 0)
        bits, _ = isolation.season_picture(sweep, 0, 0, 2)
    finally:
        sweep.close()
    assert sorted(found) == [1, 3] and all(len(v) == 1 for v in found.values())
    bits = bits[:, evolvable]
    subsets = {float(np.mean([(bits[i] != bits[j]).mean() for i, j in combinations(chosen, 2)]))
               for chosen in combinations(range(6), 4)}
    assert min(abs(found[3][0][0] - share) for share in subsets) < 1e-6  # float32 sums
    everyone = np.mean([(bits[i] != bits[j]).mean() for i, j in combinations(range(6), 2)])
    assert len(subsets) > 1 and abs(found[3][0][0] - everyone) < 0.5
