import math
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
import pytest

from embevo.commands import Command
from embevo.fitness import rules_named
from embevo.ramnet import CODE_COUNT
from embevo.world import BatchWorld, load_arena
from embevo.world.contacts import resolve_contacts
from embevo.world.kernel_data import scratch_row
from embevo.world.lanes import lane_scratch, new_gates
from embevo.world.recording import Recording
from embevo.world.season import COLLISIONS, DRIVE_LEFT, SECTOR, TURN_LEFT
from tests.kits.world import EXP1, advance, open_arena, world_with
from tests.world.reference_world import reference_contacts


def segment_distances(points, segments):
    """Distance from each point (..., 2) to each segment (S, 4): (..., S)."""
    p = points[..., None, :]
    a, b = segments[:, :2], segments[:, 2:]
    e = b - a
    t = np.clip(((p - a) * e).sum(-1) / (e * e).sum(-1), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * e), axis=-1)


def test_100000_random_steps_no_overlap_and_nobody_leaves():
    arena = load_arena("complex")
    world = BatchWorld(arena, EXP1, arenas=1, robots=6, seed=3)
    rng = np.random.default_rng(3)
    tables = rng.integers(0, 7, size=(6, CODE_COUNT), dtype=np.uint8)
    tables[:3] = 0  # three robots drive blind, ramming walls, obstacles and each other
    world.configure(tables)
    result = world.working_season(1000.0, record=Recording(every=1, arenas=(0,)))
    xy = result.trajectory.pose[0, :, :, :2].astype(np.float64)
    assert xy.shape == (100_000, 6, 2)
    r = world.body.radius
    walls = segment_distances(xy, arena.segments)
    assert walls.min() > r - 1e-3
    discs = np.linalg.norm(xy[:, :, None, :] - arena.discs[:, :2], axis=-1) - arena.discs[:, 2]
    assert discs.min() > r - 1e-3
    pair = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    pair[:, np.arange(6), np.arange(6)] = np.inf
    assert pair.min() > 2 * r - 1e-3
    inside = (xy >= r - 1e-3) & (xy <= np.array([arena.width, arena.height]) - r + 1e-3)
    assert inside.all()
    assert result.collisions[0, :3].min() > 300  # the blind ones hit things, often


@pytest.mark.parametrize("sector", range(12))
def test_a_collision_at_each_bearing_reports_its_sector(sector):
    centre, radius = (5.0, 5.0), 0.1
    arena = open_arena(10.0, cylinders=[(centre, radius)])
    heading = 0.3
    bearing = heading + math.radians(30 * sector)
    gap = 0.1 + radius - 0.0005
    pose = (centre[0] - gap * math.cos(bearing), centre[1] - gap * math.sin(bearing), heading)
    world = world_with(arena, [pose], Command.TLS1)
    advance(world, 1)
    assert world.status[0, 0, COLLISIONS] == 1
    assert world.status[0, 0, SECTOR] == sector


def test_after_a_rescue_the_robot_is_clear_and_the_network_drives_again():
    arena = open_arena(4.0, walls=[((3.0, 0.5), (3.0, 3.5))])
    world = world_with(arena, [(2.5, 2.0, 0.0)], Command.FF)
    steps = 0
    while world.status[0, 0, COLLISIONS] == 0:
        advance(world, 1)
        steps += 1
        assert steps < 1000
    assert world.status[0, 0, SECTOR] == 0
    while world.status[0, 0, DRIVE_LEFT] > 0 or world.status[0, 0, TURN_LEFT] > 0:
        advance(world, 1)
    x, y, heading = world.pose[0, 0]
    assert 3.0 - x > 0.1 + 0.01                       # clear of the wall
    assert abs(math.atan2(math.sin(heading), math.cos(heading))) > math.radians(90)
    before = world.pose[0, 0, :2].copy()
    distance = advance(world, 20)                    # FF again, away from the wall
    assert distance[0, 0] == pytest.approx(20 * 0.0026, rel=0.01)
    assert world.pose[0, 0, 0] < before[0]
    assert world.status[0, 0, COLLISIONS] == 1


def test_alone_in_open_space_driving_ff_for_60_s_scores_4696():
    world = world_with(open_arena(30.0), [(5.0, 15.0, 0.0)], Command.FF)
    result = world.working_season(60.0)
    assert result.fitness[0, 0] == 4696
    assert result.collisions[0, 0] == 0
    assert result.distance[0, 0] == pytest.approx(15.6, rel=0.01)


def test_a_robot_hit_by_another_counts_a_collision_too():
    world = world_with(open_arena(5.0), [(2.0, 2.5, 0.0), (2.5, 2.5, 0.0)], Command.FF)
    world.configure(np.stack([np.zeros(CODE_COUNT), np.full(CODE_COUNT, 1)]).astype(np.uint8))
    advance(world, 200)
    assert world.status[0, 0, COLLISIONS] >= 1 and world.status[0, 1, COLLISIONS] >= 1


