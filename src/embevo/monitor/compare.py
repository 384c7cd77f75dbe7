"""Does one setting differ from another? Per-replicate measures of two experiments, the
difference of their medians with a 95 % bootstrap interval, and a Mann-Whitney p-value
(scipy). Replicates are the unit: each is an independent population."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from embevo.monitor.stats import best_drops, curves, first_reaching

RESAMPLES = 9999
"""Bootstrap resamples of each comparison."""
MEASURES = ("final average", "first generation at threshold", "best drops > 100")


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
    """Compare two samples of one measure (one value per replicate)."""
    from scipy import stats

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(x) < 2 or len(y) < 2:
        raise ValueError(f"{measure}: comparing needs at least 2 replicates a side "
                         f"(got {len(x)} and {len(y)})")
    interval = stats.bootstrap((x, y), _median_difference, vectorized=True,
                               n_resamples=RESAMPLES, confidence_level=0.95,
                               method="percentile", rng=np.random.default_rng(seed))
    p_value = stats.mannwhitneyu(x, y, alternative="two-sided").pvalue
    low, high = interval.confidence_interval
    return Comparison(measure, float(np.median(x)), float(np.median(y)),
                      float(_median_difference(x, y)), float(low), float(high),
                      float(p_value), len(x), len(y))


def replicate_measures(store, threshold: float) -> dict[str, list[float]]:
    """Per replicate of a run or grid point: the final population average, the first
    generation whose average reaches `threshold` (a replicate that never does counts as
    one generation past the end), and how often the best robot dropped by more than 100."""
    reps = curves(store)
    if not reps:
        raise ValueError(f"{store.path} holds no finished generation")
    length = min(len(r.average) for r in reps)
    never = length + 1
    return {
        MEASURES[0]: [float(r.average[length - 1]) for r in reps],
        MEASURES[1]: [float(first_reaching(r.average[:length], threshold) or never)
                      for r in reps],
        MEASURES[2]: [float(best_drops(r.best[:length])) for r in reps],
    }
