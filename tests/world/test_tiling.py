"""Arenas for larger populations: the chapter's arena tiled, density kept."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.world import load_arena
from embevo.world.placement import start_poses
from embevo.world.tiling import arena_toml, population_arena, tiled_layout, tiles_for
from tests.kits.world import TILED_ARENAS


@pytest.mark.parametrize("name,robots", sorted(TILED_ARENAS.items()))
def test_shipped_tilings_are_what_the_generator_makes(name, robots):
    base = load_arena("complex")
    shipped = load_arena(name, robots=robots)
    made = population_arena(base, robots)
    assert shipped.layout == made.layout
    k = tiles_for(robots)
    assert (shipped.width, shipped.height) == (2.5 * k, 2.5 * k)
    assert len(shipped.layout.walls) == k * k * len(base.layout.walls)
    assert len(shipped.discs) == k * k * len(base.discs)
    assert shipped.obstacle_perimeter() == pytest.approx(k * k * base.obstacle_perimeter())
    density = robots / (shipped.width * shipped.height)
    assert density == pytest.approx(6 / 2.5**2)


def test_an_arena_file_written_loads_back_as_the_same_layout(tmp_path):
    layout = tiled_layout(load_arena("simple").layout, 3)
    path = tmp_path / "simple-x9.toml"
    path.write_text(arena_toml(layout, "nine simple arenas"))
    loaded = load_arena(path, robots=54)
    assert loaded.layout == layout
    poses = start_poses(loaded, 54, 0.1, np.random.default_rng(0))
    assert poses.shape == (54, 3)


@pytest.mark.parametrize("robots", [0, 5, 7, 12, 25, 100])
def test_populations_that_do_not_tile_are_refused_with_the_sizes_that_do(robots):
    with pytest.raises(ValueError, match="allowed: 6, 24, 54, 96"):
        tiles_for(robots)


def test_a_tiling_too_large_for_an_arena_is_refused_naming_the_limits():
    with pytest.raises(ValueError, match="25392 obstacles.*at most 25000 obstacles"):
        tiled_layout(load_arena("complex").layout, 46)
    with pytest.raises(ValueError, match="162.5 x 162.5 m arena.*160.0 m sides"):
        tiled_layout(load_arena("simple").layout, 65)
