"""The local mating protocols (robot/local_mating.py): a robot mates with what it hears
within range, a gossip call travels at most its hops, and a robot that heard no call
keeps its chromosome."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.radio.medium import MediumConfig
from embevo.selection import shared_plan
from tests.kits.mating import Population


def line(robots: int, protocol: str, spacing: float = 1.0, **rules) -> Population:
    """Robots on a line `spacing` apart with a 1.2 m radio range: 1 m apart, each hears
    only its neighbours."""
    population = Population("elitist", seed=3, robots=robots, protocol=protocol,
                            medium=MediumConfig(range=1.2, carrier_sense=True), **rules)
    population.medium.place({i: (spacing * (i - 1), 0.0) for i in range(1, robots + 1)})
    return population


def test_a_robot_that_heard_no_call_keeps_its_chromosome():
    population = line(3, "neighbourhood", spacing=5.0)
    before = [c.chromosome.copy() for c in population.controls]
    population.season()
    for control, kept in zip(population.controls, before, strict=True):
        outcome = control.outcomes[-1]
        assert (outcome.role, outcome.heard) == ("keep", ())
        assert np.array_equal(control.chromosome, kept)


def test_neighbours_mate_with_what_they_heard():
    population = line(4, "neighbourhood")
    fitness, length = population.season({1: 4600, 2: 3000, 3: 3100, 4: 4000})
    heard = [c.outcomes[-1].heard for c in population.controls]
    assert heard == [(2,), (1, 3), (2, 4), (3,)]
    assert length == pytest.approx(population.rules.window + population.rules.margin, abs=0.6)
    for control in population.controls:
        ids = tuple(sorted({*control.outcomes[-1].heard, control.node_id}))
        plan = shared_plan(population.rules.strategy, ids, tuple(fitness[i] for i in ids),
                           tuple(float(fitness[i]) for i in ids), population.rules.shared_seed,
                           0)
        outcome = control.outcomes[-1]
        assert (outcome.role, outcome.partner) == (plan[control.node_id].kind,
                                                   plan[control.node_id].partner)


@pytest.mark.parametrize("hops", [1, 2, 3])
def test_a_gossip_call_stops_after_its_hop_limit(hops):
    """Robot 1, the fittest, on a line of five: its call reaches robot 1 + h after h hops,
    and no further than `hops`."""
    population = line(5, "gossip", hops=hops, window=3.0)
    population.season({1: 4600, 2: 3000, 3: 3100, 4: 3200, 5: 3300})
    knows_robot_1 = [c.node_id for c in population.controls[1:]
                     if 1 in c.outcomes[-1].heard]
    assert knows_robot_1 == list(range(2, 2 + hops))


def test_with_everyone_in_range_the_neighbourhood_plans_as_the_chapter_does():
    """Six robots all in range, a window long enough for every call: each robot hears all
    five others and takes the role the chapter's global season gives it."""
    fitness = {1: 4100, 2: 4500, 3: 3900, 4: 4300, 5: 4000, 6: 4200}
    local = Population("elitist", seed=4, protocol="neighbourhood", window=6.0,
                       medium=MediumConfig(carrier_sense=True))
    chapter = Population("elitist", seed=4)
    local.season(dict(fitness))
    chapter.season(dict(fitness))
    for a, b in zip(local.controls, chapter.controls, strict=True):
        assert len(a.outcomes[-1].heard) == 5
        assert (a.outcomes[-1].role, a.outcomes[-1].partner) == \
            (b.outcomes[-1].role, b.outcomes[-1].partner)
    assert local.medium.stats.collided == 0
