import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from embevo.genome import REGIONS, ChromosomeLayout
from embevo.operators import crossover, dominance_crossover, mutate, uniform_crossover

LAYOUT = ChromosomeLayout(196)


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    regions=st.sets(st.sampled_from(REGIONS)),
    rate=st.floats(0.0, 1.0),
    with_mask=st.booleans(),
)
def test_no_operator_touches_a_fixed_bit(seed, regions, rate, with_mask):
    rng = np.random.default_rng(seed)
    evolvable = LAYOUT.evolvable_mask(regions)
    fixed = LAYOUT.fixed_chromosome()
    father = LAYOUT.random_chromosome(regions, rng)
    mother = LAYOUT.random_chromosome(regions, rng)
    child = crossover(father, mother, evolvable, rng)
    marked = np.zeros(LAYOUT.length, dtype=bool) if with_mask else None
    mutant, _ = mutate(child, evolvable, rate, rng, marked)
    for bits in (child, mutant):
        np.testing.assert_array_equal(bits[~evolvable], fixed[~evolvable])


def test_mutation_flips_each_bit_at_the_rate():
    rng = np.random.default_rng(42)
    evolvable = LAYOUT.evolvable_mask(["network"])
    rate, trials = 0.03, 2000
    bits = LAYOUT.fixed_chromosome()
    flipped = 0
    per_bit = np.zeros(LAYOUT.length)
    for _ in range(trials):
        mutant, _ = mutate(bits, evolvable, rate, rng)
        flips = mutant != bits
        flipped += flips.sum()
        per_bit += flips
    observed = flipped / (trials * evolvable.sum())
    # 392,000 bit trials: standard error 0.00027; a rate off by 20% (0.024, 0.036) is 20 SE away
    assert abs(observed - rate) < 0.0015
    assert per_bit[~evolvable].sum() == 0


def test_back_mutation_mask_no_bit_flips_twice_until_all_have_then_clears():
    rng = np.random.default_rng(7)
    evolvable = LAYOUT.evolvable_mask(["network"])
    marked = np.zeros(LAYOUT.length, dtype=bool)
    bits = LAYOUT.fixed_chromosome()
    flips_per_bit = np.zeros(LAYOUT.length, dtype=int)
    cleared = False
    for _ in range(5000):
        mutant, new_marked = mutate(bits, evolvable, 0.05, rng, marked)
        flips_per_bit += mutant != bits
        assert flips_per_bit.max() <= 1
        bits = mutant
        if not new_marked.any() and marked.any():
            assert (flips_per_bit[evolvable] == 1).all()
            cleared = True
            break
        marked = new_marked
    assert cleared


def test_dominance_takes_one_gene_of_each_parent_pair():
    rng = np.random.default_rng(3)
    father = np.array([[0, 1]] * 8)
    mother = np.array([[1, 1]] * 8)
    seen_father_genes = set()
    for _ in range(200):
        child = dominance_crossover(father, mother, rng)
        for k in range(8):
            assert child[k, 0] in father[k] and child[k, 1] in mother[k]
            seen_father_genes.add(int(child[k, 0]))
        assert (child[:, 1] == 1).all()
    assert seen_father_genes == {0, 1}


def test_uniform_crossover_takes_about_half_from_each():
    rng = np.random.default_rng(11)
    father = np.zeros(10_000, dtype=np.uint8)
    mother = np.ones(10_000, dtype=np.uint8)
    child = uniform_crossover(father, mother, rng)
    assert set(np.unique(child)) <= {0, 1}
    assert 4800 < child.sum() < 5200


def test_operators_leave_their_arguments_alone():
    rng = np.random.default_rng(0)
    evolvable = LAYOUT.evolvable_mask(REGIONS)
    father = LAYOUT.random_chromosome(REGIONS, rng)
    mother = LAYOUT.random_chromosome(REGIONS, rng)
    f, m = father.copy(), mother.copy()
    marked = np.zeros(LAYOUT.length, dtype=bool)
    mutate(crossover(father, mother, evolvable, rng), evolvable, 0.5, rng, marked)
    np.testing.assert_array_equal(father, f)
    np.testing.assert_array_equal(mother, m)
    assert not marked.any()
