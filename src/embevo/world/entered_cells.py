"""The coverage cells each robot's centre entered in a season, kept sparse.

A map of every cell per robot costs the arena's area for each robot: 10 cm cells of a
102.5 m arena are 1.05 million a robot, 10 GB for ten thousand robots. A robot enters
few of them in a season (about a hundred in a minute at the chapter's speeds), so the
compiled season writes down only the cells a robot enters, in order (its trail, one entry
when its centre leaves a cell, `world.exploration`), and a season's end turns each trail
into the set of its cells. Memory then grows with how far the robots drive, not with the
arena.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EnteredCells:
    """The cells (numbered ix * ny + iy on an nx x ny grid) that each robot of one arena
    entered: robot r's are `cells[start[r]:start[r + 1]]`, ascending, each once."""

    nx: int
    ny: int
    cells: np.ndarray
    start: np.ndarray

    @property
    def robots(self) -> int:
        return len(self.start) - 1

    def of(self, r: int) -> np.ndarray:
        """Robot r's cells, ascending."""
        return self.cells[self.start[r]:self.start[r + 1]]

    def cell_map(self, r: int) -> np.ndarray:
        """Robot r's cells as an (nx, ny) map of booleans."""
        out = np.zeros(self.nx * self.ny, dtype=bool)
        out[self.of(r)] = True
        return out.reshape(self.nx, self.ny)

    def _owners(self) -> np.ndarray:
        """The robot of each entry of `cells`."""
        return np.repeat(np.arange(self.robots), np.diff(self.start))

    def counts(self, reachable: np.ndarray) -> np.ndarray:
        """(R,): how many of each robot's cells are marked in `reachable` (nx, ny)."""
        inside = np.asarray(reachable, dtype=bool).ravel()[self.cells]
        return np.bincount(self._owners()[inside], minlength=self.robots)

    def union(self, live: Sequence[bool] | np.ndarray | None = None) -> np.ndarray:
        """The cells any robot entered, ascending; only the robots marked in `live` count,
        when it is given."""
        if live is None:
            return np.unique(self.cells)
        live = np.asarray(live, dtype=bool)
        if len(live) != self.robots:
            raise ValueError(f"live marks {len(live)} robots, the arena has {self.robots}")
        return np.unique(self.cells[live[self._owners()]])

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays a trajectory record stores (`from_arrays` reads them back)."""
        return {"visited_cells": self.cells.astype(np.int32),
                "visited_start": self.start.astype(np.int64),
                "visited_grid": np.array([self.nx, self.ny], dtype=np.int64)}

    @classmethod
    def from_arrays(cls, arrays) -> EnteredCells:
        """The cells of a stored record (`arrays`), checked: a record is data, and one
        that does not hold together is refused with ValueError."""
        grid = np.asarray(arrays["visited_grid"])
        cells = np.asarray(arrays["visited_cells"])
        start = np.asarray(arrays["visited_start"])
        if grid.shape != (2,) or min(grid) < 1 or start.ndim != 1 or len(start) < 1 \
                or cells.ndim != 1:
            raise ValueError("visited cells: grid, cells and starts of the wrong shape")
        if start[0] != 0 or start[-1] != len(cells) or np.any(np.diff(start) < 0):
            raise ValueError("visited cells: starts that do not cut the cells")
        if len(cells) and not 0 <= cells.min() <= cells.max() < grid[0] * grid[1]:
            raise ValueError("visited cells: a cell outside the grid")
        return cls(int(grid[0]), int(grid[1]), cells.astype(np.int64), start.astype(np.int64))


def cells_from_trails(trail: np.ndarray, entered: np.ndarray, nx: int,
                      ny: int) -> list[EnteredCells]:
    """One EnteredCells per arena from the trails (B, R, capacity) of which the first
    `entered` (B, R) entries are written."""
    arenas, robots, capacity = trail.shape
    written = np.arange(capacity) < entered[..., None]
    owner = np.broadcast_to(np.arange(arenas * robots).reshape(arenas, robots, 1),
                            trail.shape)[written]
    keys = np.unique(owner * (nx * ny) + trail[written])
    owner, cells = np.divmod(keys, nx * ny)
    bounds = np.searchsorted(owner, np.arange(arenas * robots + 1))
    return [EnteredCells(nx, ny, cells[bounds[b * robots]:bounds[(b + 1) * robots]],
                         bounds[b * robots:(b + 1) * robots + 1] - bounds[b * robots])
            for b in range(arenas)]
