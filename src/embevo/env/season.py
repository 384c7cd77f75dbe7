"""One working season of a batch world driven from outside, a control period at a time:
what both environments step. Each robot's command for the code it reads is written
into its command table before the step, as the world process does for robot processes,
so a held spin or a rescue plays out exactly as in `embevo run`. The compiled season's
arguments are gathered once a season (the bodies' arrays change in place), which
halves what a step costs on top of the kernel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from embevo.commands import COMMAND_COUNT
from embevo.experiment.builders import new_world
from embevo.experiment.config import Config
from embevo.fitness import FITNESS
from embevo.genome import MAX_SPEED_LEVEL, SENSOR_COUNT
from embevo.ramnet import CODE_COUNT, LINE_COUNT
from embevo.world.arena import Arena
from embevo.world.season import COLLISIONS, run_season

LINES = np.arange(LINE_COUNT, dtype=np.int64)


def sensor_lines(codes: np.ndarray) -> np.ndarray:
    """16-line codes (...,) as their lines (..., 16) of 0 and 1, line 2k = sensor k+1's
    "within range" bit, line 2k+1 its "within half the range" bit."""
    return ((np.asarray(codes, dtype=np.int64)[..., None] >> LINES) & 1).astype(np.int8)


@dataclass(frozen=True)
class Phenotypes:
    """What the robots' bodies are configured with, (arenas, robots, ...): the sensors
    each has connected and its Fast, Medium and Slow speed levels."""

    enabled: np.ndarray
    levels: np.ndarray

    @classmethod
    def default(cls, arenas: int, robots: int) -> Phenotypes:
        """Every sensor connected, every level at full speed."""
        return cls(np.ones((arenas, robots, SENSOR_COUNT), dtype=bool),
                   np.full((arenas, robots, 3), MAX_SPEED_LEVEL, dtype=np.int64))


class DrivenSeason:
    """Replicates `ids` of `config` under experiment seed `seed` in one batch world, in a
    working season whose commands come from outside: `codes` is what each robot reads
    now, `advance` applies one command each and returns each robot's change of fitness."""

    def __init__(self, config: Config, seed: int, arena: Arena, ids: list[int],
                 phenotypes: Phenotypes | None = None) -> None:
        config = config.model_copy(update={"experiment": config.experiment.model_copy(
            update={"seed": seed})})
        self.world = new_world(config, arena, ids)
        robots = config.population.robots
        p = phenotypes or Phenotypes.default(len(ids), robots)
        self.world.configure(tables=np.zeros((len(ids), robots, CODE_COUNT), dtype=np.uint8),
                             enabled=p.enabled, levels=p.levels)
        self.steps = config.season_steps
        self.t = 0
        self.score, self.distance = self.world.begin_season(self.steps)
        self._arguments = self.world.kernel_arguments(self.score, self.distance)
        self._robot = np.indices((len(ids), robots))
        self.codes = self.world.read_sensors()

    @property
    def over(self) -> bool:
        return self.t >= self.steps

    @property
    def fitness(self) -> np.ndarray:
        return self.score[..., FITNESS].copy()

    @property
    def collisions(self) -> np.ndarray:
        return self.world.status[..., COLLISIONS].copy()

    def advance(self, commands: np.ndarray) -> np.ndarray:
        """One control period with `commands` (arenas, robots): the change of each robot's
        fitness. A robot holding a spin or being rescued keeps doing so, as in the world."""
        commands = np.asarray(commands)
        if commands.shape != self.codes.shape:
            raise ValueError(f"commands of shape {commands.shape}, the season has "
                             f"{self.codes.shape} robots")
        if commands.size and not 0 <= commands.min() <= commands.max() < COMMAND_COUNT:
            raise ValueError(f"commands are 0..{COMMAND_COUNT - 1}")
        if self.over:
            raise RuntimeError("the working season is over: reset")
        before = self.score[..., FITNESS].copy()
        self.world.tables[self._robot[0], self._robot[1], self.codes] = commands
        run_season(1, *self._arguments)
        self.t += 1
        self.codes = self.world.read_sensors()
        return self.score[..., FITNESS] - before

    def measures(self) -> dict[str, np.ndarray]:
        """Each robot's fitness, collisions and distance so far, (arenas, robots), and once
        the season is over what the observer saw: coverage and loop share (NaN for a
        season shorter than a loop window)."""
        found = {"fitness": self.fitness, "collisions": self.collisions,
                 "distance": self.distance.copy()}
        if self.over:
            seen = self.world.exploration()
            found.update(coverage=seen.coverage.copy(), loop_share=seen.loop_share.copy())
        return found