def test_figure6_rules_run_in_the_world():
    world = BatchWorld(open_arena(30.0), rules_named("chapter-figure6"), arenas=1, robots=1)
    world.pose[0, 0] = (5.0, 15.0, 0.0)
    world.configure(np.zeros((1, CODE_COUNT), dtype=np.uint8))
    assert world.working_season(60.0).fitness[0, 0] == 60


def test_a_robot_wedged_between_two_walls_spins_free_instead_of_bouncing():
    slot = open_arena(3.0, walls=[((1.0, 0.2), (1.0, 2.8)), ((1.205, 0.2), (1.205, 2.8))])
    world = world_with(slot, [(1.1025, 1.5, 0.0)], Command.FF)  # facing the right wall
    advance(world, 1000)
    # bouncing between the walls would be a collision every 2 cm of rescue drive: 500 in 10 s;
    # spinning free it only grazes the slot's sides as it drives along it
    assert world.status[0, 0, COLLISIONS] <= 60
    assert abs(world.pose[0, 0, 1] - 1.5) > 0.05


@numba.njit(cache=True, nogil=True)
def _resolve_lane(pose, radius, geometry, scratch, lane, lanes, gate):
    resolve_contacts(pose, radius, geometry, scratch_row(scratch, 0), lane, lanes, gate)


def _resolve(pose, radius, geometry, scratch, lanes, shared):
    """The contacts of one arena resolved in `lanes` lanes, each on a thread of its own,
    sharing the first pass's search for candidates if `shared`."""
    gate = new_gates(1, lanes, shared)[0]
    works = [scratch] + [lane_scratch(scratch) for _ in range(lanes - 1)]
    with ThreadPoolExecutor(lanes) as threads:
        list(threads.map(lambda lane: _resolve_lane(pose, radius, geometry, works[lane], lane,
                                                    lanes, gate), range(lanes)))


def crowd(rng, robots, spacing, jitter):
    """Robots on a square lattice of `spacing` (m) from (1, 1), each moved by up to
    `jitter` along each axis: bodies 0.2 m across pressed together, to be pushed apart."""
    side = math.ceil(math.sqrt(robots))
    cells = np.stack(np.divmod(np.arange(robots), side), axis=1).astype(float)
    xy = 1.0 + cells * spacing + rng.uniform(-jitter, jitter, (robots, 2))
    return np.concatenate([xy, rng.uniform(-math.pi, math.pi, (robots, 1))], axis=1)


@pytest.mark.parametrize(("spacing", "jitter", "wall"), [
    (0.2, 0.001, 0.899), (0.2, 0.0025, 0.899), (0.2, 0.015, 0.899), (0.2, 0.001, 0.905)])
@pytest.mark.parametrize("capacity", [None, 3])
@pytest.mark.parametrize(("lanes", "shared"), [(1, False), (2, False), (2, True), (3, True)])
def test_contacts_push_as_every_pair_does_in_four_passes(spacing, jitter, wall, capacity,
                                                         lanes, shared):
    """Crowds pressed together by up to a few millimetres (later passes push the pairs
    listed in the first: what pushes there are less than half the margin) or centimetres
    (pushes farther than that: the later passes find pairs through the grid, from the
    pair where the limit was crossed on), with room for the candidates or for three only,
    in one lane or in lanes, which may share the first pass's search for candidates:
    positions, contacts and their directions are those of pushing every pair, then every
    robot out of every edge, four times (tests/world/reference_world.py)."""
    rng = np.random.default_rng(11)
    arena = open_arena(4.0, cylinders=[((3.05, 2.0), 0.15)], walls=[((0.5, wall), (3.5, wall))])
    radius = 0.1
    for robots in (12, 30, 49):
        poses = crowd(rng, robots, spacing, jitter)
        world = world_with(arena, poses)
        scratch = world._scratch
        if capacity is not None:
            scratch = scratch._replace(pairs=np.zeros((1, capacity, 2), dtype=np.int64))
        mine = poses.copy()
        _resolve(mine, radius, world._geometry, scratch, lanes, shared)
        theirs = poses.copy()
        touching, angle = np.zeros(robots, dtype=np.bool_), np.zeros(robots)
        reference_contacts(theirs, radius, arena.segments, arena.discs, touching, angle)
        assert np.array_equal(mine, theirs)
        assert np.array_equal(scratch.touching[0], touching)
        assert touching.sum() >= robots // 2
        assert np.array_equal(scratch.contact_angle[0][touching], angle[touching])
