"""Seeded start placement: non-overlapping poses clear of the obstacles.

A candidate pose is tried only against what is near it: the obstacles listed for its
cell of a coarse grid (`NearbyObstacles`) and the robots already placed in its cell and
the eight around it. The answers are those of trying it against every obstacle and
every robot, so the poses are those of that search; the cost no longer grows with the
arena's obstacles times its robots (ten thousand robots among 20,000 obstacles would
take minutes).
"""

from __future__ import annotations

import math

import numpy as np

from embevo.world.arena import Arena
from embevo.world.geometry import distances_to_segments

CLEARANCE = 0.03
"""Free space (m) left around each robot at its start pose."""
INDEX_CELL = 0.5
"""Cell side (m) of the grid that lists the obstacles near each place."""


class NoRoomError(RuntimeError):
    """The arena has no room for the robots asked for."""


class NearbyObstacles:
    """Per cell of a coarse grid, the walls and edges, cylinders and boxes whose bounding
    box grown by `margin` meets the cell: all that can hold a point of the cell or come
    within `margin` of it."""

    def __init__(self, arena: Arena, margin: float, cell: float = INDEX_CELL) -> None:
        self.arena, self.margin, self.cell = arena, margin, cell
        self.nx = max(1, math.ceil(arena.width / cell))
        self.ny = max(1, math.ceil(arena.height / cell))
        boxes = arena.box_rows
        half = np.hypot(boxes[:, 4], boxes[:, 5])
        segments, discs = arena.segments, arena.discs
        self._segments = self._lists(np.minimum(segments[:, 0], segments[:, 2]),
                                     np.minimum(segments[:, 1], segments[:, 3]),
                                     np.maximum(segments[:, 0], segments[:, 2]),
                                     np.maximum(segments[:, 1], segments[:, 3]))
        self._discs = self._lists(discs[:, 0] - discs[:, 2], discs[:, 1] - discs[:, 2],
                                  discs[:, 0] + discs[:, 2], discs[:, 1] + discs[:, 2])
        self._boxes = self._lists(boxes[:, 0] - half, boxes[:, 1] - half,
                                  boxes[:, 0] + half, boxes[:, 1] + half)

    def _lists(self, x0, y0, x1, y1) -> list[list[int]]:
        lists: list[list[int]] = [[] for _ in range(self.nx * self.ny)]
        for i in range(len(x0)):
            ix0, iy0 = self._index(x0[i] - self.margin, y0[i] - self.margin)
            ix1, iy1 = self._index(x1[i] + self.margin, y1[i] + self.margin)
            for ix in range(ix0, ix1 + 1):
                for iy in range(iy0, iy1 + 1):
                    lists[ix * self.ny + iy].append(i)
        return lists

    def _index(self, x: float, y: float) -> tuple[int, int]:
        return (min(self.nx - 1, max(0, math.floor(x / self.cell))),
                min(self.ny - 1, max(0, math.floor(y / self.cell))))

    def blocked(self, x: float, y: float) -> bool:
        """Whether (x, y) lies inside a box or cylinder or within `margin` of an edge:
        `Arena.inside_obstacle` or `Arena.clearance` below the margin, over the obstacles
        that can decide it."""
        ix, iy = self._index(x, y)
        c = ix * self.ny + iy
        discs = self.arena.discs[self._discs[c]]
        if len(discs):
            distance = np.hypot(x - discs[:, 0], y - discs[:, 1]) - discs[:, 2]
            if bool((distance < 0.0).any()) or float(distance.min()) < self.margin:
                return True
        bx, by, cos, sin, hw, hh = self.arena.box_rows[self._boxes[c]].T
        dx, dy = x - bx, y - by
        lx, ly = cos * dx + sin * dy, -sin * dx + cos * dy
        if bool(((np.abs(lx) < hw) & (np.abs(ly) < hh)).any()):
            return True
        segments = self.arena.segments[self._segments[c]]
        return bool(len(segments)) and float(distances_to_segments(
            np.array([x]), np.array([y]), segments).min()) < self.margin


def start_poses(
    arena: Arena, robots: int, radius: float, rng: np.random.Generator, attempts: int = 20_000
) -> np.ndarray:
    """Poses (robots, 3) as x, y, heading: each robot clear of obstacles and of the others."""
    poses: list[tuple[float, float, float]] = []
    margin = radius + CLEARANCE
    obstacles = NearbyObstacles(arena, margin)
    side = 2 * margin * (1 + 1e-6)
    placed: dict[tuple[int, int], list[tuple[float, float]]] = {}
    for _ in range(attempts):
        if len(poses) == robots:
            break
        x = rng.uniform(margin, arena.width - margin)
        y = rng.uniform(margin, arena.height - margin)
        heading = rng.uniform(-math.pi, math.pi)
        if obstacles.blocked(x, y):
            continue
        ix, iy = math.floor(x / side), math.floor(y / side)
        if any(math.hypot(x - px, y - py) < 2 * margin
               for jx in (ix - 1, ix, ix + 1) for jy in (iy - 1, iy, iy + 1)
               for px, py in placed.get((jx, jy), ())):
            continue
        poses.append((x, y, heading))
        placed.setdefault((ix, iy), []).append((x, y))
    if len(poses) < robots:
        raise NoRoomError(f"placed {len(poses)} of {robots} robots")
    return np.array(poses, dtype=np.float64)
