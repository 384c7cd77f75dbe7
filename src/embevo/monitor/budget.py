"""What evolution cost, from the records: robot-minutes of evaluation, and the robots'
own (simulated) time, so that the embedded GA and a central baseline, whose generations
evaluate 6 or 60 individuals, are compared on the same budget.

A generation of an embedded run evaluates its team once: `robots` robot-seasons, and the
robots' clock runs a working season and a mating season. A central baseline's generation
evaluates every individual once, a team of `robots` at a time in an arena of its own:
on one team of real robots its clock runs one working season per team, and the host's
radio sending each robot its chromosome (recorded as the season's mating seconds).
"""

from __future__ import annotations

import numpy as np


def individuals(config: dict) -> int:
    """Robots evaluated per replicate and generation: the team, or the whole population
    of a central baseline."""
    central = config.get("central")
    return int(central["population"] if central else config["population"]["robots"])


def teams(config: dict) -> int:
    """Working seasons a generation needs on one team of robots."""
    return individuals(config) // int(config["population"]["robots"])


def robot_minutes(config: dict, generations: float) -> float:
    """Robot-minutes of evaluation spent by `generations` generations."""
    return generations * individuals(config) * float(config["season"]["seconds"]) / 60.0


def generations_within(config: dict, minutes: float) -> int:
    """Whole generations that `minutes` robot-minutes of evaluation pay for."""
    return int(minutes // robot_minutes(config, 1) + 1e-9)


def robots_clock(config: dict, mating_seconds: np.ndarray) -> np.ndarray:
    """The robots' simulated seconds at the end of each generation, given each
    generation's recorded mating seconds (NaN counted as none)."""
    season = teams(config) * float(config["season"]["seconds"])
    return np.cumsum(season + np.nan_to_num(np.asarray(mating_seconds, dtype=float)))
