"""The robot grid: which robots are near which, found through cells, never all pairs.

(Kernels here and in the world read a record's fields into locals before their loops:
numba counts references on every field read, which inside a loop costs more than the
work.)

Robots are filed into cells of the robot grid (a linked list per cell); the robots near
robot r are those filed in r's cell and the eight around it. Filing and clearing cost
one operation per robot, so the cost per robot-step does not grow with the population.
The grid's lists have a border of cells in which no robot is filed, so that every cell
has eight around it: finding them needs neither a division nor a bounds test.
"""

from __future__ import annotations

import numba
import numpy as np

from embevo.world.geometry import axis_cell
from embevo.world.kernel_data import Geometry, Scratch


@numba.njit(cache=True, error_model="numpy", inline="always")
def file_robots(pose: np.ndarray, geometry: Geometry, scratch: Scratch) -> None:
    """File every robot of one arena (pose (R, 3)) into its cell (clamped to the grid,
    as `geometry.cell_of` clamps; numbered with the border: (nx + 2) x (ny + 2) lists)."""
    head, next_, home = scratch.head, scratch.next, scratch.home
    cell, nx, ny = geometry.robot_cell, geometry.robot_nx, geometry.robot_ny
    per_metre = 1.0 / cell
    for r in range(pose.shape[0]):
        ix = axis_cell(pose[r, 0], per_metre, nx) + 1
        iy = axis_cell(pose[r, 1], per_metre, ny) + 1
        c = ix * (ny + 2) + iy
        home[r] = c
        next_[r] = head[c]
        head[c] = r


@numba.njit(cache=True, error_model="numpy", inline="always")
def clear_robots(robots: int, scratch: Scratch) -> None:
    """Empty the cells `file_robots` filled (only those: the grid may be large)."""
    head, home = scratch.head, scratch.home
    for r in range(robots):
        head[home[r]] = -1


@numba.njit(cache=True, error_model="numpy", inline="always")
def neighbours(r: int, above: bool, geometry: Geometry, scratch: Scratch) -> int:
    """Fill `scratch.near` with the filed robots in r's cell and the eight around it,
    other than r (only those numbered above r when `above`), in ascending order; return
    how many. Ascending order makes pairwise work run in the order all pairs would."""
    head, next_, near = scratch.head, scratch.next, scratch.near
    stride = geometry.robot_ny + 2
    home = scratch.home[r]
    count = 0
    for side in range(-1, 2):
        below = home + side * stride - 1
        for c in range(below, below + 3):
            q = head[c]
            while q >= 0:
                if q > r or (q != r and not above):
                    k = count
                    while k > 0 and near[k - 1] > q:
                        near[k] = near[k - 1]
                        k -= 1
                    near[k] = q
                    count += 1
                q = next_[q]
    return count
