"""Statistics over the replicates of an experiment, for the report and the figures.

Only live robots count: a dead robot's supervisor scores nobody, so a generation whose
robots are all dead has no average (NaN) and never reaches a threshold.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from embevo.monitor.store import Store

CHECKPOINTS = (30, 60, 120)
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


@dataclass(frozen=True)
class ExperimentSummary:
    name: str
    replicates: int
    generations: int
    at: dict[int, tuple[tuple[float, float, float], tuple[float, float, float]] | None]
    first_reach: tuple[float | None, int]
    drops: tuple[float, float, float]
    drops_per_100: float


def summarise(name: str, store: Store, threshold: float = 4500.0) -> ExperimentSummary:
    """Median and IQR over replicates of what the report shows."""
    reps = curves(store)
    if not reps:
        raise ValueError(f"{store.path} holds no finished generation")
    generations = min(len(r.average) for r in reps)
    at: dict = {}
    for g in CHECKPOINTS:
        at[g] = None if generations < g else (
            median_iqr([r.average[g - 1] for r in reps]),
            median_iqr([r.best[g - 1] for r in reps]))
    reached = [first_reaching(r.average[:generations], threshold) for r in reps]
    hits = [x for x in reached if x is not None]
    drops = [best_drops(r.best[:generations]) for r in reps]
    return ExperimentSummary(
        name, len(reps), generations, at,
        (float(np.median(hits)) if hits else None, len(hits)),
        median_iqr(drops), 100.0 * float(np.mean(drops)) / max(1, generations - 1))
