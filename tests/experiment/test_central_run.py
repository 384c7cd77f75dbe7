"""Central baseline runs (experiment/central_run.py): the embedded run's world and records,
determinism and resume, and their refusals."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.experiment.central_run import CentralRun
from embevo.experiment.config import ConfigError, load_config, parse_config
from embevo.experiment.runner import Run, RunError
from embevo.experiment.sweep import run_task
from embevo.monitor.dashboard import views
from embevo.monitor.navigation import navigation
from embevo.monitor.store import STORE_NAME, Store
from tests.kits.commands import assert_refused, embevo, markdown_tables
from tests.kits.runs import killed_and_resumed, records, run_to_end


def small(name: str, generations: int = 3, seconds: float = 10.0, **experiment) -> dict:
    data = load_config(name).model_dump(mode="json")
    data["experiment"].update({"generations": generations, **experiment})
    data["season"]["seconds"] = seconds
    return data


def test_a_baseline_of_one_team_plays_the_embedded_runs_first_season(tmp_path):
    """Same seed: the six individuals of central-deap-6 start as exp3's robots and play in
    exp3's arena, so their first season is the same season, robot for robot."""
    for name in ("exp3", "central-deap-6"):
        run_to_end(parse_config(small(name, generations=1, seconds=20.0)), tmp_path / name)
    embedded, central = (records(tmp_path / name)[0] for name in ("exp3", "central-deap-6"))
    assert len(embedded) == len(central) == 6
    for a, b in zip(embedded, central, strict=True):
        assert a[:5] == b[:5] and a[7] == b[7] and a[9:] == b[9:]
    assert records(tmp_path / "exp3")[3] == records(tmp_path / "central-deap-6")[3]


def test_a_population_of_sixty_is_recorded_whole_and_judged_like_a_team(tmp_path):
    config = parse_config(small("central-chapter-60", generations=2, seconds=5.0,
                                replicates=2))
    out = tmp_path / "run"
    run_to_end(config, out)
    robots, frames, seasons, trajectories = records(out)
    assert len(robots) == 2 * 2 * 60 and frames == []
    assert {r[5] for r in robots} == {"survive", "mate"}
    assert all(1 <= r[6] <= 60 for r in robots)
    assert [len(r[8]) for r in robots] == [222] * len(robots)  # masks: back-mutation kept
    upload = seasons[0][2]
    assert upload == pytest.approx(60 * 0.458, rel=0.05) and all(s[3] == 60 for s in seasons)
    assert all(0 < s[7] < 1 for s in seasons)
    assert [(t[0], t[1]) for t in trajectories] == [(0, 0), (0, 1)]
    store = Store.open_readonly(out / STORE_NAME)
    try:
        seen = navigation(store)
        assert len(seen) == 2 and all(len(n.navigates) == 2 for n in seen)
        assert np.allclose(seen[0].joint_coverage, [s[7] for s in seasons if s[0] == 0])
    finally:
        store.close()


def test_a_killed_baseline_resumes_to_the_records_of_one_that_ran_through(tmp_path):
    config = parse_config(small("central-chapter-60", generations=4, seconds=5.0))
    run_to_end(config, tmp_path / "through")
    resumed = killed_and_resumed(config, tmp_path / "killed", 2)
    assert isinstance(resumed, CentralRun)
    assert records(tmp_path / "killed") == records(tmp_path / "through")


def test_a_sweep_task_runs_a_baseline_as_it_runs_a_preset(tmp_path):
    data = small("central-deap-60", generations=2, seconds=5.0, replicates=2)
    rows = run_task(data, [1])
    run_to_end(parse_config({**data, "experiment": {**data["experiment"], "replicates": 2}}),
               tmp_path / "run")
    alone = [r for r in records(tmp_path / "run")[0] if r[0] == 1]
    assert rows["robots"] == alone


def test_the_wrong_kind_of_run_is_refused_by_name(tmp_path):
    with pytest.raises(RunError, match="central-deap-6 is a central baseline"):
        Run.start(parse_config(small("central-deap-6")), tmp_path / "a")
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize("change, message", [
    ({"population": 50}, "central.population: 50 individuals do not make whole teams"),
    ({"elite": 6, "population": 6}, "central.elite: 6 of 6 individuals"),
    ({"tournament_size": 7, "population": 6}, "central.tournament_size: 7 is more than"),
    ({"operators": "pso"}, "central.operators: Input should be 'deap' or 'chapter'"),
    ({"crossover_rate": 1.5}, "central.crossover_rate"),
    ({"teams": 3}, "unknown key 'central.teams'; allowed here: population, operators"),
])
def test_a_bad_central_section_names_its_field(change, message):
    data = small("central-deap-60")
    data["central"].update(change)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        parse_config(data)


