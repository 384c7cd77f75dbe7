import numpy as np
import pytest

from embevo.radio.frames import Done, MatingCall, Start, Stop, airtime, decode
from embevo.radio.medium import MediumConfig
from embevo.seeding import generator
from embevo.selection import STRATEGIES, plan_by_id
from tests.kits.mating import Population

FAULTY = MediumConfig(loss=0.2, corruption=0.05, duplication=0.05)


def central_plan(population, fitness, generation, ids=None):
    """What selection.py computes from the same scores, centrally."""
    controls = [c for c in population.controls if ids is None or c.node_id in ids]
    strategy = population.rules.strategy
    ids = [c.node_id for c in controls]
    scores = [strategy.score(c.history) for c in controls]
    return plan_by_id(strategy, ids, [fitness[i] for i in ids], scores,
                      generator(population.rules.shared_seed, generation))


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
def test_lossless_decentralised_season_equals_the_central_plan(strategy):
    population = Population(strategy, seed=11)
    for _ in range(1000):
        generation = population.generation
        fitness, _ = population.season()
        plan = central_plan(population, fitness, generation)
        for control in population.controls:
            outcome = control.outcomes[-1]
            assert (outcome.role, outcome.partner) == (plan[control.node_id].kind,
                                                       plan[control.node_id].partner)
            assert outcome.missed == ()


def test_season_length_is_the_airtime_of_its_frames():
    population = Population(seed=1)
    _, length = population.season()
    sent = [decode(tx.data) for tx in population.medium.stats.log]
    kinds = [type(f.body) for f in sent]
    assert kinds == [Stop] + [MatingCall] * 6 + [Done] * 6 + [Start]
    turnaround = population.rules.turnaround
    expected = airtime(population.medium.stats.log[0].data) + sum(
        turnaround + airtime(tx.data) for tx in population.medium.stats.log[1:])
    assert length == pytest.approx(expected)
    # 6 robots, 222-bit chromosome, 1200 bit/s: STOP 12 B, calls 55 B, DONE 14 B, START 12 B
    assert length == pytest.approx(0.1 + 6 * (0.02 + 55 / 120) + 6 * (0.02 + 14 / 120)
                                   + 0.02 + 0.1)


def test_the_monitor_record_decodes_back_to_every_frame_sent():
    population = Population(seed=2, medium=FAULTY)
    for _ in range(5):
        population.season()
    sent = [tx.data for tx in population.medium.stats.log]
    heard = [h.data for h in population.monitor]
    assert heard == sent
    assert [h.frame for h in population.monitor] == [decode(d) for d in sent]
    assert [h.damaged for h in population.monitor] == [
        tx.collided for tx in population.medium.stats.log]


def test_faulty_radio_200_seasons():
    population = Population("inheritance", seed=5, medium=FAULTY)
    bound = population.rules.longest_season()
    keeps = agreed = 0
    for _ in range(200):
        before = {c.node_id: c.chromosome.copy() for c in population.controls}
        alive_before = {c.node_id: set(c.known_alive) for c in population.controls}
        generation = population.generation
        fitness, length = population.season()
        assert length <= bound
        callers = {decode(tx.data).source for tx in population.medium.stats.log
                   if isinstance(decode(tx.data).body, MatingCall)
                   and decode(tx.data).body.generation == generation}
        plan = central_plan(population, fitness, generation, ids=callers)
        for control in population.controls:
            outcome = control.outcomes[-1]
            if outcome.partner_chromosome is not None:
                assert np.array_equal(outcome.partner_chromosome, before[outcome.partner])
            needed = set(outcome.missed) & alive_before[control.node_id]
            if needed:
                assert outcome.role == "keep"
                assert np.array_equal(control.chromosome, before[control.node_id])
                keeps += 1
            elif set(outcome.heard) | {control.node_id} == callers:
                role = plan[control.node_id]
                assert (outcome.role, outcome.partner) == (role.kind, role.partner)
                agreed += 1
    assert keeps > 100 and agreed > 100
    assert sum(c.counters.damaged for c in population.controls) > 0
    assert sum(c.counters.duplicates for c in population.controls) > 0


def test_robot_1_dead_from_the_start_the_lowest_live_id_takes_the_timer():
    population = Population(seed=6)
    population.medium.kill(1, at=0.0)
    bred = 0
    for _ in range(20):
        start = len(population.medium.stats.log)
        population.season()
        frames = [decode(tx.data) for tx in population.medium.stats.log[start:]]
        assert isinstance(frames[0].body, Stop) and frames[0].source == 2
        assert isinstance(frames[-1].body, Start) and frames[-1].source == 2
        assert all(f.source != 1 for f in frames)
        bred += sum(c.outcomes[-1].role == "mate" for c in population.controls[1:])
    assert population.controls[1].outcomes[0].role == "keep"  # robot 1 was expected once
    assert bred >= 19 * 4


def test_robots_1_and_2_dead_robot_3_takes_over():
    population = Population(seed=7)
    population.medium.kill(1, at=0.0)
    population.medium.kill(2, at=0.0)
    for _ in range(3):
        start = len(population.medium.stats.log)
        population.season()
        first = decode(population.medium.stats.log[start].data)
        assert isinstance(first.body, Stop) and first.source == 3


def test_a_robot_dying_mid_season_is_skipped_when_its_slot_times_out():
    population = Population(seed=8)
    population.season()
    t0 = population.medium.clock
    population.medium.kill(4, at=t0 + 1.0)  # before its slot (calls 1-3 take about 1.5 s)
    _, length = population.season()
    assert length <= population.rules.longest_season()
    calls = [(tx.start, decode(tx.data).source) for tx in population.medium.stats.log
             if tx.start >= t0 and isinstance(decode(tx.data).body, MatingCall)]
    assert [s for _, s in calls] == [1, 2, 3, 5, 6]
    gap = calls[3][0] - calls[2][0]
    assert gap > population.rules.call_timeout  # robot 5 waited out robot 4's slot
    for control in population.controls:
        if control.node_id != 4:
            assert control.finished
            assert control.outcomes[-1].missed == (4,)
