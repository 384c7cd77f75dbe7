import numpy as np
import pytest

from embevo.genome import (
    ChromosomeLayout,
    decode,
    enabled_sensors,
    speed_levels,
    velocity,
)
from embevo.ramnet import NetworkSpec

EXP1 = ChromosomeLayout(NetworkSpec(groups=7, neurons=7, inputs=2).total_bits)


def test_experiment1_sizes():
    assert NetworkSpec(groups=7, neurons=7, inputs=2).total_bits == 196
    assert EXP1.length == 222
    assert EXP1.region("network") == slice(26, 222)


def test_all_speed_genes_one_gives_10_6_3():
    bits = EXP1.fixed_chromosome()
    bits[EXP1.region("speeds")] = 1
    phenotype = decode(bits)
    assert phenotype.levels == (10, 6, 3)
    assert phenotype.velocities == (0.26, 0.15, 0.08)


def test_speed_levels_sum_prefixes_of_the_speed_genes():
    bits = EXP1.fixed_chromosome()
    bits[EXP1.region("speeds")] = [0, 1, 0, 1, 1, 0, 1, 1, 0, 1]
    assert speed_levels(bits) == (6, 3, 1)
    assert speed_levels(bits, evolved=False) == (10, 10, 10)


def test_velocity_table_bounds():
    assert velocity(0) == 0.0
    assert velocity(8) == 0.20
    with pytest.raises(ValueError, match="0..10"):
        velocity(11)


@pytest.mark.parametrize("pair,enabled", [((0, 0), True), ((0, 1), False), ((1, 0), False),
                                          ((1, 1), False)])
def test_sensor_enabled_only_when_both_genes_zero(pair, enabled):
    bits = EXP1.fixed_chromosome()
    for k in range(8):
        bits[2 * k : 2 * k + 2] = pair if k == 3 else (0, 0)
    mask = enabled_sensors(bits)
    assert bool(mask[3]) is enabled
    assert mask[[0, 1, 2, 4, 5, 6, 7]].all()


def test_evolvable_mask_and_random_chromosome_respect_regions():
    rng = np.random.default_rng(1)
    mask = EXP1.evolvable_mask(["network"])
    assert mask.sum() == 196 and not mask[:26].any()
    bits = EXP1.random_chromosome(["network"], rng)
    assert (bits[:26] == EXP1.fixed_chromosome()[:26]).all()
    assert 60 < bits[26:].sum() < 136
    with pytest.raises(ValueError, match="allowed: sensors, speeds, network"):
        EXP1.region("wheels")
