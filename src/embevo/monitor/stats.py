"""Statistics over the replicates of an experiment, for the report and the figures.

Only live robots count: a dead robot's supervisor scores nobody, so a generation whose
robots are all dead has no average (NaN) and never reaches a threshold.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from embevo.fitness import resolve_rules
from embevo.monitor.navigation import Navigation, navigation
from embevo.monitor.records import COMMAND_COLUMNS
from embevo.monitor.store import Store

CHECKPOINTS = (1, 30, 60, 120)
"""The generations the report shows (with the last one, when it is none of these)."""
DROP = 100


@dataclass(frozen=True)
class ReplicateCurves:
    """Per generation (rows) of one replicate: population average and best robot."""

    average: np.ndarray
    best: np.ndarray


def population_curves(fitness: np.ndarray) -> ReplicateCurves:
    """Average and best of a (generations, robots) fitness array with NaN for the dead."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return ReplicateCurves(np.nanmean(fitness, axis=1), np.nanmax(fitness, axis=1))


def curves(store: Store) -> list[ReplicateCurves]:
    return [population_curves(store.fitness(b)) for b in store.replicates()]


@dataclass(frozen=True)
class ReplicateBehaviour:
    """Per generation of one replicate, means over its live robots: metres travelled a
    minute, collisions a minute, and the share of control periods under FF."""

    distance_per_minute: np.ndarray
    collisions_per_minute: np.ndarray
    ff_share: np.ndarray


def behaviour(store: Store) -> list[ReplicateBehaviour]:
    """What the robots did, per replicate: what shows whether a fitness is earned."""
    minutes = float(store.config_data()["season"]["seconds"]) / 60.0
    out = []
    for b in store.replicates():
        steps = [store.per_robot(b, column) for column in COMMAND_COLUMNS]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            share = np.nanmean(steps[0] / np.sum(steps, axis=0), axis=1)
            out.append(ReplicateBehaviour(
                np.nanmean(store.per_robot(b, "distance"), axis=1) / minutes,
                np.nanmean(store.per_robot(b, "collisions"), axis=1) / minutes, share))
    return out


def first_reaching(average: np.ndarray, threshold: float) -> int | None:
    """The first generation (1-based) whose population average reaches `threshold`."""
    hits = np.nonzero(average >= threshold)[0]
    return int(hits[0]) + 1 if len(hits) else None


def best_drops(best: np.ndarray, drop: float = DROP) -> int:
    """How often the best robot's fitness falls by more than `drop` between generations."""
    return int(np.sum(best[:-1] - best[1:] > drop))


def median_iqr(values: list[float]) -> tuple[float, float, float]:
    """(median, first quartile, third quartile) of the finite values (NaN if none)."""
    finite = [v for v in values if np.isfinite(v)]
    if not finite:
        return float("nan"), float("nan"), float("nan")
    q1, median, q3 = np.percentile(finite, [25, 50, 75])
    return float(median), float(q1), float(q3)


Stat = tuple[float, float, float]
"""(median, first quartile, third quartile) over replicates."""


@dataclass(frozen=True)
class Checkpoint:
    """One generation of an experiment, median [IQR] over replicates: fitness (population
    average, best robot), what the robots did (metres and collisions a minute and FF
    share, means over live robots), what the observer saw (coverage and loop share of
    the median robot, joint coverage) and in how many replicates the population
    navigates."""

    generation: int
    average: Stat
    best: Stat
    metres_per_minute: Stat
    collisions_per_minute: Stat
    ff_share: Stat
    coverage: Stat
    loop_share: Stat
    joint_coverage: Stat
    navigating: int


@dataclass(frozen=True)
class ExperimentSummary:
    """What the report shows of one experiment: its checkpoint generations, the first
    generation whose average reaches the threshold (median, and in how many replicates),
    and the best robot's drops."""

    name: str
    replicates: int
    generations: int
    checkpoints: list[Checkpoint]
    first_reach: tuple[float | None, int]
    drops: Stat
    drops_per_100: float


def report_generations(generations: int) -> list[int]:
    """The checkpoint generations a run of `generations` generations has, and its last."""
    shown = [g for g in CHECKPOINTS if g <= generations]
    return shown if generations in shown else [*shown, generations]


def checkpoint(g: int, reps: list[ReplicateCurves], acts: list[ReplicateBehaviour],
               seen: list[Navigation]) -> Checkpoint:
    """Generation g (1-based) of an experiment's replicates."""
    i = g - 1
    return Checkpoint(
        g, median_iqr([r.average[i] for r in reps]), median_iqr([r.best[i] for r in reps]),
        *(median_iqr([getattr(a, key)[i] for a in acts])
          for key in ("distance_per_minute", "collisions_per_minute", "ff_share")),
        *(median_iqr([getattr(n, key)[i] for n in seen])
          for key in ("coverage", "loop_share", "joint_coverage")),
        int(sum(bool(n.navigates[i]) for n in seen)))


