"""Many arenas as one Gymnasium vector environment, for throughput: every robot of every
arena is a slot of the vector (num_envs = arenas x robots, slot k = robot k % robots + 1
of arena k // robots), each with the single spaces of `ArenaEnv`'s agents (16 sensor lines
in, one of seven commands out, the change of fitness as reward). The arenas are one
batch world, stepped by one call of the compiled season. Every arena's season ends at the
same step; the next step resets them all (next-step autoreset, declared in `metadata`),
each arena moving on to a replicate of its own."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from embevo.commands import COMMAND_COUNT
from embevo.env.arena_env import phenotypes_of
from embevo.env.season import DrivenSeason, sensor_lines
from embevo.experiment.config import Config, load_config
from embevo.ramnet import LINE_COUNT
from embevo.world.arena import load_arena


class ArenaVectorEnv(VectorEnv):
    """`arenas` arenas of `config` (a Config, a preset name or a TOML path).
    `reset(seed=S)` starts replicates 0 .. arenas - 1 of experiment seed S (the worlds
    `embevo run --seed S --replicates N` starts in); each autoreset the next `arenas`.
    `options` may give `enabled` (arenas, robots, 8) and `levels` (arenas, robots, 3)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, config: Config | str = "exp3", arenas: int = 1) -> None:
        if arenas < 1:
            raise ValueError(f"arenas must be at least 1, got {arenas}")
        self.config = config if isinstance(config, Config) else load_config(config)
        self.robots = self.config.population.robots
        self.arenas = arenas
        self.arena = load_arena(self.config.world.arena, self.robots)
        self.num_envs = arenas * self.robots
        self.single_observation_space = spaces.MultiBinary(LINE_COUNT)
        self.single_action_space = spaces.Discrete(COMMAND_COUNT)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seed = self.config.experiment.seed
        self._first = 0
        self._season: DrivenSeason | None = None
        self._options: dict[str, Any] | None = None
        self._ended = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a working season in every arena: (observations (num_envs, 16), infos)."""
        if seed is not None:
            self._seed, self._first = int(seed), 0
        elif self._season is not None:
            self._first += self.arenas
        self._options = options
        self._start()
        return self._observations(), {}

    def _start(self) -> None:
        ids = list(range(self._first, self._first + self.arenas))
        self._season = DrivenSeason(self.config, self._seed, self.arena, ids,
                                    phenotypes_of(self._options, self.robots, self.arenas))
        self._ended = False

    def step(self, actions):
        """One control period in every arena: (observations, rewards, terminations,
        truncations, infos), each with a leading axis of num_envs."""
        if self._season is None:
            raise RuntimeError("step before reset")
        zeros = np.zeros(self.num_envs, dtype=bool)
        if self._ended:
            self._first += self.arenas
            self._start()
            return self._observations(), np.zeros(self.num_envs), zeros, zeros.copy(), {}
        commands = np.asarray(actions)
        if commands.shape != (self.num_envs,):
            raise ValueError(f"actions of shape {commands.shape}, expected ({self.num_envs},)")
        rewards = self._season.advance(commands.reshape(self.arenas, self.robots))
        self._ended = self._season.over
        truncations = np.full(self.num_envs, self._ended)
        infos = {name: values.ravel() for name, values in self._season.measures().items()}
        return (self._observations(), rewards.ravel().astype(np.float64), zeros,
                truncations, infos)

    def _observations(self) -> np.ndarray:
        return sensor_lines(self._season.codes.ravel())
