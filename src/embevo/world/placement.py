"""Seeded start placement: non-overlapping poses clear of the obstacles."""

from __future__ import annotations

import math

import numpy as np

from embevo.world.arena import Arena

CLEARANCE = 0.03
"""Free space (m) left around each robot at its start pose."""


class NoRoomError(RuntimeError):
    """The arena has no room for the robots asked for."""


def start_poses(
    arena: Arena, robots: int, radius: float, rng: np.random.Generator, attempts: int = 20_000
) -> np.ndarray:
    """Poses (robots, 3) as x, y, heading: each robot clear of obstacles and of the others."""
    poses: list[tuple[float, float, float]] = []
    margin = radius + CLEARANCE
    for _ in range(attempts):
        if len(poses) == robots:
            break
        x = rng.uniform(margin, arena.width - margin)
        y = rng.uniform(margin, arena.height - margin)
        heading = rng.uniform(-math.pi, math.pi)
        if arena.inside_obstacle(x, y) or arena.clearance(x, y) < margin:
            continue
        if any(math.hypot(x - px, y - py) < 2 * margin for px, py, _ in poses):
            continue
        poses.append((x, y, heading))
    if len(poses) < robots:
        raise NoRoomError(f"placed {len(poses)} of {robots} robots")
    return np.array(poses, dtype=np.float64)
