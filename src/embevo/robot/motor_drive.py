"""The motor drive module (Figure 7): the speed levels the chromosome sets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from embevo.genome import SPEED_LEVEL_PARAMETER, speed_levels, velocity


@dataclass(frozen=True)
class MotorDrive:
    """Fast, Medium and Slow speed levels (0..10), their motor parameters and velocities."""

    levels: tuple[int, int, int]

    @classmethod
    def from_chromosome(cls, chromosome: np.ndarray, speeds_evolved: bool) -> MotorDrive:
        return cls(speed_levels(chromosome, evolved=speeds_evolved))

    @property
    def parameters(self) -> tuple[int, int, int]:
        """Table 1's internal parameter (1..32) for each level."""
        return tuple(SPEED_LEVEL_PARAMETER[lv] for lv in self.levels)  # type: ignore[return-value]

    @property
    def velocities(self) -> tuple[float, float, float]:
        return tuple(velocity(lv) for lv in self.levels)  # type: ignore[return-value]
