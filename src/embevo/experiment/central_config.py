"""The `[central]` section of a config: a centralised baseline instead of the embedded GA.

A config with this section evolves the same chromosome on the same world, controller and
fitness rules, but the way a host computer would: one population of `population`
individuals, each generation evaluated in teams of `population.robots` (a team an arena
of its own, its members drawn at random from the population), then a generational GA
with DEAP (tournament selection, `elite` best kept) makes the next population. Its
variation is DEAP's own (`operators = "deap"`: two-point crossover, bit-flip mutation) or
the chapter's (`"chapter"`: uniform crossover with dominance on the sensor pairs, mutation
at `evolution.mutation_rate`, back-mutation prevention as `[evolution]` says), so that
"central" can be told apart from "different operators".
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:
    from embevo.experiment.config import Config

MAX_INDIVIDUALS = 4096
"""Most individuals in one central population."""


class CentralSection(BaseModel):
    """A centralised generational GA (see the module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    population: Annotated[int, Field(ge=2, le=MAX_INDIVIDUALS)] = 60
    operators: Literal["deap", "chapter"] = "deap"
    tournament_size: Annotated[int, Field(ge=1)] = 3
    elite: Annotated[int, Field(ge=0)] = 1
    crossover_rate: Annotated[float, Field(ge=0.0, le=1.0)] = 0.7
    flip_rate: Annotated[float, Field(ge=0.0, le=1.0)] | None = None

    def teams(self, robots: int) -> int:
        """Arenas a generation needs: one per team of `robots`."""
        return self.population // robots


def central_problems(config: Config) -> list[str]:
    """What makes a central baseline's config impossible to run, each naming its fields."""
    central, robots = config.central, config.population.robots
    if central is None:
        return []
    problems = []
    if central.population % robots:
        problems.append(f"central.population: {central.population} individuals do not make "
                        f"whole teams of population.robots = {robots} (allowed: multiples "
                        f"of {robots})")
    if central.elite >= central.population:
        problems.append(f"central.elite: {central.elite} of {central.population} individuals "
                        f"(allowed: 0..{central.population - 1})")
    if central.tournament_size > central.population:
        problems.append(f"central.tournament_size: {central.tournament_size} is more than the "
                        f"population of {central.population}")
    if config.faults.dead:
        problems.append("faults.dead: a central baseline's teams have no robots of their own "
                        "to fail (remove [faults] or [central])")
    if config.population.controller != "network":
        problems.append("population.controller: a central baseline evolves networks "
                        "(allowed with [central]: network)")
    return problems
