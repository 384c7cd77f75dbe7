"""One arena as a PettingZoo `ParallelEnv`: the robots are the agents, an observation is a
robot's 16 sensor lines, an action one of the seven commands, the reward the step's change
of the config's fitness rules (the supervisor's score). An episode is one working season
(`season.steps` control periods, then every agent is truncated); rescues and held spins
happen as in the world. Each agent's `info` holds its fitness, collisions and distance so
far, and at the season's end the observer's coverage and loop share (None for a season
shorter than a loop window), as the records hold them."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from embevo.commands import COMMAND_COUNT
from embevo.env.season import DrivenSeason, Phenotypes, sensor_lines
from embevo.experiment.config import Config, load_config
from embevo.genome import MAX_SPEED_LEVEL
from embevo.monitor.records import finite_or_none
from embevo.ramnet import LINE_COUNT
from embevo.world.arena import load_arena


def agent_name(robot: int) -> str:
    """The agent that robot `robot` (1-based) is."""
    return f"robot_{robot}"


class ArenaEnv(ParallelEnv):
    """The arena of `config` (a Config, a preset name or a TOML path) with its robots.

    `reset(seed=S)` starts the working season of replicate 0 of experiment seed S, the
    world that `embevo run` with `--seed S` starts in; each further reset without a seed
    starts the next replicate's (another placement, other noise). Without any seed the
    config's own is used. `options` may set the robots' bodies: `enabled` (robots, 8)
    sensors connected, `levels` (robots, 3) speed levels; by default every sensor and
    full speed."""

    metadata = {"name": "embevo_arena_v0", "render_modes": []}

    def __init__(self, config: Config | str = "exp3") -> None:
        self.config = config if isinstance(config, Config) else load_config(config)
        robots = self.config.population.robots
        self.arena = load_arena(self.config.world.arena, robots)
        self.possible_agents = [agent_name(i) for i in range(1, robots + 1)]
        self.agents: list[str] = []
        self.observation_spaces = {a: spaces.MultiBinary(LINE_COUNT)
                                   for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(COMMAND_COUNT) for a in self.possible_agents}
        self._seed = self.config.experiment.seed
        self._replicate = -1
        self._season: DrivenSeason | None = None

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a working season: (observations, infos) of every agent."""
        if seed is not None:
            self._seed, self._replicate = int(seed), 0
        else:
            self._replicate += 1
        self._season = DrivenSeason(self.config, self._seed, self.arena, [self._replicate],
                                    phenotypes_of(options, len(self.possible_agents)))
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]):
        """One control period: (observations, rewards, terminations, truncations, infos)."""
        season = self._season
        if season is None or not self.agents:
            raise RuntimeError("step after the season ended: reset first")
        if set(actions) != set(self.agents):
            raise ValueError(f"actions must name every agent ({', '.join(self.agents)}); "
                             f"got {', '.join(sorted(actions))}")
        for agent, action in actions.items():
            if not self.action_spaces[agent].contains(np.int64(action)):
                raise ValueError(f"{agent}: action {action!r} is not a command "
                                 f"0..{COMMAND_COUNT - 1}")
        commands = np.array([[int(actions[a]) for a in self.possible_agents]])
        rewards = season.advance(commands)[0]
        names = self.possible_agents
        over = season.over
        infos = self._infos()
        observations = self._observations()
        result = (observations, {a: float(rewards[k]) for k, a in enumerate(names)},
                  {a: False for a in names}, {a: over for a in names}, infos)
        if over:
            self.agents = []
        return result

    def _observations(self) -> dict[str, np.ndarray]:
        lines = sensor_lines(self._season.codes[0])
        return {a: lines[k] for k, a in enumerate(self.possible_agents)}

    def _infos(self) -> dict[str, dict]:
        measures = self._season.measures()
        return {a: {name: plain(values[0, k].item()) for name, values in measures.items()}
                for k, a in enumerate(self.possible_agents)}


def plain(value: int | float) -> int | float | None:
    """A measure as the records give it: counts as int, NaN (no value) as None."""
    return value if isinstance(value, int) else finite_or_none(value)


def phenotypes_of(options: dict[str, Any] | None, robots: int, arenas: int = 1) -> Phenotypes:
    """The bodies `options` asks for (its `enabled` and `levels`), checked. Other keys
    are left to other wrappers, as Gymnasium's options are (PettingZoo's API test passes
    one)."""
    default = Phenotypes.default(arenas, robots)
    options = options or {}
    enabled = np.asarray(options.get("enabled", default.enabled[0]), dtype=bool)
    levels = np.asarray(options.get("levels", default.levels[0]))
    try:
        enabled = np.broadcast_to(enabled, default.enabled.shape)
        levels = np.broadcast_to(levels, default.levels.shape).astype(np.int64)
    except ValueError:
        raise ValueError(f"options: enabled must be ({robots}, 8) and levels ({robots}, 3)") \
            from None
    if levels.min() < 0 or levels.max() > MAX_SPEED_LEVEL:
        raise ValueError(f"options: levels are speed levels 0..{MAX_SPEED_LEVEL}")
    return Phenotypes(np.array(enabled), np.array(levels))