def test_a_baseline_with_dead_robots_or_a_random_walk_is_refused():
    data = small("central-deap-6")
    with pytest.raises(ConfigError, match="faults.dead: a central baseline"):
        parse_config({**data, "faults": {"dead": [{"robot": 1, "generation": 0}]}})
    with pytest.raises(ConfigError, match="population.controller: a central baseline"):
        parse_config({**data, "population": {**data["population"],
                                             "controller": "random-walk"}})


@pytest.fixture(scope="module")
def two_kinds(tmp_path_factory):
    """An embedded run and a central one of 60, three replicates each, as folders."""
    folder = tmp_path_factory.mktemp("kinds")
    for name, generations in (("exp3", 4), ("central-deap-60", 2)):
        data = small(name, generations=generations, seconds=5.0, replicates=3)
        run_to_end(parse_config(data), folder / name)
    return folder


def test_report_compares_a_baseline_with_the_embedded_run(two_kinds):
    outcome = embevo("report", two_kinds / "exp3", two_kinds / "central-deap-60", "--compare",
                     two_kinds / "central-deap-60", two_kinds / "exp3", "--markdown")
    assert outcome.code == 0, outcome.err
    assert "A: central-deap-60\nB: exp3" in outcome.out
    rows = {r["measure"]: r for r in markdown_tables(outcome.out)[0]}
    assert rows["final average"]["reps A/B"] == "3/3"
    report = embevo("report", two_kinds / "central-deap-60", "--csv")
    assert report.code == 0 and report.out.count("\ncentral-deap-60,3,2,") == 2


def test_the_dashboard_shows_sixty_individuals_and_a_team_of_six(two_kinds):
    store = Store.open_readonly(two_kinds / "central-deap-60" / STORE_NAME)
    try:
        summary = views.run_summary(store)
        page = views.generations(store, 1)
        fitness = store.fitness(1)
    finally:
        store.close()
    assert (summary["robots"], summary["arena_robots"]) == (60, 6)
    assert np.array_equal(np.array(page["fitness"], dtype=float).T, fitness)
    assert fitness.shape == (2, 60)


def test_a_baseline_refuses_robot_processes_in_one_line(tmp_path):
    assert_refused(embevo("run", "central-deap-6", "--processes", "--out", tmp_path / "p"),
                   contains="a central baseline")
    assert not (tmp_path / "p").exists()


def test_the_baselines_study_and_its_analysis_run_and_agree_with_the_records(tmp_path):
    """studies/baselines.toml made small (2 replicates, 5 s seasons, a verdict lenient
    enough for such seasons to pass now and then): the analysis prints the
    time-to-navigation table and one table per budget, a row per method, and its counts
    are the records' verdicts."""
    import subprocess
    import sys
    from pathlib import Path

    from embevo.monitor.budget import generations_within
    from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "sweep"
    lenient = ("navigation.joint_coverage=0.05", "navigation.coverage=0.01",
               "navigation.metres_per_minute=2.0", "navigation.collisions_per_minute=12.0")
    grid = [arg for value in ("season.seconds=5.0", *lenient) for arg in ("--grid", value)]
    done = embevo("sweep", root / "studies" / "baselines.toml", "--replicates", "2", *grid,
                  "--workers", "1", "--out", out)
    assert done.code == 0, done.err
    figure = tmp_path / "figure" / "baselines.png"
    printed = subprocess.run([sys.executable, root / "studies" / "analyse_baselines.py", out,
                              "--figure", figure], capture_output=True, text=True,
                             check=True).stdout
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tables = markdown_tables(printed)
    assert len(tables) == 4 and all(len(t) == 5 for t in tables)
    first = {row["method"]: row for row in tables[0]}
    assert set(first) == {"exp3", "central-deap-6", "central-chapter-6", "central-deap-60",
                          "central-chapter-60"}
    sweep = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
    try:
        for point in sweep.points():
            view = sweep.view(point.point)
            config, seen = view.config_data(), navigation(view)
            spent = 480 * 6 * 5.0 / 60
            counts = [sum(bool(n.navigates[:generations_within(config, share * spent)].any())
                          for n in seen) for share in (0.25, 0.5, 1.0)]
            row = first[point.label.split(" [")[0]]
            assert row[next(k for k in row if k.startswith("navigated within"))] == \
                " / ".join(map(str, counts))
    finally:
        sweep.close()
    assert any(row[next(k for k in row if k.startswith("navigated within"))] != "0 / 0 / 0"
               for row in first.values())
