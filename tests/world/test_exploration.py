"""The observer's exploration measures (coverage, loop share, joint coverage): robots with
known paths give the values worked out by hand, and the compiled season gives what a
trajectory recorded every step gives."""

import math

import numba
import numpy as np
import pytest

from embevo.commands import Command
from embevo.ramnet import CODE_COUNT
from embevo.world import BatchWorld, SensorModel, load_arena
from embevo.world.arena import build_arena
from embevo.world.entered_cells import EnteredCells
from embevo.world.exploration import COVER_CELL, enclosing_radius, joint_coverage, reachable_cells
from tests.kits.world import EXP1, random_tables
from tests.world.reference_exploration import trajectory_exploration

EMPTY = build_arena({"name": "empty", "width": 2.5, "height": 2.5}, robots=1)
INNER = 23 * 23
"""Reachable cells of the empty 2.5 m arena: every cell but the outer ring, where no point
lies a body radius (0.1 m) from the wall."""
QUIET = SensorModel(noise_sd=0.0, false_rate=0.0)


def lone_robot(command: Command, pose, seconds: float):
    world = BatchWorld(EMPTY, EXP1, arenas=1, robots=1, seed=0, sensors=QUIET)
    world.pose[0, 0] = pose
    world.configure(np.full((1, 1, CODE_COUNT), int(command), dtype=np.uint8))
    return world, world.working_season(seconds)


def test_the_empty_arena_is_reachable_but_for_its_rim():
    reachable = reachable_cells(EMPTY, 0.1)
    assert reachable.shape == (25, 25)
    assert reachable.sum() == INNER
    assert not reachable[0].any() and not reachable[:, -1].any()


def test_obstacles_take_their_cells_and_a_body_radius_around_them():
    arena = build_arena({"name": "box", "width": 2.5, "height": 2.5,
                         "boxes": [{"centre": [1.25, 1.25], "size": [0.5, 0.5]}],
                         "cylinders": [{"centre": [0.5, 0.5], "radius": 0.15}]}, robots=1)
    reachable = reachable_cells(arena, 0.1)
    # the box covers x, y in [1.0, 1.5]; a centre fits only 0.1 m away, at x <= 0.9 or
    # x >= 1.6: cells 9..15 lost along the box's sides, the corner cells keep room (their
    # outer corner is 0.14 m from the box's corner), cells 8 and 16 keep room
    lost = np.ones((7, 7), dtype=bool)
    lost[[0, 0, -1, -1], [0, -1, 0, -1]] = False
    np.testing.assert_array_equal(~reachable[9:16, 9:16], lost)
    assert reachable[8, 12] and reachable[16, 12] and reachable[12, 8] and reachable[12, 16]
    # the cylinder's centre cell and its neighbours within 0.25 m are lost
    assert not reachable[5, 5] and not reachable[4, 5] and not reachable[5, 4]
    assert reachable[2, 5] and reachable[5, 8]


def test_a_robot_circling_on_trl_loops_in_every_window_and_covers_eight_cells():
    # TRL brakes the right wheel: the centre circles the wheel at half the wheel base
    # (8.5 cm). Around (1.25, 1.25) that circle crosses the 8 cells around the centre cell
    # and stays out of the centre cell itself; it travels 0.13 m/s, 0.65 m in 5 s
    world, season = lone_robot(Command.TRL, (1.25, 1.25 + 0.085, 0.0), 60.0)
    assert season.exploration.coverage[0, 0] == pytest.approx(8 / INNER)
    assert season.exploration.loop_share[0, 0] == 1.0
    visited = season.exploration.cell_map(0, 0)
    assert visited[11:14, 11:14].sum() == 8 and not visited[12, 12]
    assert season.collisions[0, 0] == 0


def test_a_robot_driving_straight_enters_each_cell_on_its_line_and_never_loops():
    # FF at 0.26 m/s for 5 s from x = 0.35: 1.3 m, to x = 1.65, cells 3..16 of row 12
    world, season = lone_robot(Command.FF, (0.35, 1.25, 0.0), 5.0)
    assert world.pose[0, 0, 0] == pytest.approx(1.65)
    assert season.exploration.coverage[0, 0] == pytest.approx(14 / INNER)
    assert season.exploration.cell_map(0, 0)[3:17, 12].all()
    assert season.exploration.loop_share[0, 0] == 0.0


def test_a_robot_bouncing_off_the_walls_covers_its_legs_and_never_loops():
    # FF at 0.3 rad towards the east wall, 0.4 m away: the first leg ends at x = 2.4
    # (the body's edge on the wall), y = 1.25 + 0.4 tan(0.3); then rescues turn it away
    world, season = lone_robot(Command.FF, (2.0, 1.25, 0.3), 60.0)
    e = season.exploration
    first_leg = {(int(x * 10), int((1.25 + (x - 2.0) * math.tan(0.3)) * 10))
                 for x in np.linspace(2.0, 2.399, 50)}
    assert all(e.cell_map(0, 0)[c] for c in first_leg)
    assert season.collisions[0, 0] >= 5
    assert e.loop_share[0, 0] == 0.0
    assert e.coverage[0, 0] > 40 / INNER


def test_a_robot_standing_still_covers_its_start_cell_and_never_loops():
    world, season = lone_robot(Command.TLS1, (1.25, 1.25, 0.0), 60.0)
    assert season.exploration.coverage[0, 0] == pytest.approx(1 / INNER)
    assert season.exploration.loop_share[0, 0] == 0.0


def test_a_season_shorter_than_a_window_has_no_loop_share():
    _, season = lone_robot(Command.TRL, (1.25, 1.335, 0.0), 4.0)
    assert math.isnan(season.exploration.loop_share[0, 0])


