"""The sensor module (section 2.1): connects the sensors the chromosome enables."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from embevo.genome import enabled_sensors


@dataclass(frozen=True)
class SensorModule:
    """Which of the eight sensors feed the network; a disabled sensor reads 00."""

    enabled: tuple[bool, ...]

    @classmethod
    def from_chromosome(cls, chromosome: np.ndarray) -> SensorModule:
        return cls(tuple(bool(e) for e in enabled_sensors(chromosome)))

    @property
    def mask(self) -> int:
        """The 16-line mask: both lines of every enabled sensor."""
        return sum(0b11 << (2 * k) for k, on in enumerate(self.enabled) if on)

    def lines(self, raw_code: int) -> int:
        """The code the network sees for the raw 16-line sensor reading."""
        return raw_code & self.mask
