"""Reproduction operators (section 2.6) and back-mutation prevention (section 4.3).

Every operator takes the evolvable mask of the experiment and leaves every other bit as
it is: fixed regions are never touched by crossover or mutation. Operators return new
arrays and draw randomness only from the generator they are given.
"""

from __future__ import annotations

import numpy as np

from embevo.genome import SENSOR_COUNT, SENSOR_GENES


def dominance_crossover(
    father_pairs: np.ndarray, mother_pairs: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """The offspring's sensor pairs: one gene from the father's pair, one from the mother's.

    Which gene of each parent's pair is passed on is chosen at random; since a sensor is
    enabled only by "0,0", enabling is recessive (section 2.6, dominance approach).
    """
    father_pairs = np.asarray(father_pairs).reshape(SENSOR_COUNT, 2)
    mother_pairs = np.asarray(mother_pairs).reshape(SENSOR_COUNT, 2)
    rows = np.arange(SENSOR_COUNT)
    from_father = father_pairs[rows, rng.integers(0, 2, size=SENSOR_COUNT)]
    from_mother = mother_pairs[rows, rng.integers(0, 2, size=SENSOR_COUNT)]
    return np.stack([from_father, from_mother], axis=1).astype(np.uint8)


def uniform_crossover(
    father: np.ndarray, mother: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """One offspring taking each bit from the father or the mother with equal chance."""
    from_father = rng.random(len(father)) < 0.5
    return np.where(from_father, father, mother).astype(np.uint8)


def crossover(
    father: np.ndarray, mother: np.ndarray, evolvable: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """The chapter's reproduction: dominance on sensor pairs, uniform on the other genes.

    The mother is the robot whose body the offspring takes over; bits outside the
    evolvable mask are hers.
    """
    child = uniform_crossover(father, mother, rng)
    pairs = dominance_crossover(father[:SENSOR_GENES], mother[:SENSOR_GENES], rng)
    child[:SENSOR_GENES] = pairs.reshape(-1)
    return np.where(evolvable, child, mother).astype(np.uint8)


def mutation_flips(
    evolvable: np.ndarray,
    rate: float,
    rng: np.random.Generator,
    marked: np.ndarray | None = None,
    keep_rate: bool = False,
) -> np.ndarray:
    """Which bits mutate: each evolvable, unmarked bit with probability `rate`.

    Read literally, a mask lowers the flips of a generation as it fills (M times the
    unmarked bits). With `keep_rate`, the unmarked bits flip with probability
    M x evolvable / unmarked (at most 1), so a generation still flips M times the
    evolvable bits on average: the other reading of section 4.3.
    """
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"mutation rate must be within 0..1, got {rate}")
    draws = rng.random(len(evolvable))
    if marked is None:
        return (draws < rate) & evolvable
    free = evolvable & ~marked
    if keep_rate and free.any():
        rate = min(1.0, rate * int(evolvable.sum()) / int(free.sum()))
    return (draws < rate) & free


def mutate(
    chromosome: np.ndarray,
    evolvable: np.ndarray,
    rate: float,
    rng: np.random.Generator,
    marked: np.ndarray | None = None,
    keep_rate: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Flip each evolvable bit with probability `rate`; return (chromosome, new mask).

    With a back-mutation mask (`marked`, section 4.3) a marked bit may not mutate again;
    every flipped bit is marked, and once every evolvable bit is marked the mask clears.
    Without one, the returned mask is None. `keep_rate`: see `mutation_flips`.
    """
    flips = mutation_flips(evolvable, rate, rng, marked, keep_rate)
    child = (np.asarray(chromosome, dtype=np.uint8) ^ flips).astype(np.uint8)
    if marked is None:
        return child, None
    return child, mark_mutations(marked, flips, evolvable)


def mark_mutations(marked: np.ndarray, flips: np.ndarray, evolvable: np.ndarray) -> np.ndarray:
    """The back-mutation mask after `flips`: cleared once every evolvable bit is marked."""
    updated = marked | flips
    if updated[evolvable].all():
        return np.zeros_like(updated)
    return updated
