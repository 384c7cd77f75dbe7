"""A central baseline's step from one generation to the next: DEAP's generational GA on
the evolvable genes of every individual, with DEAP's variation or the chapter's.

Selection is DEAP's in both: the `elite` best survive as they are, every other slot is
filled from tournaments of `tournament_size`. DEAP's variation (`"deap"`): the winners
paired in order, each pair crossed at two points with probability `crossover_rate`, then
every gene flipped with probability `flip_rate` (DEAP's `varAnd`, mutation always
applied). The chapter's (`"chapter"`): each slot's offspring is the uniform crossover,
with dominance on the sensor pairs, of two winners (the first is the mother, whose
back-mutation mask it takes over), then mutated at the chapter's rate with back-mutation
prevention where the config asks for it (`operators.crossover`, `operators.mutate`).

DEAP draws from Python's `random`; each step seeds it from the seed tree and puts the
caller's state back afterwards, so a generation's draws depend only on (seed, replicate,
generation) and a resumed run makes the same populations.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np
from deap import algorithms, base, creator, tools

from embevo import operators
from embevo.selection import RoleKind

if not hasattr(creator, "EmbevoFitness"):
    creator.create("EmbevoFitness", base.Fitness, weights=(1.0,))
    creator.create("EmbevoIndividual", list, fitness=creator.EmbevoFitness)


@dataclass(frozen=True)
class Breeding:
    """What the GA needs to know of the experiment: the operators' settings and which bits
    evolve (`evolvable`, a mask over the whole chromosome; the others are never touched)."""

    operators: str
    tournament_size: int
    elite: int
    crossover_rate: float
    flip_rate: float
    evolvable: np.ndarray
    mutation_rate: float
    keep_rate: bool


@dataclass(frozen=True)
class NextGeneration:
    """The new population (chromosomes, and masks where back-mutation is prevented) and,
    for each slot, how its chromosome was made: its role (survive, mate or copy, as
    `selection.RoleKind` names them) and the slot of the parent it came from (for mate,
    the mother, whose bits outside the evolvable mask it keeps)."""

    chromosomes: np.ndarray
    marks: np.ndarray | None
    roles: tuple[str, ...]
    parents: tuple[int, ...]


def next_generation(chromosomes: np.ndarray, marks: np.ndarray | None, fitness: np.ndarray,
                    breeding: Breeding, seed: np.random.SeedSequence) -> NextGeneration:
    """The population after a generation whose evaluation gave `fitness` (one value per
    slot), every draw taken from `seed`."""
    saved = random.getstate()
    random.seed(int(seed.generate_state(1)[0]))
    try:
        return _breed(chromosomes, marks, fitness, breeding,
                      np.random.default_rng(seed.spawn(1)[0]))
    finally:
        random.setstate(saved)


def _individuals(chromosomes: np.ndarray, fitness: np.ndarray, evolvable: np.ndarray) -> list:
    """DEAP's individuals: each slot's evolvable genes, its fitness and its slot."""
    population = []
    for slot, (bits, value) in enumerate(zip(chromosomes, fitness, strict=True)):
        individual = creator.EmbevoIndividual(int(b) for b in bits[evolvable])
        individual.fitness.values = (float(value),)
        individual.slot = slot
        population.append(individual)
    return population


def _breed(chromosomes: np.ndarray, marks: np.ndarray | None, fitness: np.ndarray,
           breeding: Breeding, rng: np.random.Generator) -> NextGeneration:
    size = len(chromosomes)
    population = _individuals(chromosomes, fitness, breeding.evolvable)
    rows = [(chromosomes[e.slot].copy(), None if marks is None else marks[e.slot].copy(),
             RoleKind.SURVIVE, e.slot) for e in tools.selBest(population, breeding.elite)]
    if breeding.operators == "deap":
        rows += _by_deap(population, chromosomes, size - len(rows), breeding)
    else:
        rows += _by_the_chapter(population, chromosomes, marks, size - len(rows), breeding,
                                rng)
    random.shuffle(rows)
    return NextGeneration(np.stack([r[0] for r in rows]).astype(np.uint8),
                          None if marks is None else np.stack([r[1] for r in rows]),
                          tuple(str(r[2]) for r in rows), tuple(r[3] for r in rows))


def _by_deap(population: list, chromosomes: np.ndarray, count: int,
             breeding: Breeding) -> list[tuple]:
    """`count` offspring by DEAP's tournament and `varAnd`."""

    def mate(a, b):
        tools.cxTwoPoint(a, b)
        a.crossed = b.crossed = True
        return a, b

    toolbox = base.Toolbox()
    toolbox.register("mate", mate)
    toolbox.register("mutate", tools.mutFlipBit, indpb=breeding.flip_rate)
    winners = tools.selTournament(population, count, breeding.tournament_size)
    rows = []
    for child in algorithms.varAnd(winners, toolbox, breeding.crossover_rate, 1.0):
        bits = chromosomes[child.slot].copy()
        bits[breeding.evolvable] = np.fromiter(child, dtype=np.uint8, count=len(child))
        rows.append((bits, None, RoleKind.MATE if getattr(child, "crossed", False)
                     else RoleKind.COPY, child.slot))
    return rows


def _by_the_chapter(population: list, chromosomes: np.ndarray, marks: np.ndarray | None,
                    count: int, breeding: Breeding, rng: np.random.Generator) -> list[tuple]:
    """`count` offspring, each the chapter's crossover of two tournament winners, mutated
    as the chapter's robots mutate."""
    mask = breeding.evolvable
    winners = tools.selTournament(population, 2 * count, breeding.tournament_size)
    rows = []
    for mother, father in zip(winners[::2], winners[1::2], strict=True):
        child = operators.crossover(chromosomes[father.slot], chromosomes[mother.slot], mask,
                                    rng)
        marked = None if marks is None else marks[mother.slot]
        child, marked = operators.mutate(child, mask, breeding.mutation_rate, rng, marked,
                                         breeding.keep_rate)
        rows.append((child, marked, RoleKind.MATE, mother.slot))
    return rows