def summarise(name: str, store: Store, threshold: float = 4500.0) -> ExperimentSummary:
    """Median and IQR over replicates of what the report shows."""
    reps = curves(store)
    if not reps:
        raise ValueError(f"{store.path} holds no finished generation")
    generations = min(len(r.average) for r in reps)
    acts, seen = behaviour(store), navigation(store)
    reached = [first_reaching(r.average[:generations], threshold) for r in reps]
    hits = [x for x in reached if x is not None]
    drops = [best_drops(r.best[:generations]) for r in reps]
    return ExperimentSummary(
        name, len(reps), generations,
        [checkpoint(g, reps, acts, seen) for g in report_generations(generations)],
        (float(np.median(hits)) if hits else None, len(hits)),
        median_iqr(drops), 100.0 * float(np.mean(drops)) / max(1, generations - 1))


NEAR_MAXIMUM = 0.75
"""Share of the way from a season's starting score to the rules' maximum that counts as
near the maximum (the chapter's 4500 of 4096..4696 is 67 %)."""
STILL = 1.0
"""Metres a minute under which a robot has hardly moved."""


CIRCLING = 0.5
"""Loop share of the median robot above which a population goes round in circles."""


def rules_maximum(config: dict) -> int:
    """The best score the run's fitness rules allow in one working season."""
    return resolve_rules(**config["fitness"]).maximum(config["season"]["seconds"])


def goal_of(config: dict) -> float:
    """The population average the run's rules call near the maximum (the chapter's 4500
    for its rules; the same share of the way for any other rule set)."""
    return resolve_rules(**config["fitness"]).goal(config["season"]["seconds"])


def movement_warning(store: Store) -> str | None:
    """A warning when the last generation scores near the maximum while its robots barely
    move, or while they go round in circles: the fitness rules are being exploited, not
    navigation learned."""
    config = store.config_data()
    reps, acts = curves(store), behaviour(store)
    if not reps or not len(reps[0].average):
        return None
    rules = resolve_rules(**config["fitness"])
    top = rules.maximum(config["season"]["seconds"])
    near = rules.initial + NEAR_MAXIMUM * (top - rules.initial)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        average = float(np.nanmedian([r.average[-1] for r in reps]))
        moved = float(np.nanmedian([a.distance_per_minute[-1] for a in acts]))
        seen = navigation(store)
        looping = float(np.nanmedian([n.loop_share[-1] for n in seen]))
        covered = float(np.nanmedian([n.coverage[-1] for n in seen]))
    if average < near:
        return None
    if moved < STILL:
        return (f"high fitness without movement: the last generation averages {average:.0f} "
                f"of at most {top} while its robots travel {moved:.2f} m a minute; check the "
                "fitness rules")
    if looping > CIRCLING:
        return (f"high fitness while circling (loop share {100 * looping:.0f} %): the last "
                f"generation averages {average:.0f} of at most {top} while the median robot "
                f"goes round in small circles and covers {100 * covered:.1f} % of the arena; "
                "check the fitness rules")
    return None


def percent(share: float) -> str:
    """A share as a percentage: one decimal, or two significant digits below 0.1 % (a
    robot's coverage of an arena a thousand times the chapter's is a few thousandths of
    a percent, which one decimal would show as 0.0)."""
    value = 100 * share
    return f"{value:.1f} %" if not 0 < abs(value) < 0.1 else f"{value:.2g} %"


def behaviour_summary(store: Store) -> str:
    """One line on what the robots of the last generation did, as an observer judges it:
    in how many replicates the population navigates, and (medians over replicates) the
    joint coverage and the median robot's coverage, loop share, metres and collisions a
    minute."""
    seen = navigation(store)
    if not seen or not len(seen[0].navigates):
        return "no finished generation"
    g = min(len(n.navigates) for n in seen) - 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)

        def median(key: str) -> float:
            return float(np.nanmedian([getattr(n, key)[g] for n in seen]))

        return (f"generation {g + 1}: the population navigates in "
                f"{sum(bool(n.navigates[g]) for n in seen)} of {len(seen)} replicate(s); "
                f"joint coverage {100 * median('joint_coverage'):.0f} %, median robot: "
                f"coverage {percent(median('coverage'))}, loops "
                f"{100 * median('loop_share'):.0f} % of the time, "
                f"{median('metres_per_minute'):.1f} m and "
                f"{median('collisions_per_minute'):.1f} collisions a minute")
