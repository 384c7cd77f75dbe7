"""The observer's verdict: does a replicate's population navigate in a generation?

Fitness is what a robot's supervisor believes; navigation is what an observer sees. A
population navigates when, over its live robots, the robots between them cover the arena
(joint coverage), the median robot covers some of it itself (coverage), does not go
round in small circles most of the time (loop share), hardly collides and drives
(collisions and metres a minute of the median robot). The thresholds are the config's
`[navigation]` section; their defaults come from the hand-designed controller
(docs/reproduction.md). A robot circling on TRL in open space, the exploit of the
chapter's literal rules, fails on coverage and loops whatever its fitness.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

DEFAULT_THRESHOLDS = {"joint_coverage": 0.20, "coverage": 0.03, "loop_share": 0.50,
                      "collisions_per_minute": 2.0, "metres_per_minute": 4.6}
"""The `[navigation]` defaults, for records written before embevo stored the section."""


@dataclass(frozen=True)
class Navigation:
    """Per generation of one replicate, over its live robots: the median robot's
    coverage, loop share, collisions and metres a minute; the joint coverage; and whether
    the population navigates by the thresholds."""

    coverage: np.ndarray
    loop_share: np.ndarray
    collisions_per_minute: np.ndarray
    metres_per_minute: np.ndarray
    joint_coverage: np.ndarray
    navigates: np.ndarray


def thresholds_of(config: dict) -> dict[str, float]:
    """The verdict's thresholds of a stored config (the defaults where it has none)."""
    return {**DEFAULT_THRESHOLDS, **config.get("navigation", {})}


def _median(table: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(table, axis=1) if table.size else np.zeros(len(table))


def replicate_navigation(store, replicate: int) -> Navigation:
    """The verdict for each generation of one replicate of a run store (or of one grid
    point of a sweep). A measure the records lack (written before embevo recorded
    exploration, or a season shorter than a loop window) is NaN and fails the verdict."""
    config = store.config_data()
    minutes = float(config["season"]["seconds"]) / 60.0
    limits = thresholds_of(config)
    with store.snapshot():
        coverage = _median(store.per_robot(replicate, "coverage"))
        loops = _median(store.per_robot(replicate, "loop_share"))
        collisions = _median(store.per_robot(replicate, "collisions")) / minutes
        metres = _median(store.per_robot(replicate, "distance")) / minutes
        series = store.per_season(replicate, "joint_coverage")
    generations = len(coverage)
    joint = np.full(generations, np.nan)
    series = series[:generations]
    joint[:len(series)] = series
    seen = Navigation(coverage, loops, collisions, metres, joint,
                      np.zeros(generations, dtype=bool))
    met = criteria_met(seen, limits)
    return replace(seen, navigates=np.logical_and.reduce([*met.values()]))


def criteria_met(seen: Navigation, limits: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Per generation, whether the population meets each of the verdict's criteria (a
    missing measure fails): what a population that does not navigate lacks."""
    with np.errstate(invalid="ignore"):
        return {"joint_coverage": seen.joint_coverage >= limits["joint_coverage"],
                "coverage": seen.coverage >= limits["coverage"],
                "loop_share": seen.loop_share <= limits["loop_share"],
                "collisions_per_minute":
                    seen.collisions_per_minute <= limits["collisions_per_minute"],
                "metres_per_minute": seen.metres_per_minute >= limits["metres_per_minute"]}


def navigation(store) -> list[Navigation]:
    """The verdict of every replicate of a run store or grid point."""
    return [replicate_navigation(store, b) for b in store.replicates()]


def first_navigating(verdict: np.ndarray) -> int | None:
    """The first generation (1-based) in which the population navigates."""
    hits = np.nonzero(verdict)[0]
    return int(hits[0]) + 1 if len(hits) else None
