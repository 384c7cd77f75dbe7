"""Partner selection strategies (sections 2.5, 4.1-4.3) as breeding plans.

A strategy has two parts. `score` is what a robot body computes from its own fitness
history and shouts in its mating call (its fitness, or for inheritance the mean of its
last K generations). `plan` maps a generation's fitness values and scores to an explicit
breeding plan: for each robot, survive unchanged, mate with a partner (crossover then
mutation), or become a mutated copy of a partner. Positions in the arrays are robots;
`plan_by_id` says the same in robot ids. Ties go to the lowest position, so that every
robot computing the plan from the same calls reaches the same plan.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from types import MappingProxyType

import numpy as np

from embevo.seeding import generator


class RoleKind(StrEnum):
    """What a robot does in a mating season: survives as it is, mates with a partner,
    becomes a mutated copy of one, or keeps its chromosome (having missed a call it
    needed). The records add "dead" (`monitor.records.DEAD`)."""

    SURVIVE = "survive"
    MATE = "mate"
    COPY = "copy"
    KEEP = "keep"


@dataclass(frozen=True)
class Role:
    """What one robot does in the mating season; `partner` is a position (or id)."""

    kind: RoleKind
    partner: int | None = None


BreedingPlan = tuple[Role, ...]


def fittest(scores: np.ndarray) -> int:
    """The position of the highest score, the lowest position on ties."""
    return int(np.argmax(np.asarray(scores, dtype=float)))


def _everyone_with(best: int, count: int, kind: RoleKind) -> BreedingPlan:
    return tuple(Role(RoleKind.SURVIVE) if i == best else Role(kind, best) for i in range(count))


@dataclass(frozen=True)
class Elitist:
    """The fittest survives unchanged and every other robot mates with it (Experiment 1)."""

    name: str = "elitist"

    def score(self, history: Sequence[float]) -> float:
        return float(history[-1])

    def plan(
        self, fitness: np.ndarray, scores: np.ndarray, rng: np.random.Generator
    ) -> BreedingPlan:
        return _everyone_with(fittest(scores), len(scores), RoleKind.MATE)


@dataclass(frozen=True)
class Inheritance:
    """Select by the body's mean fitness over its last `window` generations (Experiment 2).

    The robot with the best mean survives; robots whose fitness this generation is below
    the best robot's fitness this generation mate with it; the others are protected and
    survive unchanged, to show whether their good score repeats.
    """

    window: int = 3
    name: str = "inheritance"

    def __post_init__(self) -> None:
        if self.window < 1:
            raise ValueError(f"inheritance window must be at least 1, got {self.window}")

    def score(self, history: Sequence[float]) -> float:
        return float(np.mean(np.asarray(history[-self.window :], dtype=float)))

    def plan(
        self, fitness: np.ndarray, scores: np.ndarray, rng: np.random.Generator
    ) -> BreedingPlan:
        best = fittest(scores)
        fitness = np.asarray(fitness, dtype=float)
        return tuple(
            Role(RoleKind.MATE, best) if i != best and fitness[i] < fitness[best]
            else Role(RoleKind.SURVIVE)
            for i in range(len(fitness))
        )


@dataclass(frozen=True)
class Asexual:
    """The fittest survives; every other robot becomes a mutated copy of it (section 2.5)."""

    name: str = "asexual"

    def score(self, history: Sequence[float]) -> float:
        return float(history[-1])

    def plan(
        self, fitness: np.ndarray, scores: np.ndarray, rng: np.random.Generator
    ) -> BreedingPlan:
        return _everyone_with(fittest(scores), len(scores), RoleKind.COPY)


@dataclass(frozen=True)
class Tournament:
    """Beyond the chapter: the fittest survives; each other robot mates with the winner of
    a tournament of `size` robots drawn from the others."""

    size: int = 2
    name: str = "tournament"

    def __post_init__(self) -> None:
        if self.size < 1:
            raise ValueError(f"tournament size must be at least 1, got {self.size}")

    def score(self, history: Sequence[float]) -> float:
        return float(history[-1])

    def plan(
        self, fitness: np.ndarray, scores: np.ndarray, rng: np.random.Generator
    ) -> BreedingPlan:
        scores = np.asarray(scores, dtype=float)
        best = fittest(scores)
        roles = []
        for i in range(len(scores)):
            others = np.array([k for k in range(len(scores)) if k != i])
            if i == best or len(others) == 0:
                roles.append(Role(RoleKind.SURVIVE))
                continue
            entrants = np.sort(rng.choice(others, size=min(self.size, len(others)), replace=False))
            roles.append(Role(RoleKind.MATE, int(entrants[fittest(scores[entrants])])))
        return tuple(roles)


@dataclass(frozen=True)
class Roulette:
    """Beyond the chapter: the fittest survives; each other robot mates with a partner drawn
    from the others with probability proportional to score above the lowest, plus one."""

    name: str = "roulette"

    def score(self, history: Sequence[float]) -> float:
        return float(history[-1])

    def plan(
        self, fitness: np.ndarray, scores: np.ndarray, rng: np.random.Generator
    ) -> BreedingPlan:
        scores = np.asarray(scores, dtype=float)
        best = fittest(scores)
        weights = scores - scores.min() + 1.0
        roles = []
        for i in range(len(scores)):
            others = np.array([k for k in range(len(scores)) if k != i])
            if i == best or len(others) == 0:
                roles.append(Role(RoleKind.SURVIVE))
                continue
            p = weights[others] / weights[others].sum()
            roles.append(Role(RoleKind.MATE, int(rng.choice(others, p=p))))
        return tuple(roles)


Strategy = Elitist | Inheritance | Asexual | Tournament | Roulette

STRATEGIES: dict[str, Callable[..., Strategy]] = {
    "elitist": Elitist,
    "inheritance": Inheritance,
    "asexual": Asexual,
    "tournament": Tournament,
    "roulette": Roulette,
}
"""Every selection strategy by the name a config gives it."""


def make_strategy(name: str, **params: int) -> Strategy:
    """The strategy called `name`, with its parameters (window, size)."""
    if name not in STRATEGIES:
        raise ValueError(f"unknown selection {name!r}; allowed: {', '.join(STRATEGIES)}")
    return STRATEGIES[name](**params)


def plan_by_id(
    strategy: Strategy,
    ids: Sequence[int],
    fitness: Sequence[float],
    scores: Sequence[float],
    rng: np.random.Generator,
) -> dict[int, Role]:
    """The breeding plan for robots `ids` (in id order), with partners named by id."""
    order = np.argsort(np.asarray(ids), kind="stable")
    ordered_ids = [int(ids[k]) for k in order]
    plan = strategy.plan(np.asarray(fitness, dtype=float)[order],
                         np.asarray(scores, dtype=float)[order], rng)
    return {
        ordered_ids[i]: Role(role.kind, None if role.partner is None else ordered_ids[role.partner])
        for i, role in enumerate(plan)
    }


@functools.lru_cache(maxsize=64)
def shared_plan(strategy: Strategy, ids: tuple[int, ...], fitness: tuple[int, ...],
                scores: tuple[float, ...], shared_seed: int,
                generation: int) -> Mapping[int, Role]:
    """The plan every robot works out alike from the calls it heard (`plan_by_id`, with
    a generator all derive from the shared seed and the generation). A function of these
    alone: robots that heard the same calls reach the same plan, so in one process it is
    worked out once and shared, read-only."""
    return MappingProxyType(plan_by_id(strategy, ids, fitness, scores,
                                       generator(shared_seed, generation)))
