"""The central baselines' GA step (experiment/central_ga.py): DEAP's selection with DEAP's
variation or the chapter's, drawing only from its seed and touching only evolvable bits."""

from __future__ import annotations

import random

import numpy as np
import pytest

from embevo.experiment.central_ga import Breeding, next_generation
from embevo.genome import ChromosomeLayout

LAYOUT = ChromosomeLayout(196)
NETWORK = LAYOUT.evolvable_mask(["network"])
SIZE = 60


def population(seed: int = 0, size: int = SIZE, evolvable: np.ndarray = NETWORK):
    rng = np.random.default_rng(seed)
    chromosomes = np.stack([LAYOUT.fixed_chromosome() for _ in range(size)])
    chromosomes[:, evolvable] = rng.integers(0, 2, (size, int(evolvable.sum())))
    return chromosomes, rng.integers(2000, 4700, size)


def breeding(operators: str = "deap", evolvable: np.ndarray = NETWORK, **changes) -> Breeding:
    settings = dict(operators=operators, tournament_size=3, elite=1, crossover_rate=0.7,
                    flip_rate=1 / int(evolvable.sum()), evolvable=evolvable,
                    mutation_rate=0.03, keep_rate=False)
    return Breeding(**{**settings, **changes})


@pytest.mark.parametrize("operators", ["deap", "chapter"])
def test_one_seed_makes_one_next_generation_and_leaves_pythons_random_alone(operators):
    chromosomes, fitness = population()
    random.seed(123)
    before = random.getstate()
    made = [next_generation(chromosomes, None, fitness, breeding(operators),
                            np.random.SeedSequence(s)) for s in (7, 7, 8)]
    assert random.getstate() == before
    assert np.array_equal(made[0].chromosomes, made[1].chromosomes)
    assert made[0].roles == made[1].roles and made[0].parents == made[1].parents
    assert not np.array_equal(made[0].chromosomes, made[2].chromosomes)


@pytest.mark.parametrize("operators", ["deap", "chapter"])
def test_only_evolvable_bits_change_and_the_best_survives_whole(operators):
    evolvable = LAYOUT.evolvable_mask(["sensors", "network"])
    chromosomes, fitness = population(1, evolvable=evolvable)
    made = next_generation(chromosomes, None, fitness, breeding(operators, evolvable, elite=2),
                           np.random.SeedSequence(3))
    assert made.chromosomes.shape == chromosomes.shape
    assert np.array_equal(made.chromosomes[:, ~evolvable], chromosomes[:, ~evolvable])
    best = np.argsort(fitness)[::-1][:2]
    survivors = [i for i, role in enumerate(made.roles) if role == "survive"]
    assert sorted(made.parents[i] for i in survivors) == sorted(best.tolist())
    for i in survivors:
        assert np.array_equal(made.chromosomes[i], chromosomes[made.parents[i]])


def test_tournaments_pick_fitter_parents_than_the_population_holds():
    chromosomes, fitness = population(2)
    parents = []
    for s in range(20):
        made = next_generation(chromosomes, None, fitness, breeding(),
                               np.random.SeedSequence(s))
        parents += [fitness[p] for p, role in zip(made.parents, made.roles, strict=True)
                    if role != "survive"]
    ranks = np.argsort(np.argsort(fitness)) / (SIZE - 1)
    by_fitness = dict(zip(fitness.tolist(), ranks.tolist(), strict=False))
    # the best of 3 drawn at random has an expected rank quantile of 3/4
    assert 0.70 < np.mean([by_fitness[f] for f in parents]) < 0.80


def test_deaps_variation_crosses_at_its_rate_and_flips_each_gene_at_its_rate():
    chromosomes, fitness = population(3)
    crossed, flips, genes = 0, 0, 0
    for s in range(40):
        made = next_generation(chromosomes, None, fitness, breeding(flip_rate=0.02),
                               np.random.SeedSequence(s))
        for child, role, parent in zip(made.chromosomes, made.roles, made.parents, strict=True):
            if role == "copy":
                flips += int((child[NETWORK] != chromosomes[parent][NETWORK]).sum())
                genes += int(NETWORK.sum())
            crossed += role == "mate"
    assert 0.62 < crossed / (40 * (SIZE - 1)) < 0.78
    assert 0.016 < flips / genes < 0.024
    every = next_generation(chromosomes, None, fitness, breeding(crossover_rate=1.0),
                            np.random.SeedSequence(0))
    none = next_generation(chromosomes, None, fitness, breeding(crossover_rate=0.0),
                           np.random.SeedSequence(0))
    # varAnd pairs the winners in order: of 59, the last has no partner and is a copy
    assert every.roles.count("mate") == SIZE - 2 and every.roles.count("copy") == 1
    assert set(none.roles) == {"survive", "copy"}


def test_the_chapters_variation_mutates_at_its_rate_and_marks_what_it_flipped():
    chromosomes, fitness = population(4)
    marks = np.zeros(chromosomes.shape, dtype=bool)
    made = next_generation(chromosomes, marks, fitness, breeding("chapter"),
                           np.random.SeedSequence(5))
    assert made.marks is not None and made.marks.shape == chromosomes.shape
    children = [i for i, role in enumerate(made.roles) if role == "mate"]
    assert len(children) == SIZE - 1
    share = made.marks[children][:, NETWORK].mean()
    assert 0.022 < share < 0.038
    assert not made.marks[:, ~NETWORK].any()
    again = next_generation(made.chromosomes, made.marks, fitness, breeding("chapter"),
                            np.random.SeedSequence(6))
    for child, parent in zip(again.marks, again.parents, strict=True):
        assert (child >= made.marks[parent]).all()  # a marked bit stays marked


def test_the_chapters_crossover_takes_each_gene_from_one_of_two_parents():
    chromosomes, fitness = population(5)
    made = next_generation(chromosomes, None, fitness, breeding("chapter", mutation_rate=0.0),
                           np.random.SeedSequence(9))
    fathers_share = []
    for child, parent in zip(made.chromosomes, made.parents, strict=True):
        differs = child[NETWORK] != chromosomes[parent][NETWORK]
        fathers_share.append(differs.mean())
    # half the genes come from the father, of which half differ from the mother's
    assert 0.15 < np.median(fathers_share) < 0.35
