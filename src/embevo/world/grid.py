"""A uniform grid over the arena listing, per cell, the obstacles a robot there can touch
or see, so that each robot tests a handful of edges instead of all of them.

The kernels read the lists as `cell_edges` lays them out: each cell's edges copied one
after another, so a robot reads its cell's in one run of memory. Among thousands of
robots spread over a large arena, following ids into the obstacle arrays costs a cache
miss an edge; the copies cost a few more megabytes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from embevo.world.arena import Arena
from embevo.world.geometry import distances_to_segments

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
    """The grid for robots whose centre reaches `reach` m (body radius + sensor range).

    A cell lists an obstacle when the obstacle comes within `reach` of any point of the
    cell (tested from the cell's centre with half its diagonal added). Each obstacle is
    tested only against the cells of its own bounding box grown by that limit.
    """
    nx, ny = math.ceil(arena.width / CELL), math.ceil(arena.height / CELL)
    limit = reach + CELL * math.sqrt(2) / 2 + 1e-6
    segments, discs = arena.segments, arena.discs

    def cells_near(x0: float, y0: float, x1: float, y1: float, distance) -> np.ndarray:
        ix = np.arange(max(0, math.floor((x0 - limit) / CELL)),
                       min(nx, math.floor((x1 + limit) / CELL) + 1))
        iy = np.arange(max(0, math.floor((y0 - limit) / CELL)),
                       min(ny, math.floor((y1 + limit) / CELL) + 1))
        gx, gy = np.meshgrid(ix, iy, indexing="ij")
        gx, gy = gx.ravel(), gy.ravel()
        near = distance((gx + 0.5) * CELL, (gy + 0.5) * CELL) <= limit
        return (gx * ny + gy)[near]

    seg_lists: list[list[int]] = [[] for _ in range(nx * ny)]
    disc_lists: list[list[int]] = [[] for _ in range(nx * ny)]
    for i, s in enumerate(segments):
        row = s[None, :]
        for c in cells_near(min(s[0], s[2]), min(s[1], s[3]), max(s[0], s[2]),
                            max(s[1], s[3]), lambda x, y, row=row:
                            distances_to_segments(x, y, row)[:, 0]):
            seg_lists[c].append(i)
    for i, (x, y, r) in enumerate(discs):
        for c in cells_near(x - r, y - r, x + r, y + r,
                            lambda px, py, x=x, y=y, r=r: np.hypot(px - x, py - y) - r):
            disc_lists[c].append(i)

    def compress(lists: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
        starts = np.zeros(len(lists) + 1, dtype=np.int64)
        starts[1:] = np.cumsum([len(x) for x in lists])
        flat = [i for x in lists for i in x]
        return starts, np.array(flat, dtype=np.int64)

    seg_start, seg_ids = compress(seg_lists)
    disc_start, disc_ids = compress(disc_lists)
    return ObstacleGrid(CELL, nx, ny, seg_start, seg_ids, disc_start, disc_ids)


def cell_edges(grid: ObstacleGrid, segments: np.ndarray,
               discs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid's lists with the obstacles copied in, as the kernels read them: `edges`
    (rows, 4), for each cell its segments (ax, ay, bx, by) in list order, then its discs
    (x, y, radius, 0); `edges_at` (cells + 1, 2), the first row of cell c's segments and
    of its discs (its discs end where cell c + 1's segments begin)."""
    cells = grid.nx * grid.ny
    seg_counts, disc_counts = np.diff(grid.seg_start), np.diff(grid.disc_start)
    first = np.zeros(cells + 1, dtype=np.int64)
    first[1:] = np.cumsum(seg_counts + disc_counts)
    edges_at = np.stack([first, first + np.append(seg_counts, 0)], axis=1)
    edges = np.zeros((int(first[-1]), 4))
    cell_of_seg = np.repeat(np.arange(cells), seg_counts)
    seg_rows = first[cell_of_seg] + np.arange(len(grid.seg_ids)) - grid.seg_start[cell_of_seg]
    edges[seg_rows] = segments[grid.seg_ids]
    cell_of_disc = np.repeat(np.arange(cells), disc_counts)
    disc_rows = (edges_at[cell_of_disc, 1] + np.arange(len(grid.disc_ids))
                 - grid.disc_start[cell_of_disc])
    edges[disc_rows, :3] = discs[grid.disc_ids]
    return np.ascontiguousarray(edges), np.ascontiguousarray(edges_at)
