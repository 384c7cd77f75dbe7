"""The figures hold what they say (axes, series, labels), importing them changes no one's
matplotlib backend, and dead robots count in no average, best or threshold."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run
from embevo.monitor.navigation import navigation
from embevo.monitor.plots import (
    average_best_plot,
    avrn_plot,
    behaviour_plot,
    experiment_figures,
    robots_plot,
)
from embevo.monitor.records import COMMAND_COLUMNS
from embevo.monitor.stats import behaviour, curves, movement_warning, summarise
from embevo.monitor.store import STORE_NAME, Store
from tests.kits.commands import embevo, markdown_tables


def small(generations=3, replicates=2, **sections):
    data = load_config("exp1").model_dump(mode="json")
    data["experiment"].update(generations=generations, replicates=replicates)
    data["season"]["seconds"] = 5.0
    for section, values in sections.items():
        data[section].update(values)
    return parse_config(data)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    run = Run.start(small(), tmp_path_factory.mktemp("plots") / "run")
    run.run()
    yield run.store
    run.close()


def test_the_robots_figure_has_a_line_per_robot_and_the_average(finished):
    axes = robots_plot(finished, "exp1").axes[0]
    labels = [line.get_label() for line in axes.get_lines()]
    assert labels == [f"Robot{r}" for r in range(1, 7)] + ["PopAv", "maximum 4146"]
    fitness = finished.fitness(0)
    for r, line in enumerate(axes.get_lines()[:6]):
        assert list(line.get_xdata()) == [1, 2, 3]
        assert np.array_equal(line.get_ydata(), fitness[:, r])
    assert np.allclose(axes.get_lines()[6].get_ydata(), fitness.mean(axis=1))
    assert (axes.get_xlabel(), axes.get_ylabel()) == ("generation", "fitness")
    assert axes.get_title() == "exp1: replicate 0"


def test_the_average_best_figure_has_medians_and_interquartile_bands(finished):
    axes = average_best_plot(finished, "exp1").axes[0]
    labels = [line.get_label() for line in axes.get_lines()]
    assert labels == ["Average (median of 2)", "BestRob (median of 2)"]
    bands = [c for c in axes.collections if isinstance(c, PolyCollection)]
    assert [b.get_label() for b in bands] == ["Average interquartile range",
                                             "BestRob interquartile range"]
    reps = curves(finished)
    median = np.median(np.stack([r.average for r in reps]), axis=0)
    assert np.allclose(axes.get_lines()[0].get_ydata(), median)


def test_importing_the_figures_leaves_the_backend_alone():
    code = ("import matplotlib; import embevo.monitor.plots, embevo.cli; "
            "print(matplotlib.get_backend())")
    env = {**os.environ, "MPLBACKEND": "svg"}
    found = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True)
    assert found.stdout.strip() == "svg"


def test_dead_robots_count_in_no_average_best_or_threshold(tmp_path):
    everyone = [{"robot": r, "generation": 0} for r in range(1, 7)]
    run = Run.start(small(replicates=1, faults={"dead": everyone}), tmp_path / "dead")
    run.run()
    summary = summarise("dead", run.store, threshold=4500)
    assert summary.first_reach == (None, 0)
    assert np.isnan(curves(run.store)[0].average).all()
    run.close()
    outcome = embevo("report", tmp_path / "dead", "--markdown")
    assert outcome.code == 0
    assert "never (0/1)" in outcome.out


def test_one_dead_robot_leaves_the_average_of_the_others(tmp_path):
    run = Run.start(small(replicates=1, faults={"dead": [{"robot": 2, "generation": 1}]}),
                    tmp_path / "one")
    run.run()
    rows = run.store.robot_rows()
    run.close()
    fitness = np.array([[r[3] for r in rows if r[1] == g] for g in range(3)], dtype=float)
    store = Store.open_readonly(tmp_path / "one" / STORE_NAME)
    got = curves(store)[0]
    store.close()
    assert got.average[0] == fitness[0].mean()
    for g in (1, 2):
        live = np.delete(fitness[g], 1)
        assert got.average[g] == live.mean() and got.best[g] == live.max()


def test_the_robots_figure_shows_the_maximum_and_a_caption(finished):
    figure = robots_plot(finished, "exp1")
    axes = figure.axes[0]
    (maximum,) = [line for line in axes.get_lines() if line.get_label().startswith("maximum")]
    assert maximum.get_label() == "maximum 4146" and set(maximum.get_ydata()) == {4146}  # 5 s
    (text,) = figure.texts
    assert text.get_text() == ("preset exp1 | selection elitist | mutation rate 0.03 | "
                               "rules chapter-exp1-embevo | seed 1")


def test_the_behaviour_figure_has_what_the_robots_did_and_what_an_observer_saw(finished):
    figure = behaviour_plot(finished, "exp1")
    assert [a.get_ylabel() for a in figure.axes] == [
        "distance (m / min)", "collisions / min", "FF share", "coverage", "loop share",
        "navigating (% of reps)"]
    acts, seen = behaviour(finished), navigation(finished)
    panels = [("distance_per_minute",), ("collisions_per_minute",), ("ff_share",),
              ("coverage", "joint_coverage"), ("loop_share",)]
    for axes, keys in zip(figure.axes, panels, strict=False):
        lines = [line for line in axes.get_lines() if line.get_linestyle() != "--"]
        assert len(lines) == len(keys)
        for line, key in zip(lines, keys, strict=True):
            source = acts if hasattr(acts[0], key) else seen
            median = np.nanmedian(np.stack([getattr(a, key) for a in source]), axis=0)
            np.testing.assert_allclose(line.get_ydata(), median, equal_nan=True)
        assert len(axes.collections) == len(keys)  # an interquartile band each
    dashed = {a.get_ylabel(): sorted(line.get_ydata()[0] for line in a.get_lines()
                                     if line.get_linestyle() == "--") for a in figure.axes}
    assert dashed["coverage"] == [0.03, 0.2] and dashed["loop share"] == [0.5]
    assert dashed["distance (m / min)"] == []
    (navigating,) = figure.axes[-1].get_lines()
    share = np.mean([n.navigates for n in seen], axis=0)
    np.testing.assert_allclose(navigating.get_ydata(), 100 * share)


def test_inheritance_runs_get_the_avrn_figure(tmp_path):
    config = small(replicates=1, evolution={"selection": "inheritance"})
    run = Run.start(config, tmp_path / "inh")
    run.run()
    paths = experiment_figures(run.store, tmp_path / "figs", "inh")
    axes = avrn_plot(run.store, "inh").axes[0]
    scores = run.store.per_robot(0, "score")
    run.close()
    assert (tmp_path / "figs" / "avrn-robots.png") in paths
    assert [line.get_label() for line in axes.get_lines()] == [f"AvR{r}" for r in range(1, 7)]
    assert np.array_equal(axes.get_lines()[2].get_ydata(), scores[:, 2])


def test_command_shares_and_distance_equal_the_recorded_trajectory(tmp_path):
    """Record every step: the steps under each command and the distance in the robots
    table are what the trajectory shows."""
    config = small(generations=2, replicates=1, record={"trajectory_every": 1})
    run = Run.start(config, tmp_path / "traced")
    run.run()
    store = run.store
    steps = {c: store.per_robot(0, c) for c in COMMAND_COLUMNS}
    distance = store.per_robot(0, "distance")
    first, second = store.trajectory(0, 0)[1], store.trajectory(0, 1)[1]
    run.close()
    for g, traced in ((0, first), (1, second)):
        for r in range(6):
            counts = np.bincount(traced["command"][:, r], minlength=8)
            assert [steps[c][g, r] for c in COMMAND_COLUMNS] == list(counts)
    path = np.concatenate([first["pose"][-1:, :, :2], second["pose"][:, :, :2]]).astype(float)
    travelled = np.hypot(*np.diff(path, axis=0).transpose(2, 0, 1)).sum(axis=0)
    assert np.allclose(travelled, distance[1], rtol=1e-3, atol=1e-3)


def test_a_high_score_without_movement_is_warned_about():
    class Still:
        """Six robots scoring the maximum of 5 s seasons, travelling 0.6 m a minute."""

        path = "still"

        def config_data(self):
            return small().model_dump(mode="json")

        def replicates(self):
            return [0]

        def fitness(self, replicate):
            return np.full((3, 6), 4146.0)

        def per_robot(self, replicate, column):
            return np.full((3, 6), {"distance": 0.05, "steps_FF": 10.0, "coverage": 0.002,
                                    "loop_share": 0.0}.get(column, 100.0))

        def per_season(self, replicate, column):
            return np.full(3, 0.01)

        def snapshot(self):
            return contextlib.nullcontext()

    assert "high fitness without movement" in movement_warning(Still())

    class Moving(Still):
        """Driving 72 m a minute (6 m in 5 s), in few loops."""

        def per_robot(self, replicate, column):
            return np.full((3, 6), {"distance": 6.0, "coverage": 0.05,
                                    "loop_share": 0.25}.get(column, 100.0))

    assert movement_warning(Moving()) is None

    class Circling(Moving):
        """Driving as fast, but every loop window a loop."""

        def per_robot(self, replicate, column):
            return np.full((3, 6), {"distance": 6.0, "coverage": 0.02,
                                    "loop_share": 1.0}.get(column, 100.0))

    warning = movement_warning(Circling())
    assert "high fitness while circling (loop share 100 %)" in warning
    assert "covers 2.0 %" in warning


def test_the_report_shows_what_the_robots_did(tmp_path):
    run = Run.start(small(generations=30, replicates=3), tmp_path / "r30")
    run.run()
    acts, seen = behaviour(run.store), navigation(run.store)
    run.close()
    outcome = embevo("report", tmp_path / "r30", "--markdown")
    assert outcome.code == 0, outcome.err
    checkpoints, _ = markdown_tables(outcome.out)
    assert [row["gen"] for row in checkpoints] == ["1", "30"]  # 60 and 120 not reached
    cells = checkpoints[1]

    def cell(values, digits, scale=1.0):
        q1, median, q3 = np.percentile([v * scale for v in values], [25, 50, 75])
        return f"{median:.{digits}f} [{q1:.{digits}f}, {q3:.{digits}f}]"

    assert cells["m/min"] == cell([a.distance_per_minute[29] for a in acts], 1)
    assert cells["coll/min"] == cell([a.collisions_per_minute[29] for a in acts], 1)
    assert cells["FF %"] == cell([a.ff_share[29] for a in acts], 0, 100)
    assert cells["coverage %"] == cell([n.coverage[29] for n in seen], 1, 100)
    assert cells["loops %"] == cell([n.loop_share[29] for n in seen], 0, 100)
    assert cells["joint %"] == cell([n.joint_coverage[29] for n in seen], 0, 100)
    assert cells["navigating"] == f"{sum(bool(n.navigates[29]) for n in seen)}/3"
