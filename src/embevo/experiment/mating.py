"""Driving one decentralised mating season of a population on the simulated medium."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from embevo.radio.medium import SimMedium
from embevo.robot.evolution import EvolutionaryControl


class SeasonDidNotEnd(RuntimeError):
    """A mating season ran past its bound: a protocol bug, never expected."""


def run_mating_season(
    controls: Sequence[EvolutionaryControl],
    medium: SimMedium,
    generation: int,
    fitness: Mapping[int, int],
) -> float:
    """Run the mating season of `generation` from now; return its simulated length (s).

    Every live robot is told its fitness, then the medium runs until every live robot is
    back at work. Dead robots take no part.
    """
    start = medium.clock
    live = [c for c in controls if medium.alive(c.node_id)]
    for control in live:
        control.end_working_season(generation, fitness[control.node_id])
        medium.wake(control.node_id)
    bound = start + 2 * controls[0].rules.longest_season()
    medium.run(lambda: all(c.finished or not medium.alive(c.node_id) for c in live), bound)
    if not all(c.finished or not medium.alive(c.node_id) for c in live):
        raise SeasonDidNotEnd(f"mating season {generation} still running at {bound:.1f} s")
    return medium.clock - start
