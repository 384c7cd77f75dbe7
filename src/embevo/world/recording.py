"""Optional trajectory recording of working seasons, for the animations."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from embevo.world.entered_cells import EnteredCells


@dataclass(frozen=True)
class Recording:
    """Record every `every` steps the arenas listed in `arenas`."""

    every: int = 10
    arenas: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        if self.every < 1:
            raise ValueError(f"recording interval must be at least 1 step, got {self.every}")


@dataclass(frozen=True)
class Trajectory:
    """What was recorded: per arena, sample, robot; pose as x, y, heading (m, rad); and
    per recorded arena the coverage cells each robot's centre entered."""

    arenas: tuple[int, ...]
    every: int
    pose: np.ndarray
    command: np.ndarray
    code: np.ndarray
    touching: np.ndarray
    visited: list[EnteredCells]


def buffers(recording: Recording | None, arenas: int, robots: int, steps: int):
    """(slot per arena, interval, pose, command, code, touching) arrays for the kernel."""
    slot = np.full(arenas, -1, dtype=np.int64)
    if recording is None:
        return (slot, 1, np.zeros((0, 1, robots, 3), np.float32),
                np.zeros((0, 1, robots), np.int8), np.zeros((0, 1, robots), np.int32),
                np.zeros((0, 1, robots), np.bool_))
    for i, b in enumerate(recording.arenas):
        if not 0 <= b < arenas:
            raise ValueError(f"cannot record arena {b}: the batch has arenas 0..{arenas - 1}")
        slot[b] = i
    n, samples = len(recording.arenas), -(-steps // recording.every)
    return (slot, recording.every, np.zeros((n, samples, robots, 3), np.float32),
            np.zeros((n, samples, robots), np.int8), np.zeros((n, samples, robots), np.int32),
            np.zeros((n, samples, robots), np.bool_))
