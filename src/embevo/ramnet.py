"""The RAM (weightless) neural network of the navigation control (sections 2.2, 4.1).

Sixteen binary sensor lines feed the network: line 2k is sensor k's "something within
range" bit and line 2k+1 its "something within half the range" bit, so an input is a
16-bit integer `code` whose bit i is line i. There are `groups` discriminators, one per
command, each of `neurons` RAM neurons with `inputs` inputs. The neuron at position j of
every group reads the same lines (the connectivity matrix). A neuron fires when its bit at
the address formed by its inputs is 1; each group's adder counts its firing neurons, and
winner-takes-all picks the largest count, ties to the lowest command index.

Network bits are laid out group after group, neuron after neuron, address after address:
bit (g * neurons + j) * 2**inputs + address belongs to neuron j of group g.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from embevo.commands import COMMAND_COUNT
from embevo.genome import SENSOR_COUNT
from embevo.seeding import Stream, generator, replicate_seed

LINE_COUNT = 2 * SENSOR_COUNT
CODE_COUNT = 1 << LINE_COUNT
ALL_CODES = np.arange(CODE_COUNT, dtype=np.uint32)
PARALLEL_STACK = 16
"""Stacks of at least this many networks compile to tables on every core."""


@dataclass(frozen=True)
class NetworkSpec:
    """The size of a RAM network: discriminators x neurons x inputs per neuron."""

    groups: int = COMMAND_COUNT
    neurons: int = 7
    inputs: int = 2

    def __post_init__(self) -> None:
        if not 1 <= self.groups <= COMMAND_COUNT:
            raise ValueError(f"groups must be 1..{COMMAND_COUNT}, got {self.groups}")
        if not 1 <= self.neurons <= 255:
            raise ValueError(f"neurons must be 1..255, got {self.neurons}")
        if not 1 <= self.inputs <= LINE_COUNT:
            raise ValueError(f"inputs must be 1..{LINE_COUNT}, got {self.inputs}")
        if self.neurons * self.inputs < SENSOR_COUNT:
            raise ValueError(
                f"{self.neurons} neurons x {self.inputs} inputs cannot cover "
                f"{SENSOR_COUNT} sensors; need neurons * inputs >= {SENSOR_COUNT}"
            )

    @property
    def bits_per_neuron(self) -> int:
        return 1 << self.inputs

    @property
    def total_bits(self) -> int:
        return self.groups * self.neurons * self.bits_per_neuron


@dataclass(frozen=True)
class Networks:
    """Every robot's RAM network, for the world: one connectivity matrix per arena
    (arenas, neurons, inputs) and each robot's network bits (arenas, robots, total_bits);
    either broadcasts over arenas."""

    spec: NetworkSpec
    connectivity: np.ndarray
    bits: np.ndarray


def sensor_of_line(line: int) -> int:
    """The sensor (0-based) whose 2-bit code contains sensor line `line`."""
    return line // 2


def connectivity_matrix(spec: NetworkSpec, rng: np.random.Generator) -> np.ndarray:
    """A random connectivity matrix (neurons, inputs) of sensor lines, shared by all robots.

    Each neuron reads distinct lines, and every sensor feeds at least one line somewhere,
    so that no sensor is invisible to the network whatever the chromosome.
    """
    for _ in range(10_000):
        matrix = np.stack(
            [rng.choice(LINE_COUNT, size=spec.inputs, replace=False) for _ in range(spec.neurons)]
        )
        if len(np.unique(matrix // 2)) == SENSOR_COUNT:
            return matrix.astype(np.int64)
    raise RuntimeError("could not draw a connectivity matrix covering every sensor")


def replicate_connectivity(spec: NetworkSpec, seed: int, b: int) -> np.ndarray:
    """Replicate b's connectivity matrix below the experiment seed `seed`: fixed for the
    run, shared by its robots (and kept in the run's meta, `Store.connectivity`)."""
    return connectivity_matrix(spec, generator(replicate_seed(seed, b), Stream.CONNECTIVITY))


def neuron_addresses(connectivity: np.ndarray, codes: np.ndarray) -> np.ndarray:
    """The RAM address each neuron position reads for each code, shape (neurons, len(codes))."""
    codes = np.asarray(codes, dtype=np.uint32)
    lines = (codes[None, None, :] >> connectivity[:, :, None].astype(np.uint32)) & 1
    weights = (1 << np.arange(connectivity.shape[1], dtype=np.uint32))[None, :, None]
    return (lines * weights).sum(axis=1).astype(np.intp)


def evaluate(
    spec: NetworkSpec, connectivity: np.ndarray, network_bits: np.ndarray, code: int
) -> int:
    """Reference evaluation of one input, written as the chapter's Figure 3 reads."""
    best_group, best_count = 0, -1
    for g in range(spec.groups):
        count = 0
        for j in range(spec.neurons):
            address = 0
            for i in range(spec.inputs):
                address |= ((code >> int(connectivity[j, i])) & 1) << i
            count += int(network_bits[(g * spec.neurons + j) * spec.bits_per_neuron + address])
        if count > best_count:
            best_group, best_count = g, count
    return best_group


def compile_tables(
    spec: NetworkSpec, connectivity: np.ndarray, network_bits: np.ndarray,
    addresses: np.ndarray | None = None,
) -> np.ndarray:
    """The command for each of the 2**16 codes, for one network or a stack of them.

    `network_bits` is (total_bits,) or (P, total_bits); the result is (65536,) or
    (P, 65536) uint8. Equal to `evaluate` on every input. `addresses` is
    `all_addresses(connectivity)`, for a caller that compiles often with one matrix.
    """
    bits = np.asarray(network_bits, dtype=np.uint8)
    single = bits.ndim == 1
    bits = np.ascontiguousarray(
        bits.reshape(-1, spec.groups, spec.neurons, spec.bits_per_neuron)
    )
    winners = _winners if bits.shape[0] >= PARALLEL_STACK else _winners_serial
    if addresses is None:
        addresses = all_addresses(connectivity)
    tables = winners(bits, addresses)
    return tables[0] if single else tables


def all_addresses(connectivity: np.ndarray) -> np.ndarray:
    """The address each neuron position forms for every one of the 2**16 codes."""
    return np.ascontiguousarray(neuron_addresses(connectivity, ALL_CODES))


UNSEEN = 255
"""A command-table entry not yet worked out (see `adder_words` and `network_command`)."""


@numba.njit(cache=True, error_model="numpy", inline="always")
def _pack_adders(bits: np.ndarray, words: np.ndarray) -> None:
    """The groups' adders side by side in 64-bit words, eight bits a group: the word for
    neuron position j and address a holds bit (g, j, a) at bit 8 g."""
    groups, neurons, width = bits.shape
    for j in range(neurons):
        for a in range(width):
            words[j, a] = 0
            for g in range(groups):
                words[j, a] |= np.uint64(bits[g, j, a]) << np.uint64(8 * g)


@numba.njit(cache=True, error_model="numpy")
def _winner(total: np.uint64, groups: int) -> int:
    """Winner-takes-all over the groups' counts packed in `total`, ties to the lowest."""
    best_group, best_count = 0, -1
    for g in range(groups):
        count = np.int64((total >> np.uint64(8 * g)) & np.uint64(0xFF))
        if count > best_count:
            best_group, best_count = g, count
    return best_group


@numba.njit(cache=True, error_model="numpy", inline="always")
def network_command(words: np.ndarray, connectivity: np.ndarray, groups: int,
                    code: int) -> int:
    """The command one network (its `adder_words`) gives for one code: what the robot's
    RAM network computes when the code arrives, for the world to memoise."""
    total = np.uint64(0)
    for j in range(connectivity.shape[0]):
        address = 0
        for i in range(connectivity.shape[1]):
            address |= ((code >> connectivity[j, i]) & 1) << i
        total += words[j, address]
    return _winner(total, groups)


def adder_words(spec: NetworkSpec, network_bits: np.ndarray) -> np.ndarray:
    """A stack of networks (P, total_bits) as packed adder words (P, neurons, 2**inputs),
    the form `network_command` reads: `_pack_adders` for each network. Worked out with
    numpy, which gives the same words (each bit has a place of its own in a word, so
    adding is or-ing) without a compiled piece to wait for on a cold cache."""
    bits = np.asarray(network_bits, dtype=np.uint8).reshape(
        -1, spec.groups, spec.neurons, spec.bits_per_neuron)
    places = np.uint64(8) * np.arange(spec.groups, dtype=np.uint64)
    return np.ascontiguousarray(
        (bits.astype(np.uint64) << places[None, :, None, None]).sum(axis=1, dtype=np.uint64))


@numba.njit(cache=True, error_model="numpy", inline="always")
def _network_winners(bits: np.ndarray, addresses: np.ndarray, table: np.ndarray) -> None:
    """Adders and winner-takes-all for every code of one network (groups, neurons, 2^N)."""
    groups, neurons, width = bits.shape
    words = np.zeros((neurons, width), dtype=np.uint64)
    _pack_adders(bits, words)
    for code in range(addresses.shape[1]):
        total = np.uint64(0)
        for j in range(neurons):
            total += words[j, addresses[j, code]]
        table[code] = _winner(total, groups)


@numba.njit(cache=True, error_model="numpy", parallel=True)
def _winners(bits: np.ndarray, addresses: np.ndarray) -> np.ndarray:
    """Command tables of a stack of networks, networks in parallel."""
    tables = np.zeros((bits.shape[0], addresses.shape[1]), dtype=np.uint8)
    for p in numba.prange(bits.shape[0]):
        _network_winners(bits[p], addresses, tables[p])
    return tables


@numba.njit(cache=True, error_model="numpy")
def _winners_serial(bits: np.ndarray, addresses: np.ndarray) -> np.ndarray:
    """`_winners` on one thread, for small stacks (it also compiles faster)."""
    tables = np.zeros((bits.shape[0], addresses.shape[1]), dtype=np.uint8)
    for p in range(bits.shape[0]):
        _network_winners(bits[p], addresses, tables[p])
    return tables


def train(
    spec: NetworkSpec,
    connectivity: np.ndarray,
    network_bits: np.ndarray,
    codes: int | np.ndarray,
    commands: int | np.ndarray,
) -> np.ndarray:
    """RAM training: a copy of the network in which discriminator `commands[i]` has
    learnt `codes[i]`, for every i (one code and command, or arrays of them).

    The neurons of the command's group write 1 at the addresses the code forms; the other
    groups are left alone, as a RAM network is trained (Ludermir et al., 1999).
    """
    codes = np.atleast_1d(np.asarray(codes, dtype=np.uint32))
    commands = np.broadcast_to(np.asarray(commands, dtype=np.intp), codes.shape)
    if commands.size and not 0 <= commands.min() <= commands.max() < spec.groups:
        raise ValueError(f"commands must be 0..{spec.groups - 1}")
    bits = np.array(network_bits, dtype=np.uint8, copy=True)
    addresses = neuron_addresses(connectivity, codes)
    neurons = np.arange(spec.neurons)[:, None]
    bits[(commands[None, :] * spec.neurons + neurons) * spec.bits_per_neuron + addresses] = 1
    return bits
