"""What an exported controller is: the network's size and connectivity and the robot's
chromosome (sensor genes B1-B16, speed genes B17-B26, RAM contents B27..), checked once so
that the C written from it needs no checks of its own."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from embevo.genome import ChromosomeLayout, enabled_sensors, network_genes, speed_levels
from embevo.ramnet import LINE_COUNT, NetworkSpec, compile_tables

MAX_BITS = 0xFFFF
"""The longest chromosome the C indexes (16-bit gene numbers, an AVR's native word); a
mating call carries no longer one either."""


class ControllerError(ValueError):
    """A chromosome or connectivity that does not make the controller it claims to."""


@dataclass(frozen=True)
class Controller:
    """One robot's navigation control as it runs on the robot: the sensor module
    (which sensors the chromosome enables), the RAM network and the motor drive's speed
    levels. `origin` says where it came from, for the file's header."""

    spec: NetworkSpec
    connectivity: np.ndarray
    chromosome: np.ndarray
    speeds_evolved: bool
    origin: str = "a chromosome"

    @classmethod
    def checked(cls, spec: NetworkSpec, connectivity: object, chromosome: object,
                speeds_evolved: bool, origin: str = "a chromosome") -> Controller:
        """The controller, or a ControllerError naming what is wrong: a chromosome of
        the wrong length or with values other than 0 and 1, a connectivity matrix of the
        wrong shape or reading lines that do not exist."""
        layout = ChromosomeLayout(spec.total_bits)
        bits = np.asarray(chromosome)
        if bits.ndim != 1 or len(bits) != layout.length:
            raise ControllerError(f"{origin}: a chromosome of {bits.size} bits, the network "
                                  f"{spec.groups}x{spec.neurons}x{spec.inputs} needs "
                                  f"{layout.length}")
        if layout.length > MAX_BITS:
            raise ControllerError(f"{origin}: a chromosome of {layout.length} bits; the C "
                                  f"indexes at most {MAX_BITS}")
        if not np.isin(bits, (0, 1)).all():
            raise ControllerError(f"{origin}: a chromosome holds only 0 and 1")
        matrix = np.asarray(connectivity)
        if matrix.shape != (spec.neurons, spec.inputs) or not np.issubdtype(
                matrix.dtype, np.integer):
            raise ControllerError(f"{origin}: a connectivity matrix of shape {matrix.shape}, "
                                  f"the network needs ({spec.neurons}, {spec.inputs}) lines")
        if matrix.size and not 0 <= matrix.min() <= matrix.max() < LINE_COUNT:
            raise ControllerError(f"{origin}: connectivity reads lines outside "
                                  f"0..{LINE_COUNT - 1}")
        return cls(spec, matrix.astype(np.int64), bits.astype(np.uint8), speeds_evolved,
                   origin)

    @property
    def layout(self) -> ChromosomeLayout:
        return ChromosomeLayout(self.spec.total_bits)

    @property
    def sensor_mask(self) -> int:
        """The 16-line mask of the sensors the chromosome enables (both lines of each)."""
        return sum(0b11 << (2 * k) for k, on in enumerate(enabled_sensors(self.chromosome))
                   if on)

    @property
    def levels(self) -> tuple[int, int, int]:
        return speed_levels(self.chromosome, evolved=self.speeds_evolved)

    def commands(self) -> np.ndarray:
        """embevo's own command for every raw 16-line sensor code (65,536 of them): the
        sensor module's mask, then the network's table. What the C must give."""
        table = compile_tables(self.spec, self.connectivity,
                               network_genes(self.chromosome, self.layout))
        return table[np.arange(len(table)) & self.sensor_mask]
