import math

import numba
import numpy as np
import pytest

from embevo.fitness import STATE_FIELDS
from embevo.ramnet import Networks, NetworkSpec, connectivity_matrix
from embevo.world import ArenaError, BatchWorld, SensorModel, load_arena
from embevo.world.arena import arena_files, build_arena
from embevo.world.placement import NoRoomError, start_poses
from embevo.world.recording import Recording, buffers
from tests.kits.world import EXP1, TILED_ARENAS, random_tables

SPEC = NetworkSpec()


def test_arena_b_of_a_batch_follows_its_trajectory_alone():
    arena = load_arena("complex")
    seeds = [np.random.SeedSequence(100 + b) for b in range(4)]
    tables = random_tables(np.random.default_rng(1), 24).reshape(4, 6, -1)
    noisy = SensorModel(noise_sd=0.005, false_rate=0.002)
    batch = BatchWorld(arena, EXP1, arenas=4, seed=seeds, sensors=noisy)
    batch.configure(tables)
    alone = BatchWorld(arena, EXP1, arenas=1, seed=[seeds[2]], sensors=noisy)
    alone.configure(tables[2:3])
    for _ in range(2):
        together = batch.working_season(20.0)
        single = alone.working_season(20.0)
        np.testing.assert_array_equal(batch.pose[2], alone.pose[0])
        np.testing.assert_array_equal(together.fitness[2], single.fitness[0])
        np.testing.assert_array_equal(together.collisions[2], single.collisions[0])


def test_same_seed_same_season_and_state_restores():
    arena = load_arena("simple")
    tables = random_tables(np.random.default_rng(2), 6)
    worlds = [BatchWorld(arena, EXP1, seed=9, sensors=SensorModel(noise_sd=0.005))
              for _ in range(2)]
    for w in worlds:
        w.configure(tables)
    saved = worlds[0].state()
    first = worlds[0].working_season(10.0)
    worlds[1].restore(saved)
    second = worlds[1].working_season(10.0)
    np.testing.assert_array_equal(first.fitness, second.fitness)
    np.testing.assert_array_equal(worlds[0].pose, worlds[1].pose)


def test_a_world_restored_to_new_headings_senses_and_moves_as_a_fresh_one():
    arena = load_arena("complex")
    tables = random_tables(np.random.default_rng(5), 6)
    used, fresh = (BatchWorld(arena, EXP1, seed=3, sensors=SensorModel(noise_sd=0.005))
                   for _ in range(2))
    for w in (used, fresh):
        w.configure(tables)
    used.working_season(5.0)
    turned = used.state()
    turned["pose"][..., 2] = np.remainder(turned["pose"][..., 2] + 2.0, 2 * np.pi) - np.pi
    used.restore(turned)
    fresh.restore(turned)
    np.testing.assert_array_equal(used.read_sensors(), fresh.read_sensors())
    again, first = used.working_season(5.0), fresh.working_season(5.0)
    np.testing.assert_array_equal(used.pose, fresh.pose)
    np.testing.assert_array_equal(again.fitness, first.fitness)
    np.testing.assert_array_equal(again.distance, first.distance)


def test_recording_follows_the_bodies():
    world = BatchWorld(load_arena("simple"), EXP1, arenas=3, seed=4)
    world.configure(random_tables(np.random.default_rng(3), 6))
    result = world.working_season(5.0, record=Recording(every=10, arenas=(1, 2)))
    trajectory = result.trajectory
    assert trajectory.pose.shape == (2, 50, 6, 3)
    assert np.abs(trajectory.pose[1, -1, :, :2] - world.pose[2, :, :2]).max() < 0.03
    assert world.working_season(1.0).trajectory is None
    with pytest.raises(ValueError, match="arenas 0..2"):
        world.working_season(1.0, record=Recording(arenas=(5,)))


def test_start_poses_are_seeded_clear_and_apart():
    arena = load_arena("complex")
    a = BatchWorld(arena, EXP1, arenas=8, seed=5).pose
    b = BatchWorld(arena, EXP1, arenas=8, seed=5).pose
    np.testing.assert_array_equal(a, b)
    for poses in a:
        for x, y, _ in poses:
            assert arena.clearance(x, y) > 0.1 and not arena.inside_obstacle(x, y)
        gaps = np.linalg.norm(poses[:, None, :2] - poses[None, :, :2], axis=-1)
        assert gaps[~np.eye(6, dtype=bool)].min() > 0.2


CHAPTER_ARENAS = ("complex", "simple")
@pytest.mark.parametrize("name", CHAPTER_ARENAS)
def test_every_chapter_arena_loads_and_is_25_m(name):
    arena = load_arena(name)
    assert (arena.width, arena.height) == (2.5, 2.5)
    assert arena.obstacle_perimeter() > 0


def test_shipped_arenas_are_the_two_of_the_chapter_and_their_tilings():
    assert set(arena_files()) == {*CHAPTER_ARENAS, *TILED_ARENAS}
    simple, complex_ = load_arena("simple"), load_arena("complex")
    assert complex_.obstacle_perimeter() >= 2 * simple.obstacle_perimeter()


@pytest.mark.parametrize("data,message", [
    ({"name": "x", "cylinders": [{"centre": [2.45, 1.0], "radius": 0.1}]}, "cylinders[0]"),
    ({"name": "x", "walls": [{"start": [0.5, 0.5], "end": [3.0, 0.5]}]}, "walls[0].end"),
    ({"name": "x", "boxes": [{"centre": [1, 1], "size": [0.3, 0.3], "colour": 1}]},
     "boxes.0.colour"),
    ({"name": "x", "cylinders": [{"centre": [1.0, 1.0], "radius": -1}]}, "cylinders.0.radius"),
    ({"name": "x", "width": 0.5, "height": 0.5}, "no room for 6 robots"),
])
def test_bad_arenas_are_rejected_naming_the_field(data, message):
    with pytest.raises(ArenaError, match=message.replace("[", r"\[").replace(".", r"\.")):
        build_arena(data, "test.toml")


