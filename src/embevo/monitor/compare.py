"""Does one setting differ from another? Per-replicate measures of two experiments, the
difference of their medians with a 95 % bootstrap interval, and a Mann-Whitney p-value
(scipy). Replicates are the unit: each is an independent population."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from embevo.monitor.navigation import first_navigating, navigation
from embevo.monitor.stats import best_drops, curves, first_reaching

RESAMPLES = 9999
"""Bootstrap resamples of each comparison."""
MEASURES = ("final average", "first generation at threshold", "best drops > 100",
            "final navigates (0/1)", "first generation navigating", "final joint coverage %",
            "final coverage %", "final loop share %", "final m/min", "final coll/min")


@dataclass(frozen=True)
class Comparison:
    """A against B on one measure: medians, median(A) - median(B) with its 95 % bootstrap
    interval (percentile method), and the two-sided Mann-Whitney U p-value."""

    measure: str
    median_a: float
    median_b: float
    difference: float
    low: float
    high: float
    p_value: float
    n_a: int
    n_b: int


def _median_difference(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.median(x, axis=axis) - np.median(y, axis=axis)


def compare(measure: str, a: Sequence[float], b: Sequence[float], seed: int = 0) -> Comparison:
    """Compare two samples of one measure (one value per replicate; replicates without
    a value, NaN, leave the sample)."""
    import warnings

    from scipy import stats

    x, y = (np.asarray(v, dtype=float) for v in (a, b))
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if len(x) < 2 or len(y) < 2:
        raise ValueError(f"{measure}: comparing needs at least 2 replicates a side with a "
                         f"value (got {len(x)} and {len(y)})")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        interval = stats.bootstrap((x, y), _median_difference, vectorized=True,
                                   n_resamples=RESAMPLES, confidence_level=0.95,
                                   method="percentile", rng=np.random.default_rng(seed))
        p_value = stats.mannwhitneyu(x, y, alternative="two-sided").pvalue
    low, high = interval.confidence_interval
    return Comparison(measure, float(np.median(x)), float(np.median(y)),
                      float(_median_difference(x, y)), float(low), float(high),
                      float(p_value), len(x), len(y))


def replicate_measures(store, threshold: float) -> dict[str, list[float]]:
    """Per replicate of a run or grid point, each of MEASURES: the final population
    average; the first generation whose average reaches `threshold` (a replicate that
    never does counts as one generation past the end); how often the best robot dropped
    by more than 100; whether the population navigates in the final generation, and the
    first generation it does (never: one past the end); and in the final generation the
    joint coverage, the median robot's coverage, loop share, metres and collisions a
    minute (the navigation verdict's measures)."""
    reps = curves(store)
    if not reps:
        raise ValueError(f"{store.path} holds no finished generation")
    length = min(len(r.average) for r in reps)
    never = length + 1
    last = length - 1
    seen = navigation(store)
    return dict(zip(MEASURES, (
        [float(r.average[last]) for r in reps],
        [float(first_reaching(r.average[:length], threshold) or never) for r in reps],
        [float(best_drops(r.best[:length])) for r in reps],
        [float(n.navigates[last]) for n in seen],
        [float(first_navigating(n.navigates[:length]) or never) for n in seen],
        [100 * float(n.joint_coverage[last]) for n in seen],
        [100 * float(n.coverage[last]) for n in seen],
        [100 * float(n.loop_share[last]) for n in seen],
        [float(n.metres_per_minute[last]) for n in seen],
        [float(n.collisions_per_minute[last]) for n in seen],
    ), strict=True))
