"""The clearance field of a static arena: for each cell of a fine grid, a distance that no
point of the cell is nearer than to any wall or obstacle edge.

Built once per arena. Most robot-steps have nothing within sensor range, and the field
answers that in one lookup: a robot whose cell's clearance exceeds its reach needs no
ray cast against the arena and no contact test with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from embevo.world.arena import Arena
from embevo.world.geometry import cell_of, distances_to_segments
from embevo.world.kernel_data import Geometry, Scratch

CLEARANCE_CELL = 0.025
"""Cell side of the field (m): a cell's bound is its centre's distance less 1.8 cm."""
CLEARANCE_CAP = 1.0
"""Clearances are kept up to this (m); no reach of a robot comes near it."""
CELL_ROUNDING = 1e-9
"""Added to a cell's half-diagonal (m): a point that rounding files in a neighbouring cell
(`geometry.cell_of` multiplies by the inverse of the side) is still bounded."""


@dataclass(frozen=True)
class ClearanceField:
    """`lower[ix * ny + iy]`: no point of cell (ix, iy) is within this of an edge (m).
    Inside a cylinder the distance counts as negative: the body is in it."""

    cell: float
    nx: int
    ny: int
    lower: np.ndarray

    def at(self, x: float, y: float) -> float:
        """The bound for the cell holding (x, y), as the kernels read it."""
        return float(self.lower[cell_of(x, y, self.cell, self.nx, self.ny)])


def clearance_field(arena: Arena, cell: float = CLEARANCE_CELL,
                    cap: float = CLEARANCE_CAP) -> ClearanceField:
    """The field of `arena`. Each obstacle updates only the cells within `cap` of its
    bounding box, so building costs the obstacles' area of influence, not the arena's."""
    nx, ny = math.ceil(arena.width / cell), math.ceil(arena.height / cell)
    half_diagonal = cell * math.sqrt(2) / 2 + CELL_ROUNDING
    lower = np.full((nx, ny), cap, dtype=np.float64)
    reach = cap + half_diagonal

    def update(x0: float, y0: float, x1: float, y1: float, distance) -> None:
        ix = slice(max(0, math.floor((x0 - reach) / cell)),
                   min(nx, math.floor((x1 + reach) / cell) + 1))
        iy = slice(max(0, math.floor((y0 - reach) / cell)),
                   min(ny, math.floor((y1 + reach) / cell) + 1))
        cx = (np.arange(nx)[ix] + 0.5) * cell
        cy = (np.arange(ny)[iy] + 0.5) * cell
        gx, gy = np.meshgrid(cx, cy, indexing="ij")
        bound = distance(gx.ravel(), gy.ravel()).reshape(gx.shape) - half_diagonal
        np.minimum(lower[ix, iy], bound, out=lower[ix, iy])

    for s in arena.segments:
        update(min(s[0], s[2]), min(s[1], s[3]), max(s[0], s[2]), max(s[1], s[3]),
               lambda px, py, row=s[None, :]: distances_to_segments(px, py, row)[:, 0])
    for x, y, r in arena.discs:
        update(x - r, y - r, x + r, y + r,
               lambda px, py, x=x, y=y, r=r: np.hypot(px - x, py - y) - r)
    stored = lower.ravel().astype(np.float32)
    stored = np.where(stored > lower.ravel(), np.nextafter(stored, np.float32(-np.inf)),
                      stored)
    return ClearanceField(cell, nx, ny, np.ascontiguousarray(stored, dtype=np.float32))


@numba.njit(cache=True, error_model="numpy", inline="always")
def clearance_at(x: float, y: float, geometry: Geometry) -> float:
    """The clearance field's bound for the fine cell holding (x, y), in a kernel."""
    return geometry.clearance[cell_of(x, y, geometry.clear_cell, geometry.clear_nx,
                                      geometry.clear_ny)]


MOVED_SLACK = 1e-9
"""Kept (m) between a bound carried along a robot's path and the distance it is tested
against, beyond any rounding of the path's length."""


@numba.njit(cache=True, error_model="numpy", inline="always")
def carried_bound_rules_out(x: float, y: float, distance: float, r: int,
                            scratch: Scratch) -> bool:
    """Whether robot r's last reading of the clearance field, carried to (x, y), still
    says that nothing of the arena lies within `distance` (`arena_may_be_near`)."""
    moved = abs(x - scratch.clear_x[r]) + abs(y - scratch.clear_y[r])
    return scratch.clear_bound[r] - moved > distance + MOVED_SLACK


@numba.njit(cache=True, error_model="numpy", inline="always")
def arena_may_be_near(x: float, y: float, distance: float, r: int, geometry: Geometry,
                      scratch: Scratch) -> bool:
    """Whether a wall or obstacle edge may lie within `distance` of (x, y), robot r's
    centre: whether the clearance field's bound there is at most `distance`.

    The distance to the arena's edges changes no faster than the point moves, so robot
    r's last reading of the field (`scratch.clear_bound`, read at `clear_x`, `clear_y`)
    less how far it is from there (|dx| + |dy|, no less than the straight line) is still
    a bound. While that stays above `distance` the field is not read: among thousands of
    robots each reading would be a cache miss. Otherwise the field is read again here
    and the reading kept. What a robot senses and touches is the same either way: the
    bound only spares looking at what is too far to matter."""
    if carried_bound_rules_out(x, y, distance, r, scratch):
        return False
    bound = clearance_at(x, y, geometry)
    scratch.clear_x[r], scratch.clear_y[r], scratch.clear_bound[r] = x, y, bound
    return bound <= distance
