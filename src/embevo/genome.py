"""The chromosome: its layout and its decoding to a phenotype (section 2.6).

B1..B16 are eight pairs of sensor-enable genes, B17..B26 the speed genes, and B27.. the
contents of the RAM network, neuron after neuron, group after group. Bits are stored as a
uint8 array of 0/1 with index 0 = B1.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

SENSOR_COUNT = 8
SENSOR_GENES = 2 * SENSOR_COUNT
SPEED_GENES = 10
REGIONS = ("sensors", "speeds", "network")

SPEED_LEVEL_PARAMETER = (1, 7, 9, 11, 14, 17, 20, 23, 26, 29, 32)
"""Table 1: the motor drive's internal parameter for speed levels 0..10."""
SPEED_LEVEL_VELOCITY = (0.0, 0.02, 0.05, 0.08, 0.10, 0.13, 0.15, 0.17, 0.20, 0.23, 0.26)
"""Table 1: wheel velocity in m/s for speed levels 0..10."""
MAX_SPEED_LEVEL = len(SPEED_LEVEL_VELOCITY) - 1
PER_FULL_SPEED = 1.0 / SPEED_LEVEL_VELOCITY[MAX_SPEED_LEVEL]
"""A velocity times this is its share of full speed (what the cruise fitness reads)."""

FAST_GENES = 10
MEDIUM_GENES = 6
SLOW_GENES = 3


@dataclass(frozen=True)
class ChromosomeLayout:
    """Where each region of a chromosome lies, for a network of `network_bits` bits."""

    network_bits: int

    def __post_init__(self) -> None:
        if self.network_bits < 1:
            raise ValueError(f"network_bits must be positive, got {self.network_bits}")

    @property
    def length(self) -> int:
        return SENSOR_GENES + SPEED_GENES + self.network_bits

    def region(self, name: str) -> slice:
        """The slice of the chromosome that holds region `name`."""
        starts = {
            "sensors": (0, SENSOR_GENES),
            "speeds": (SENSOR_GENES, SENSOR_GENES + SPEED_GENES),
            "network": (SENSOR_GENES + SPEED_GENES, self.length),
        }
        if name not in starts:
            raise ValueError(f"unknown region {name!r}; allowed: {', '.join(REGIONS)}")
        return slice(*starts[name])

    def evolvable_mask(self, regions: Iterable[str]) -> np.ndarray:
        """A boolean mask over the chromosome, True on the bits of the evolvable regions."""
        mask = np.zeros(self.length, dtype=bool)
        for name in regions:
            mask[self.region(name)] = True
        return mask

    def fixed_chromosome(self) -> np.ndarray:
        """The value of every bit when nothing evolves: all sensors on, full speed, empty RAM."""
        bits = np.zeros(self.length, dtype=np.uint8)
        bits[self.region("speeds")] = 1
        return bits

    def random_chromosome(self, regions: Iterable[str], rng: np.random.Generator) -> np.ndarray:
        """Random bits on the evolvable regions; the fixed value elsewhere."""
        bits = self.fixed_chromosome()
        mask = self.evolvable_mask(regions)
        bits[mask] = rng.integers(0, 2, size=int(mask.sum()), dtype=np.uint8)
        return bits


def sensor_pairs(chromosome: np.ndarray) -> np.ndarray:
    """The eight (gene, gene) pairs B1B2 .. B15B16, shape (..., 8, 2)."""
    bits = np.asarray(chromosome)[..., :SENSOR_GENES]
    return bits.reshape(*bits.shape[:-1], SENSOR_COUNT, 2)


def enabled_sensors(chromosome: np.ndarray) -> np.ndarray:
    """Which sensors the sensor module connects: sensor k only when both its genes are 0."""
    return ~sensor_pairs(chromosome).any(axis=-1)


def speed_levels(chromosome: np.ndarray, evolved: bool = True) -> tuple[int, int, int]:
    """The Fast, Medium and Slow speed levels (Figure 7).

    Fast = sum(B17..B26), Medium = sum(B17..B22), Slow = sum(B17..B19). When the speed
    genes do not evolve the chapter drives every level at the maximum, 10.
    """
    if not evolved:
        return (MAX_SPEED_LEVEL, MAX_SPEED_LEVEL, MAX_SPEED_LEVEL)
    genes = np.asarray(chromosome)[SENSOR_GENES : SENSOR_GENES + SPEED_GENES].astype(int)
    return (int(genes[:FAST_GENES].sum()), int(genes[:MEDIUM_GENES].sum()),
            int(genes[:SLOW_GENES].sum()))


def velocity(level: int) -> float:
    """Wheel velocity in m/s of a speed level, by Table 1."""
    if not 0 <= level <= MAX_SPEED_LEVEL:
        raise ValueError(f"speed level must be 0..{MAX_SPEED_LEVEL}, got {level}")
    return SPEED_LEVEL_VELOCITY[level]


def network_genes(chromosome: np.ndarray, layout: ChromosomeLayout) -> np.ndarray:
    """The RAM contents B27.. of one chromosome or a stack of them."""
    return np.asarray(chromosome)[..., layout.region("network")]


@dataclass(frozen=True)
class Phenotype:
    """What a chromosome configures: the sensor module and the motor drive."""

    enabled: tuple[bool, ...]
    levels: tuple[int, int, int]

    @property
    def velocities(self) -> tuple[float, float, float]:
        return tuple(velocity(level) for level in self.levels)  # type: ignore[return-value]


def decode(chromosome: np.ndarray, speeds_evolved: bool = True) -> Phenotype:
    """The sensor enable pattern and the speed levels a chromosome sets."""
    return Phenotype(
        enabled=tuple(bool(e) for e in enabled_sensors(chromosome)),
        levels=speed_levels(chromosome, evolved=speeds_evolved),
    )
