import numpy as np
import pytest

from embevo.ramnet import (
    ALL_CODES,
    PARALLEL_STACK,
    NetworkSpec,
    adder_words,
    compile_tables,
    connectivity_matrix,
    evaluate,
    network_command,
    train,
)

SPECS = [
    NetworkSpec(groups=4, neurons=7, inputs=3),  # the chapter's Figure 4
    NetworkSpec(groups=7, neurons=7, inputs=2),  # Experiment 1
    NetworkSpec(groups=7, neurons=5, inputs=3),  # a 3-input variant
]


def reference_table(spec, connectivity, bits):
    return np.array([evaluate(spec, connectivity, bits, int(c)) for c in ALL_CODES])


@pytest.mark.parametrize("seed", range(7))
@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.groups}x{s.neurons}x{s.inputs}")
def test_compiled_table_equals_reference_on_every_input(spec, seed):
    rng = np.random.default_rng(seed)
    connectivity = connectivity_matrix(spec, rng)
    density = rng.uniform(0.1, 0.9)
    bits = (rng.random(spec.total_bits) < density).astype(np.uint8)
    table = compile_tables(spec, connectivity, bits)
    assert table.shape == (65536,)
    np.testing.assert_array_equal(table, reference_table(spec, connectivity, bits))


@pytest.mark.parametrize("count", [5, PARALLEL_STACK + 4])  # one thread, then every core
def test_compiling_a_stack_equals_compiling_each(count):
    spec = SPECS[1]
    rng = np.random.default_rng(5)
    connectivity = connectivity_matrix(spec, rng)
    stack = rng.integers(0, 2, size=(count, spec.total_bits), dtype=np.uint8)
    tables = compile_tables(spec, connectivity, stack)
    for p in range(count):
        np.testing.assert_array_equal(tables[p], compile_tables(spec, connectivity, stack[p]))


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.groups}x{s.neurons}x{s.inputs}")
def test_packed_adder_words_give_the_network_command_on_every_input(spec):
    """The words the world reads a network by (`adder_words`, for `network_command`)
    give the network's command table (equal to `evaluate`, above) on every code, for
    each network of a stack."""
    rng = np.random.default_rng(11)
    connectivity = connectivity_matrix(spec, rng)
    stack = (rng.random((3, spec.total_bits)) < rng.uniform(0.1, 0.9, (3, 1))).astype(np.uint8)
    words = adder_words(spec, stack)
    assert words.shape == (3, spec.neurons, spec.bits_per_neuron) and words.dtype == np.uint64
    tables = compile_tables(spec, connectivity, stack)
    for p in range(3):
        commands = [network_command(words[p], connectivity, spec.groups, c) for c in
                    range(ALL_CODES.size)]
        np.testing.assert_array_equal(commands, tables[p])


def test_ties_go_to_the_lowest_command():
    spec = SPECS[1]
    connectivity = connectivity_matrix(spec, np.random.default_rng(0))
    empty = np.zeros(spec.total_bits, dtype=np.uint8)
    assert (compile_tables(spec, connectivity, empty) == 0).all()
    full = np.ones(spec.total_bits, dtype=np.uint8)
    assert (compile_tables(spec, connectivity, full) == 0).all()


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.groups}x{s.neurons}x{s.inputs}")
def test_connectivity_covers_every_sensor_with_distinct_lines(spec):
    for seed in range(20):
        matrix = connectivity_matrix(spec, np.random.default_rng(seed))
        assert matrix.shape == (spec.neurons, spec.inputs)
        assert set((matrix // 2).ravel()) == set(range(8))
        assert all(len(set(row)) == spec.inputs for row in matrix)


def test_connectivity_is_seeded():
    spec = SPECS[1]
    a = connectivity_matrix(spec, np.random.default_rng(3))
    b = connectivity_matrix(spec, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)


def test_training_makes_the_discriminator_win_its_code():
    spec = SPECS[1]
    connectivity = connectivity_matrix(spec, np.random.default_rng(2))
    bits = np.zeros(spec.total_bits, dtype=np.uint8)
    code = 0b0000_0000_0000_0011  # sensor 1 near
    bits = train(spec, connectivity, bits, code, 3)
    assert evaluate(spec, connectivity, bits, code) == 3


def test_network_too_small_to_cover_sensors_is_rejected():
    with pytest.raises(ValueError, match="cannot cover 8 sensors"):
        NetworkSpec(groups=7, neurons=3, inputs=2)
