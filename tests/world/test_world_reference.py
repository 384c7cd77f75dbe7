"""The fast world against the brute-force reference (tests/world/reference_world.py): the
grids, the clearance field, the robot grid and the networks asked code by code must
change nothing the robots sense or do."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from embevo.fitness import new_state, rules_named
from embevo.ramnet import UNSEEN, Networks, NetworkSpec, compile_tables, connectivity_matrix
from embevo.world import BatchWorld, SensorModel, load_arena
from embevo.world.sensors import ray_offsets
from tests.world.reference_world import reference_code, reference_step

ARENAS = ("complex", "simple", "complex-x16")
NOISES = {"off": SensorModel("medium"),
          "on": SensorModel("medium", noise_sd=0.005, false_rate=0.001)}
POSE_BATCH = 2000
"""Arenas in one world of the sensing test: 12,000 poses a batch."""


@numba.njit(cache=True)
def reference_codes(pose, clock, seeds, code_mask, radius, offsets, rays, sensor_range,
                    noise_sd, false_rate, segments, discs):
    codes = np.zeros(code_mask.shape, dtype=np.int64)
    for b in range(pose.shape[0]):
        for r in range(pose.shape[1]):
            codes[b, r] = reference_code(pose[b], r, radius, offsets, rays, sensor_range,
                                         noise_sd, false_rate, segments, discs, seeds[b],
                                         clock[b]) & code_mask[b, r]
    return codes


def scatter(world: BatchWorld, rng: np.random.Generator) -> None:
    """Random poses anywhere in the arena; in half the arenas the six robots crowd into a
    0.7 m square, so that they see (and overlap) each other."""
    b, r = world.arenas, world.robots
    w, h = world.arena.width, world.arena.height
    x, y = rng.uniform(0, w, (b, r)), rng.uniform(0, h, (b, r))
    crowd = rng.random(b) < 0.5
    cx, cy = rng.uniform(0.35, w - 0.35, b), rng.uniform(0.35, h - 0.35, b)
    x[crowd] = cx[crowd, None] + rng.uniform(-0.35, 0.35, (crowd.sum(), r))
    y[crowd] = cy[crowd, None] + rng.uniform(-0.35, 0.35, (crowd.sum(), r))
    world.pose = np.stack([x, y, rng.uniform(-np.pi, np.pi, (b, r))], axis=-1)
    world.clock = rng.integers(0, 1 << 40, b)


@pytest.mark.parametrize("name", ARENAS)
def test_sensing_gives_the_brute_force_codes_on_a_million_poses(name):
    arena = load_arena(name, robots=6)
    rng = np.random.default_rng(11)
    seen, compared = 0, 0
    for noise, sensors in NOISES.items():
        world = BatchWorld(arena, rules_named("chapter-exp1"), arenas=POSE_BATCH, robots=6,
                           seed=3, sensors=sensors)
        offsets = ray_offsets(sensors.angles, sensors.beam)
        for _ in range(84):
            scatter(world, rng)
            fast = world.read_sensors()
            slow = reference_codes(world.pose, world.clock, world.seeds, world.code_mask,
                                   world.body.radius, offsets, sensors.beam.shape[0],
                                   sensors.range, sensors.noise_sd, sensors.false_rate,
                                   arena.segments, arena.discs)
            mismatch = np.argwhere(fast != slow)
            assert not len(mismatch), (noise, mismatch[:3], world.pose[tuple(mismatch[0][:1])])
            compared += fast.size
            seen += int((fast != 0).sum())
    assert compared >= 2 * 1_000_000
    assert seen > compared // 10


def random_networks(arenas: int, robots: int, seed: int):
    rng = np.random.default_rng(seed)
    spec = NetworkSpec()
    connectivity = np.stack([connectivity_matrix(spec, rng) for _ in range(arenas)])
    bits = rng.integers(0, 2, size=(arenas, robots, spec.total_bits), dtype=np.uint8)
    tables = np.stack([compile_tables(spec, connectivity[b], bits[b]) for b in range(arenas)])
    return Networks(spec, connectivity, bits), tables


@pytest.mark.parametrize("name,robots", [("complex", 6), ("simple", 6), ("complex-x4", 24)])
def test_a_working_season_is_the_reference_world_step_for_step(name, robots):
    arena = load_arena(name, robots=robots)
    networks, tables = random_networks(2, robots, seed=robots)
    sensors = NOISES["on"]
    fast, slow = (BatchWorld(arena, rules_named("chapter-exp1"), arenas=2, robots=robots,
                             seed=5, sensors=sensors) for _ in range(2))
    fast.configure(networks=networks)
    collisions = 0
    for _ in range(12):
        scores = [new_state(2 * robots, fast._params).reshape(2, robots, -1) for _ in "ab"]
        distances = [np.zeros((2, robots)) for _ in "ab"]
        fast.step(250, scores[0], distances[0])
        reference_step(slow, tables, 250, scores[1], distances[1])
        for field in ("pose", "status", "clock"):
            np.testing.assert_array_equal(getattr(fast, field), getattr(slow, field), field)
        np.testing.assert_array_equal(scores[0], scores[1])
        np.testing.assert_array_equal(distances[0], distances[1])
        collisions += int(fast.status[..., 8].sum())
    assert collisions > 0


def test_a_network_asked_code_by_code_answers_as_its_compiled_table():
    networks, tables = random_networks(2, 6, seed=9)
    world = BatchWorld(load_arena("complex"), rules_named("chapter-exp1"), arenas=2,
                       robots=6, seed=1, sensors=NOISES["on"])
    world.configure(networks=networks)
    world.working_season(30.0)
    asked = world.tables != UNSEEN
    assert 20 < asked.sum() < asked.size // 100
    np.testing.assert_array_equal(world.tables[asked], tables[asked])


def test_tables_and_networks_are_given_one_way_and_tables_hold_commands():
    world = BatchWorld(load_arena("simple"), rules_named("chapter-exp1"), robots=2)
    networks, tables = random_networks(1, 2, seed=2)
    with pytest.raises(ValueError, match="not both"):
        world.configure(tables, networks=networks)
    with pytest.raises(ValueError, match="commands 0..6"):
        world.configure(np.full_like(tables, UNSEEN))


def test_the_records_of_exp3_are_those_of_the_reference_world(tmp_path, monkeypatch):
    from embevo.experiment.config import load_config, parse_config
    from tests.kits.runs import records, run_to_end

    data = load_config("exp3").model_dump(mode="json")
    data["experiment"].update(generations=3, replicates=2)
    data["season"]["seconds"] = 20.0
    data["record"]["trajectory_replicates"] = []
    config = parse_config(data)
    run_to_end(config, tmp_path / "fast")

    configure = BatchWorld.configure

    def configure_with_tables(world, tables=None, enabled=None, levels=None, networks=None,
                              walkers=None):
        configure(world, tables, enabled, levels, networks, walkers)
        spec, bits = networks.spec, networks.bits
        world.reference_tables = np.stack([compile_tables(spec, networks.connectivity[b],
                                                          bits[b]) for b in range(len(bits))])

    def reference(world, steps, score, distance, rec=None):
        reference_step(world, world.reference_tables, steps, score, distance)

    monkeypatch.setattr(BatchWorld, "configure", configure_with_tables)
    monkeypatch.setattr(BatchWorld, "step", reference)
    run_to_end(config, tmp_path / "reference")
    fast, slow = records(tmp_path / "fast"), records(tmp_path / "reference")
    assert len(fast[0]) == 3 * 2 * 6
    # the reference steps no observer: the exploration measures (the robots' last two
    # columns, the seasons' last one) are checked against trajectories in
    # tests/world/test_exploration.py
    assert [r[:-2] for r in fast[0]] == [r[:-2] for r in slow[0]]
    assert fast[1] == slow[1] and fast[3] == slow[3]
    assert [r[:-1] for r in fast[2]] == [r[:-1] for r in slow[2]]