def square(side: float, laps: int, per_side: int = 125) -> np.ndarray:
    corners = np.array([[0, 0], [side, 0], [side, side], [0, side], [0, 0]]) + 1.0
    legs = [np.linspace(corners[i], corners[i + 1], per_side, endpoint=False)
            for i in range(4)]
    path = np.concatenate(legs * laps)
    return np.vstack([path, corners[:1]])


def test_hand_made_paths_give_hand_computed_loops():
    reachable = reachable_cells(EMPTY, 0.1)
    # a square of side 0.25 m traced once per 5 s (500 steps): 1 m travelled, its corners
    # 0.177 m from its centre: a loop. Side 0.3 m: corners 0.212 m away: no loop, though
    # its bounding box (0.3 m) alone could not tell
    small = square(0.25, 12)
    assert len(small) == 6001
    assert trajectory_exploration(small, reachable, 0.01)[1] == 1.0
    assert trajectory_exploration(square(0.3, 12), reachable, 0.01)[1] == 0.0
    # back and forth along 0.35 m: dithering, a loop (0.175 m from the middle)
    line = np.concatenate([np.linspace(0, 0.35, 250, endpoint=False),
                           np.linspace(0.35, 0, 250, endpoint=False)] * 12 + [[0.0]])
    dither = np.stack([1.0 + line, np.full_like(line, 1.25)], axis=1)
    cover, loops = trajectory_exploration(dither, reachable, 0.01)
    assert loops == 1.0
    assert cover == pytest.approx(4 / INNER)  # x from 1.0 to 1.35: cells 10..13
    # the same back and forth but only 0.1 m long travels 0.2 m a window: no loop
    short = np.stack([1.0 + line * 0.1 / 0.35, np.full_like(line, 1.25)], axis=1)
    assert trajectory_exploration(short, reachable, 0.01)[1] == 0.0
    # half the windows circling, half driving away
    circle = 1.25 + 0.1 * np.stack([np.cos(np.linspace(0, 2 * np.pi, 501)),
                                    np.sin(np.linspace(0, 2 * np.pi, 501))], axis=1)
    away = circle[-1] + np.linspace(0, 1, 501)[:, None] * np.array([1.0, 0.0])
    assert trajectory_exploration(np.vstack([circle, away[1:]]), reachable, 0.01)[1] == 0.5


@numba.njit
def _enclosing(points, order):
    return enclosing_radius(points, order)


def brute_force_radius(points: np.ndarray) -> float:
    best = math.inf
    n = len(points)
    centres = [(points[i] + points[j]) / 2 for i in range(n) for j in range(i + 1, n)]
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                a, b, c = points[i], points[j] - points[i], points[k] - points[i]
                d = 2 * (b[0] * c[1] - b[1] * c[0])
                if abs(d) > 1e-12:
                    b2, c2 = b @ b, c @ c
                    centres.append(a + np.array([c[1] * b2 - b[1] * c2,
                                                 b[0] * c2 - c[0] * b2]) / d)
    for centre in centres:
        best = min(best, float(np.hypot(*(points - centre).T).max()))
    return best


def test_the_compiled_enclosing_circle_is_the_smallest():
    rng = np.random.default_rng(7)
    for trial in range(40):
        n = int(rng.integers(2, 25))
        points = rng.normal(size=(n, 2)) * rng.uniform(0.01, 0.3)
        if trial % 4 == 0:  # points on a line, and repeated points
            points[:, 1] = 2 * points[:, 0]
            points[-1] = points[0]
        order = rng.permutation(n).astype(np.int64)
        assert _enclosing(points, order) == pytest.approx(brute_force_radius(points), rel=1e-9)


def test_the_season_gives_what_a_trajectory_recorded_every_step_gives():
    arena = load_arena("complex")
    rng = np.random.default_rng(11)
    tables = random_tables(rng, 12).reshape(2, 6, -1)
    tables[:, 0] = int(Command.TRL)  # sure loops beside the random robots
    tables[:, 1] = int(Command.TLL)
    noisy = SensorModel(noise_sd=0.005, false_rate=0.001)
    whole, stepped = (BatchWorld(arena, EXP1, arenas=2, seed=5, sensors=noisy)
                      for _ in range(2))
    for world in (whole, stepped):
        world.configure(tables)
    expected = whole.working_season(60.0).exploration
    score, distance = stepped.begin_season()
    positions = [stepped.pose[..., :2].copy()]
    for _ in range(6000):
        stepped.step(1, score, distance)
        positions.append(stepped.pose[..., :2].copy())
    positions = np.stack(positions)
    seen = stepped.exploration()
    np.testing.assert_array_equal(seen.coverage, expected.coverage)
    np.testing.assert_array_equal(seen.loop_share, expected.loop_share)
    loops = set()
    for b in range(2):
        for r in range(6):
            cover, share = trajectory_exploration(positions[:, b, r], stepped.reachable, 0.01)
            assert cover == expected.coverage[b, r]
            assert share == expected.loop_share[b, r]
            loops.add(share)
    assert len(loops) >= 3 and 1.0 in loops  # robots that loop, some of the time, never


def test_joint_coverage_counts_the_cells_any_live_robot_entered():
    reachable = np.ones((2, 2), dtype=bool)
    reachable[1, 1] = False
    visited = EnteredCells(2, 2, np.array([0, 3, 1, 3, 2]), np.array([0, 2, 4, 5]))
    assert joint_coverage(visited, reachable) == 1.0
    assert joint_coverage(visited, reachable, live=[True, True, False]) == pytest.approx(2 / 3)
    assert joint_coverage(visited, reachable, live=[False, False, False]) == 0.0
    assert COVER_CELL == 0.1
