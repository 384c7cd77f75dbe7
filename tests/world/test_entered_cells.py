"""The observer's sparse record of the cells each robot entered (`world.entered_cells`):
sets made from trails, coverage and joint coverage counted from them, and memory that
does not grow with the arena."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.commands import Command
from embevo.ramnet import CODE_COUNT
from embevo.world import BatchWorld, SensorModel
from embevo.world.arena import build_arena
from embevo.world.entered_cells import EnteredCells, cells_from_trails
from embevo.world.exploration import coverage, joint_coverage
from tests.kits.world import EXP1

QUIET = SensorModel(noise_sd=0.0, false_rate=0.0)


def test_trails_become_each_robots_cells_once_ascending():
    trail = np.zeros((2, 2, 6), dtype=np.int32)
    trail[0, 0, :5] = [4, 5, 4, 5, 9]   # back and forth: each cell once
    trail[0, 1, :1] = [2]               # never left its start cell
    trail[1, 0, :3] = [0, 1, 0]
    trail[1, 1, :6] = [11, 10, 11, 3, 3, 7]
    trail[0, 1, 1:] = 8                 # beyond what was written: ignored
    entered = np.array([[5, 1], [3, 6]])
    arenas = cells_from_trails(trail, entered, 3, 4)
    assert [a.of(r).tolist() for a in arenas for r in range(2)] == [
        [4, 5, 9], [2], [0, 1], [3, 7, 10, 11]]
    assert arenas[0].start.tolist() == [0, 3, 4] and arenas[1].start.tolist() == [0, 2, 6]
    reachable = np.ones((3, 4), dtype=bool)
    reachable.ravel()[[9, 11]] = False
    np.testing.assert_array_equal(coverage(arenas, reachable), [[2 / 10, 1 / 10],
                                                                [2 / 10, 3 / 10]])
    assert joint_coverage(arenas[1], reachable) == pytest.approx(5 / 10)
    assert joint_coverage(arenas[1], reachable, [True, False]) == pytest.approx(2 / 10)
    assert arenas[0].cell_map(0)[1, 0] and arenas[0].cell_map(0).sum() == 3
    with pytest.raises(ValueError, match="live marks 3 robots"):
        arenas[0].union([True, True, True])


def test_stored_cells_read_back_and_damaged_ones_are_refused():
    cells = EnteredCells(3, 4, np.array([4, 5, 9, 2]), np.array([0, 3, 4]))
    back = EnteredCells.from_arrays(cells.arrays())
    assert [back.of(r).tolist() for r in range(2)] == [[4, 5, 9], [2]]
    for damage, message in (({"visited_grid": np.array([0, 4])}, "wrong shape"),
                            ({"visited_start": np.array([1, 3, 4])}, "do not cut"),
                            ({"visited_cells": np.array([4, 5, 12, 2])}, "outside")):
        with pytest.raises(ValueError, match=message):
            EnteredCells.from_arrays({**cells.arrays(), **damage})


def test_the_observers_memory_is_the_same_in_a_large_arena_as_in_a_small_one():
    sizes = {}
    for side in (2.5, 100.0):
        arena = build_arena({"name": "open", "width": side, "height": side}, robots=6)
        world = BatchWorld(arena, EXP1, robots=6, seed=1, sensors=QUIET)
        world.configure(np.full((1, 6, CODE_COUNT), int(Command.FF), dtype=np.uint8))
        world.working_season(10.0)
        sizes[side] = sum(a.nbytes for a in world._observer if isinstance(a, np.ndarray))
    assert sizes[2.5] == sizes[100.0] < 200_000


def test_a_trail_grows_when_a_season_runs_longer_than_it_was_begun_for():
    arena = build_arena({"name": "open", "width": 2.5, "height": 2.5}, robots=1)
    whole, stepped = (BatchWorld(arena, EXP1, robots=1, seed=0, sensors=QUIET)
                      for _ in range(2))
    for world in (whole, stepped):
        world.pose[0, 0] = (0.35, 1.25, 0.0)
        world.configure(np.full((1, 1, CODE_COUNT), int(Command.FF), dtype=np.uint8))
    expected = whole.working_season(5.0).exploration
    score, distance = stepped.begin_season(10)
    for steps in (10, 90, 400):  # room for 10 steps, then two growths
        stepped.step(steps, score, distance)
    seen = stepped.exploration()
    assert stepped._observer.trail.shape[2] > 11
    assert seen.visited[0].of(0).tolist() == expected.visited[0].of(0).tolist()
    assert seen.coverage[0, 0] == expected.coverage[0, 0] == pytest.approx(14 / (23 * 23))