def test_unknown_arena_name_lists_the_shipped_ones(tmp_path):
    with pytest.raises(ArenaError, match="shipped: complex, complex-x16, complex-x1681, "
                                         "complex-x169, complex-x4, complex-x64, simple"):
        load_arena("maze")
    with pytest.raises(ArenaError, match="does not exist"):
        load_arena(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = ")
    with pytest.raises(ArenaError, match="not valid TOML"):
        load_arena(bad)


def obstacle_outlines(arena, per_edge=60):
    """Points along each obstacle's outline (outer walls, walls, boxes, cylinders)."""
    t = np.linspace(0, 1, per_edge)[:, None]
    segments = arena.segments
    outlines = [np.concatenate([s[:2] + t * (s[2:] - s[:2]) for s in segments[:4]])]
    k = 4
    for _ in arena.layout.walls:
        outlines.append(segments[k, :2] + t * (segments[k, 2:] - segments[k, :2]))
        k += 1
    for _ in arena.layout.boxes:
        outlines.append(np.concatenate([s[:2] + t * (s[2:] - s[:2]) for s in segments[k:k + 4]]))
        k += 4
    angles = np.linspace(0, 2 * np.pi, 4 * per_edge)
    for x, y, r in arena.discs:
        outlines.append(np.stack([x + r * np.cos(angles), y + r * np.sin(angles)], axis=1))
    return outlines


@pytest.mark.parametrize("name", [*CHAPTER_ARENAS, "complex-x4"])
def test_shipped_arenas_have_no_slot_that_traps_a_robot(name):
    """complex-x4 has every seam a tiling makes (side by side, one above the other,
    corner to corner); the larger tilings repeat them."""
    arena = load_arena(name)
    outlines = obstacle_outlines(arena)
    diameter = 0.2
    for i in range(len(outlines)):
        for j in range(i + 1, len(outlines)):
            gap = np.linalg.norm(outlines[i][:, None] - outlines[j][None], axis=-1).min()
            assert not 0.9 * diameter <= gap < 1.4 * diameter, (i, j, gap)


def test_step_refuses_arrays_the_kernel_would_overrun():
    """The compiled kernel does not check bounds: a supervisor state of another width
    would corrupt memory, so `step` refuses it."""
    world = BatchWorld(load_arena("simple"), EXP1, arenas=1, robots=2)
    with pytest.raises(ValueError, match="fitness.new_state"):
        world.step(1, np.zeros((1, 2, 4), dtype=np.int64), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="distance"):
        world.step(1, np.zeros((1, 2, len(STATE_FIELDS)), dtype=np.int64), np.zeros((2, 1)))


def test_one_compiled_season_serves_every_batch_and_configuration():
    """The season kernel is compiled for the types of its records: a world whose arrays
    differed in type (read-only, another layout) by batch size or configuration would
    compile a second kernel, seconds more on a cold cache."""
    arena = load_arena("simple")
    rng = np.random.default_rng(5)
    connectivity = connectivity_matrix(SPEC, rng)
    kinds = set()
    for arenas in (1, 3):
        bits = rng.integers(0, 2, size=(arenas, 6, SPEC.total_bits), dtype=np.uint8)
        for how in ("networks", "tables", "restored"):
            world = BatchWorld(arena, EXP1, arenas=arenas, seed=arenas)
            if how == "tables":
                world.configure(random_tables(rng, arenas * 6).reshape(arenas, 6, -1))
            else:
                world.configure(networks=Networks(SPEC, connectivity, bits))
            if how == "restored":
                world.restore(world.state())
            for recording in (None, Recording(every=5, arenas=(arenas - 1,))):
                score, distance = world.begin_season()
                rec = buffers(recording, arenas, 6, 20)
                kinds.add(tuple(numba.typeof(a) for a in world.kernel_arguments(score, distance,
                                                                                rec)))
    assert len(kinds) == 1


def brute_force_start_poses(arena, robots, radius, rng, attempts=20_000):
    """Start placement trying every candidate against every obstacle and placed robot."""
    poses, margin = [], radius + 0.03
    for _ in range(attempts):
        if len(poses) == robots:
            break
        x = rng.uniform(margin, arena.width - margin)
        y = rng.uniform(margin, arena.height - margin)
        heading = rng.uniform(-math.pi, math.pi)
        if arena.inside_obstacle(x, y) or arena.clearance(x, y) < margin:
            continue
        if any(math.hypot(x - px, y - py) < 2 * margin for px, py, _ in poses):
            continue
        poses.append((x, y, heading))
    return np.array(poses)


@pytest.mark.parametrize("name,robots", [("complex", 6), ("simple", 6), ("complex-x16", 96),
                                         ("complex-x4", 24)])
def test_start_poses_are_those_of_trying_every_obstacle_and_robot(name, robots):
    arena = load_arena(name)
    crowded = 4 * robots  # a crowd, so that robots are refused for each other too
    for seed in range(4):
        for count in (robots, crowded):
            expected = brute_force_start_poses(arena, count, 0.1, np.random.default_rng(seed))
            if len(expected) < count:
                with pytest.raises(NoRoomError):
                    start_poses(arena, count, 0.1, np.random.default_rng(seed))
                continue
            np.testing.assert_array_equal(
                start_poses(arena, count, 0.1, np.random.default_rng(seed)), expected)
