"""The robot's body and its infrared sensors (section 3, Figures 10 and 11)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RANGE_SETTINGS = {"short": 0.075, "medium": 0.15, "long": 0.25}
"""Infrared range settings in m, measured from the body's edge."""

CHAPTER_SENSOR_ANGLES = (0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0)
"""S1 at the front, then every 45 degrees counter-clockwise (degrees from the heading)."""


@dataclass(frozen=True)
class Body:
    """A disc robot with its wheels on the centre axis, turning on the spot."""

    diameter: float = 0.20
    wheel_base: float = 0.17

    @property
    def radius(self) -> float:
        return self.diameter / 2


@dataclass(frozen=True)
class SensorModel:
    """Eight IR proximity sensors: where they point, how far they see, how they err.

    A reading is the free distance from the body's edge to the nearest echo within the
    sensor's beam (`beam_deg` wide, sampled by `beam_rays` rays), plus
    Gaussian noise of `noise_sd` m; with probability `false_rate` the sensor instead reads
    a ghost uniformly within its range. The sensor module turns a reading d into two lines:
    a = d < range, b = d < range / 2.
    """

    range_setting: str = "medium"
    angles_deg: tuple[float, ...] = CHAPTER_SENSOR_ANGLES
    noise_sd: float = 0.0
    false_rate: float = 0.0
    beam_deg: float = 30.0
    beam_rays: int = 3
    ranges: dict[str, float] = field(default_factory=lambda: dict(RANGE_SETTINGS))

    def __post_init__(self) -> None:
        if self.range_setting not in self.ranges:
            raise ValueError(
                f"unknown range setting {self.range_setting!r}; "
                f"allowed: {', '.join(self.ranges)}"
            )
        if len(self.angles_deg) != 8:
            raise ValueError(f"the sensor module has 8 sensors, got {len(self.angles_deg)} angles")
        if self.beam_rays < 1 or not 0.0 <= self.beam_deg < 45.0:
            raise ValueError("beam_rays must be >= 1 and beam_deg within 0..45")
        if self.noise_sd < 0 or not 0.0 <= self.false_rate <= 1.0:
            raise ValueError("noise_sd must be >= 0 and false_rate within 0..1")

    @property
    def range(self) -> float:
        return self.ranges[self.range_setting]

    @property
    def beam(self) -> np.ndarray:
        """Offsets (rad) of the rays that sample each sensor's beam."""
        if self.beam_rays == 1:
            return np.zeros(1)
        return np.radians(np.linspace(-self.beam_deg / 2, self.beam_deg / 2, self.beam_rays))

    @property
    def angles(self) -> np.ndarray:
        return np.radians(np.asarray(self.angles_deg, dtype=np.float64))
