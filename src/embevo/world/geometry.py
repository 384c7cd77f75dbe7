"""Compiled geometric primitives: closest points, ray casts against segments and discs."""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.world.kernel_data import kernel_part


@kernel_part()
def closest_on_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float):
    """The point of segment a-b closest to p."""
    ex, ey = bx - ax, by - ay
    length2 = ex * ex + ey * ey
    t = 0.0 if length2 == 0.0 else ((px - ax) * ex + (py - ay) * ey) / length2
    t = t if t > 0.0 else 0.0
    t = t if t < 1.0 else 1.0
    return ax + t * ex, ay + t * ey


@numba.njit(cache=True, error_model="numpy")
def segment_distance(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Distance from point p to segment a-b."""
    cx, cy = closest_on_segment(px, py, ax, ay, bx, by)
    return math.hypot(px - cx, py - cy)


@kernel_part()
def segment_distance2(px: float, py: float, ax: float, ay: float, bx: float,
                      by: float) -> float:
    """The square of `segment_distance`, for cheap comparisons with a margin."""
    cx, cy = closest_on_segment(px, py, ax, ay, bx, by)
    return (px - cx) * (px - cx) + (py - cy) * (py - cy)


@kernel_part()
def axis_cell(v: float, per_metre: float, n: int) -> int:
    """The cell along one axis holding coordinate v, cells `1 / per_metre` wide, clamped
    to 0..n-1."""
    i = np.int64(v * per_metre)
    i = i if i > 0 else 0
    return i if i < n - 1 else n - 1


@numba.njit(cache=True, error_model="numpy")
def cell_of(x: float, y: float, cell: float, nx: int, ny: int) -> int:
    """The index ix * ny + iy of the cell of side `cell` holding (x, y) in an nx x ny grid,
    clamped to the grid (every grid of the world is laid out so)."""
    per_metre = 1.0 / cell
    return axis_cell(x, per_metre, nx) * ny + axis_cell(y, per_metre, ny)


SQUARED_SLACK = 1e-12
"""Relative slack that keeps a squared-distance test on the safe side of its rounding."""


@kernel_part()
def farther_than(dx: float, dy: float, limit: float) -> bool:
    """Whether (dx, dy) is surely longer than `limit`: a cheap test before an exact one,
    wrong only by answering False for lengths within rounding of the limit."""
    return dx * dx + dy * dy > limit * limit * (1.0 + SQUARED_SLACK)


@kernel_part()
def ray_segment(ox: float, oy: float, dx: float, dy: float,
                ax: float, ay: float, bx: float, by: float) -> float:
    """Distance along the unit ray o + t d to segment a-b; infinity when it misses."""
    ex, ey = bx - ax, by - ay
    denom = dx * ey - dy * ex
    if abs(denom) < 1e-12:
        return math.inf
    wx, wy = ax - ox, ay - oy
    t = (wx * ey - wy * ex) / denom
    u = (wx * dy - wy * dx) / denom
    if t < 0.0 or u < 0.0 or u > 1.0:
        return math.inf
    return t


@kernel_part()
def ray_disc(ox: float, oy: float, dx: float, dy: float,
             cx: float, cy: float, r: float) -> float:
    """Distance along the unit ray o + t d to the edge of disc (c, r); infinity on a miss."""
    fx, fy = ox - cx, oy - cy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    if disc < 0.0:
        return math.inf
    root = math.sqrt(disc)
    t = -b - root
    if t >= 0.0:
        return t
    if c <= 0.0:
        return 0.0
    return math.inf


def distances_to_segments(px: np.ndarray, py: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance from each point (P,) to each segment (S, 4): (P, S), vectorised with numpy
    for building arenas; the same formula as `segment_distance`."""
    px, py = np.asarray(px, dtype=np.float64)[:, None], np.asarray(py, dtype=np.float64)[:, None]
    ax, ay, bx, by = (segments[None, :, k] for k in range(4))
    ex, ey = bx - ax, by - ay
    length2 = ex * ex + ey * ey
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(length2 == 0.0, 0.0, ((px - ax) * ex + (py - ay) * ey) / length2)
    t = np.minimum(1.0, np.maximum(0.0, t))
    return np.hypot(px - (ax + t * ex), py - (ay + t * ey))
