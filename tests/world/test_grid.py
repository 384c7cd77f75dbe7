"""The obstacle grid as the kernels read it: each cell's edges copied in list order."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.world import load_arena
from embevo.world.grid import build_grid, cell_edges
from embevo.world.tiling import population_arena


@pytest.mark.parametrize("robots", [6, 96])
def test_a_cells_edges_are_its_listed_segments_then_its_discs(robots):
    arena = population_arena(load_arena("complex"), robots)
    grid = build_grid(arena, 0.36)
    edges, edges_at = cell_edges(grid, arena.segments, arena.discs)
    assert edges_at.shape == (grid.nx * grid.ny + 1, 2)
    assert len(edges) == len(grid.seg_ids) + len(grid.disc_ids) == edges_at[-1, 0]
    listed = 0
    for c in range(grid.nx * grid.ny):
        segments = grid.seg_ids[grid.seg_start[c]:grid.seg_start[c + 1]]
        discs = grid.disc_ids[grid.disc_start[c]:grid.disc_start[c + 1]]
        start, middle, end = edges_at[c, 0], edges_at[c, 1], edges_at[c + 1, 0]
        assert np.array_equal(edges[start:middle], arena.segments[segments])
        assert np.array_equal(edges[middle:end, :3], arena.discs[discs])
        assert not edges[middle:end, 3].any()
        listed += len(segments) + len(discs)
    assert listed == len(edges) > 0
