"""The figures hold what they say (axes, series, labels), importing them changes no one's
matplotlib backend, and dead robots count in no average, best or threshold."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run
from embevo.monitor.plots import average_best_plot, robots_plot
from embevo.monitor.stats import curves, summarise
from embevo.monitor.store import STORE_NAME, Store
from tests.clikit import embevo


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
    assert labels == [f"Robot{r}" for r in range(1, 7)] + ["PopAv"]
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
