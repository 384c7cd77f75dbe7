"""One arena's robots stepped in lanes, one thread a lane (`world.lanes`): the same
records as one thread from the same compiled kernel (a lane's working arrays have the
types of the first lane's), the gate the lanes meet at, and when lanes are used."""

import threading

import numba
import numpy as np
import pytest

from embevo.ramnet import Networks, connectivity_matrix
from embevo.world import BatchWorld, SensorModel, contacts, load_arena
from embevo.world import lanes as lanes_module
from embevo.world.lanes import lane_robots, lane_scratch, lanes_for, meet, new_gates
from embevo.world.recording import Recording
from tests.kits.world import EXP1, SPEC


@numba.njit(nogil=True)
def _count_in_step(gate, lanes, lane, counts, meetings):
    """Each lane counts up its own entry; after every meeting all entries are equal.
    How many meetings saw them unequal."""
    wrong = 0
    for _ in range(meetings):
        counts[lane] += 1
        meet(gate, lanes)
        for other in range(lanes):
            if counts[other] != counts[lane]:
                wrong += 1
        meet(gate, lanes)
    return wrong


@pytest.mark.parametrize("lanes", [2, 3])
def test_lanes_meeting_at_a_gate_see_what_each_wrote_before(lanes):
    """Three lanes on a two-core machine: a lane waits for one that has no core yet."""
    gate, counts = new_gates(1)[0], np.zeros(lanes, dtype=np.int64)
    wrong = [0] * lanes

    def lane(k):
        wrong[k] = _count_in_step(gate, lanes, k, counts, 20_000)

    threads = [threading.Thread(target=lane, args=(k,)) for k in range(lanes)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wrong == [0] * lanes
    assert counts.tolist() == [20_000] * lanes
    assert gate[:2].tolist() == [0, 40_000]


def test_lanes_cover_the_robots_once_in_order():
    for robots in (7, 1000, 1014):
        for lanes in (1, 2, 3):
            runs = [lane_robots(robots, k, lanes) for k in range(lanes)]
            assert runs[0][0] == 0 and runs[-1][1] == robots
            assert all(a[1] == b[0] for a, b in zip(runs, runs[1:], strict=False))
            assert max(b - a for a, b in runs) - min(b - a for a, b in runs) <= 1


def test_lanes_only_for_large_arenas_when_threads_would_idle():
    assert lanes_for(arenas=1, robots=6, threads=2) == 1
    assert lanes_for(arenas=1, robots=999, threads=2) == 1
    assert lanes_for(arenas=1, robots=1014, threads=2) == 2
    assert lanes_for(arenas=1, robots=10086, threads=2) == 2
    assert lanes_for(arenas=1, robots=10086, threads=8) == 8
    assert lanes_for(arenas=1, robots=1600, threads=8) == 3
    assert lanes_for(arenas=2, robots=10086, threads=2) == 1
    assert lanes_for(arenas=3, robots=10086, threads=8) == 2


def _season(lane_robots_fewest, threads, monkeypatch, shared_search=False):
    """A 10 s season of 90 robots in the complex arena tiled 4 x 4 (noisy sensors, random
    networks, recorded), with lanes of at least `lane_robots_fewest` robots (sharing the
    contacts' first search for candidates if `shared_search`)."""
    monkeypatch.setattr(lanes_module, "LANE_ROBOTS", lane_robots_fewest)
    monkeypatch.setattr(contacts, "SHARED_SEARCH", 90 if shared_search else 10_000)
    monkeypatch.setattr(numba, "get_num_threads", lambda: threads)
    rng = np.random.default_rng(11)
    networks = Networks(SPEC, connectivity_matrix(SPEC, rng)[None],
                        rng.integers(0, 2, size=(1, 90, SPEC.total_bits), dtype=np.uint8))
    world = BatchWorld(load_arena("complex-x16"), EXP1, robots=90, seed=11,
                       sensors=SensorModel("medium", noise_sd=0.005, false_rate=0.001))
    world.configure(networks=networks)
    first = world.working_season(10.0, record=Recording(every=7, arenas=(0,)))
    second = world.working_season(3.3)
    return world, first, second


@pytest.mark.parametrize(("threads", "shared_search"), [(2, False), (2, True), (3, True)])
def test_a_season_in_lanes_records_what_one_thread_records(threads, shared_search,
                                                            monkeypatch):
    alone, *alone_results = _season(10_000, threads, monkeypatch)
    in_lanes, *lanes_results = _season(20, threads, monkeypatch, shared_search)
    assert lanes_for(1, 90, threads) == threads
    for one, many in zip(alone_results, lanes_results, strict=True):
        for field in ("fitness", "collisions", "distance", "command_steps"):
            assert np.array_equal(getattr(one, field), getattr(many, field)), field
        assert np.array_equal(one.exploration.coverage, many.exploration.coverage)
        assert np.array_equal(one.exploration.loop_share, many.exploration.loop_share,
                              equal_nan=True)
        cells, lanes_cells = one.exploration.visited[0], many.exploration.visited[0]
        assert np.array_equal(cells.cells, lanes_cells.cells)
        assert np.array_equal(cells.start, lanes_cells.start)
    assert alone_results[0].collisions.sum() > 0
    for field in ("pose", "command", "code", "touching"):
        assert np.array_equal(getattr(alone_results[0].trajectory, field),
                              getattr(lanes_results[0].trajectory, field)), field
    one_state, many_state = alone.state(), in_lanes.state()
    assert one_state.keys() == many_state.keys()
    for key in one_state:
        assert np.array_equal(one_state[key], many_state[key], equal_nan=True), key
    world = in_lanes
    scratch = world.kernel_arguments(*world.begin_season())[6]
    assert numba.typeof(lane_scratch(scratch)) == numba.typeof(scratch)
