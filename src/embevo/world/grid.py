"""A uniform grid over the arena listing, per cell, the obstacles a robot there can touch
or see, so that each robot tests a handful of edges instead of all of them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from embevo.world.arena import Arena
from embevo.world.geometry import segment_distance

CELL = 0.25
"""Cell side in m."""


@dataclass(frozen=True)
class ObstacleGrid:
    """Compressed per-cell lists: cell c's segments are seg_ids[seg_start[c]:seg_start[c+1]]."""

    cell: float
    nx: int
    ny: int
    seg_start: np.ndarray
    seg_ids: np.ndarray
    disc_start: np.ndarray
    disc_ids: np.ndarray


def build_grid(arena: Arena, reach: float) -> ObstacleGrid:
    """The grid for robots whose centre reaches `reach` m (body radius + sensor range)."""
    nx, ny = math.ceil(arena.width / CELL), math.ceil(arena.height / CELL)
    half_diagonal = CELL * math.sqrt(2) / 2
    seg_lists, disc_lists = [], []
    for ix in range(nx):
        for iy in range(ny):
            cx, cy = (ix + 0.5) * CELL, (iy + 0.5) * CELL
            limit = reach + half_diagonal + 1e-6
            seg_lists.append([i for i, s in enumerate(arena.segments)
                              if segment_distance(cx, cy, *s) <= limit])
            disc_lists.append([i for i, (x, y, r) in enumerate(arena.discs)
                               if math.hypot(cx - x, cy - y) - r <= limit])

    def compress(lists: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
        starts = np.zeros(len(lists) + 1, dtype=np.int64)
        starts[1:] = np.cumsum([len(x) for x in lists])
        flat = [i for x in lists for i in x]
        return starts, np.array(flat, dtype=np.int64)

    seg_start, seg_ids = compress(seg_lists)
    disc_start, disc_ids = compress(disc_lists)
    return ObstacleGrid(CELL, nx, ny, seg_start, seg_ids, disc_start, disc_ids)
