import math

import numba
import numpy as np
import pytest

from embevo.world import SensorModel
from embevo.world.noise import (
    keyed_normal,
    keyed_normal_bound,
    keyed_normal_may_reach,
    step_key,
)
from tests.kits.world import open_arena, world_with

WALL_X = 3.0


def code_at(free, setting, sensor=0, **noise):
    """The 2-bit code of `sensor` with a wall `free` m from the body's edge in its direction."""
    arena = open_arena(6.0, walls=[((WALL_X, 0.5), (WALL_X, 5.5))])
    heading = -math.radians(45 * sensor)
    world = world_with(arena, [(WALL_X - 0.1 - free, 3.0, heading)],
                       sensors=SensorModel(range_setting=setting, **noise))
    code = int(world.read_sensors()[0, 0])
    return (code >> (2 * sensor)) & 0b11, code


A, AB = 0b01, 0b11  # line a only ("far"), lines a and b ("near")


@pytest.mark.parametrize("free,short,medium,long", [
    (0.02, AB, AB, AB),
    (0.05, A, AB, AB),
    (0.10, 0, A, AB),
    (0.14, 0, A, A),
    (0.20, 0, 0, A),
    (0.30, 0, 0, 0),
])
def test_each_range_setting_gives_the_expected_code(free, short, medium, long):
    for setting, expected in (("short", short), ("medium", medium), ("long", long)):
        assert code_at(free, setting)[0] == expected, setting


@pytest.mark.parametrize("sensor", range(8))
def test_every_sensor_sees_in_its_own_direction(sensor):
    post = (3.0, 3.0)  # a thin post 5 cm from the body's edge in sensor k's direction
    angle = math.radians(45 * sensor) + 0.2
    gap = 0.1 + 0.05 + 0.01
    pose = (post[0] - gap * math.cos(angle), post[1] - gap * math.sin(angle), 0.2)
    world = world_with(open_arena(6.0, cylinders=[(post, 0.01)]), [pose])
    assert int(world.read_sensors()[0, 0]) == AB << (2 * sensor)


def test_a_robot_is_seen_by_another_robots_sensor():
    world = world_with(open_arena(5.0), [(2.0, 2.5, 0.0), (2.26, 2.5, math.pi / 2)])
    codes = world.read_sensors()[0]
    assert codes[0] & 0b11 == AB                 # S1 of robot 0 sees robot 1, 6 cm away
    assert (codes[1] >> (2 * 2)) & 0b11 == AB    # S3 (+90 deg) of robot 1 sees robot 0


def test_a_disabled_sensor_reads_zero():
    arena = open_arena(6.0, walls=[((WALL_X, 0.5), (WALL_X, 5.5))])
    world = world_with(arena, [(WALL_X - 0.15, 3.0, 0.0)])
    assert world.read_sensors()[0, 0] & 0b11 == AB
    enabled = np.ones(8, bool)
    enabled[0] = False
    world.configure(world.tables, enabled=enabled)
    assert world.read_sensors()[0, 0] & 0b11 == 0


def test_without_noise_readings_are_exact_and_repeat():
    readings = {code_at(0.0749, "medium")[1] for _ in range(5)}
    assert len(readings) == 1
    assert readings.pop() & 0b11 == AB
    assert code_at(0.0751, "medium")[0] == A


def test_noise_is_seeded_and_blurs_the_threshold():
    def reads(seed):
        arena = open_arena(6.0, walls=[((WALL_X, 0.5), (WALL_X, 5.5))])
        world = world_with(arena, [(WALL_X - 0.1 - 0.075, 3.0, 0.0)],
                           sensors=SensorModel(noise_sd=0.01), seed=seed)
        out = []
        for t in range(200):
            world.clock[0] = t
            out.append(int(world.read_sensors()[0, 0]) & 0b11)
        return out

    first = reads(1)
    assert first == reads(1)
    assert first != reads(2)
    assert 0.3 < np.mean([c == AB for c in first]) < 0.7


def test_false_readings_happen_at_their_rate():
    arena = open_arena(6.0)
    world = world_with(arena, [(3.0, 3.0, 0.0)], sensors=SensorModel(false_rate=0.05))
    hits = 0
    for t in range(2000):
        world.clock[0] = t
        hits += bin(int(world.read_sensors()[0, 0]) & 0x5555).count("1")
    assert 0.04 < hits / (2000 * 8) < 0.06


@numba.njit(cache=True)
def _draws_and_bounds(count: int, seed: int):
    draws, bounds = np.zeros(count), np.zeros(count)
    for i in range(count):
        key = step_key(np.uint64(seed), np.int64(i // 64))
        draws[i] = keyed_normal(key, i % 64 // 8, i % 8)
        bounds[i] = keyed_normal_bound(key, i % 64 // 8, i % 8)
    return draws, bounds


def test_a_noise_draws_bound_holds_and_is_tight_enough_to_skip_most_draws():
    draws, bounds = _draws_and_bounds(1_000_000, 7)
    assert (np.abs(draws) <= bounds).all()
    assert abs(draws).max() > 4.0
    assert 0.95 < draws.std() < 1.05
    assert np.mean(bounds < 2.0) > 0.8


@numba.njit(cache=True)
def _may_reach(count: int, seed: int, scale: float, sizes: np.ndarray):
    reach = np.zeros(count, dtype=np.bool_)
    for i in range(count):
        key = step_key(np.uint64(seed), np.int64(i // 64))
        reach[i] = keyed_normal_may_reach(key, i % 64 // 8, i % 8, scale, sizes[i])
    return reach


def test_a_noise_draw_said_not_to_reach_a_size_never_does_and_most_far_sizes_are_ruled_out():
    count, scale = 1_000_000, 0.005
    draws = _draws_and_bounds(count, 11)[0]
    sizes = scale * np.abs(np.random.default_rng(3).normal(0.0, 2.0, count))
    sizes[:1000] = scale * np.abs(draws[:1000])
    reach = _may_reach(count, 11, scale, sizes)
    assert (np.abs(scale * draws)[~reach] < sizes[~reach]).all()
    assert reach[:1000].all()
    assert (np.abs(scale * draws) >= sizes).sum() > 100_000
    far = sizes > 3.0 * scale
    assert 0.9 < 1.0 - reach[far].mean() < 0.97


def test_the_clearance_field_never_exceeds_the_true_clearance():
    from embevo.world import load_arena
    from embevo.world.clearance import clearance_field

    rng = np.random.default_rng(4)
    for name in ("complex", "simple", "complex-x4"):
        arena = load_arena(name, robots=24 if "x4" in name else 6)
        field = clearance_field(arena)
        for x, y in rng.uniform(0, arena.width, size=(3000, 2)):
            true = arena.clearance(x, y)
            inside = any(np.hypot(x - cx, y - cy) < r for cx, cy, r in arena.discs)
            bound = field.at(x, y)
            assert bound <= (-1e-12 if inside else true)
            assert bound > min(true, 1.0) - 0.05 or inside
