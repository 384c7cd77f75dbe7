"""Benchmark of the arena as an environment for other learners (`embevo.env`).

Experiment 3's world (its arena, six robots, noise on), random commands drawn ahead of
time, for a 60 s working season (6,000 control periods):
- the raw batch world, a season in one call (`BatchWorld.working_season`, random
  networks): what embevo's own GA gets;
- the raw batch world stepped one control period a call (`env.season.DrivenSeason`,
  commands written into the tables): what any step-by-step driver pays;
- `ArenaEnv` (PettingZoo ParallelEnv, one arena, dicts of agents);
- `ArenaVectorEnv` with 1 and 64 arenas (arrays of num_envs = arenas x 6 robots).
Prints robot-steps per second, environment steps per second (a step = one control
period of every arena), the factor over real time, and each wrapper's cost against
the raw world stepped a period at a time. Best of --repeats seasons (default 2), after
a warm-up season that compiles.
Run: .venv/bin/python benchmarks/env.py [--repeats N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from embevo.env.arena_env import ArenaEnv
from embevo.env.season import DrivenSeason
from embevo.env.vector import ArenaVectorEnv
from embevo.experiment.builders import new_world
from embevo.experiment.config import load_config
from embevo.ramnet import Networks, NetworkSpec, connectivity_matrix
from embevo.world.arena import load_arena

ROBOTS, STEPS, STEP_SECONDS = 6, 6000, 0.01


def best(run, repeats: int) -> float:
    run()  # compiles, warms the caches
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return min(times)


def season_in_one_call(config, arena, arenas: int) -> None:
    world = new_world(config, arena, list(range(arenas)))
    rng = np.random.default_rng(1)
    spec = NetworkSpec()
    world.configure(networks=Networks(spec, connectivity_matrix(spec, rng), rng.integers(
        0, 2, size=(arenas, ROBOTS, spec.total_bits), dtype=np.uint8)))
    world.working_season(STEPS * STEP_SECONDS)


def stepped(config, arena, arenas: int, commands: np.ndarray) -> None:
    season = DrivenSeason(config, 1, arena, list(range(arenas)))
    for t in range(STEPS):
        season.advance(commands[t, :arenas * ROBOTS].reshape(arenas, ROBOTS))


def parallel_env(config, commands: np.ndarray) -> None:
    env = ArenaEnv(config)
    env.reset(seed=1)
    agents = env.possible_agents
    for t in range(STEPS):
        env.step({a: int(commands[t, k]) for k, a in enumerate(agents)})


def vector_env(config, arenas: int, commands: np.ndarray) -> None:
    env = ArenaVectorEnv(config, arenas=arenas)
    env.reset(seed=1)
    for t in range(STEPS):
        env.step(commands[t, :arenas * ROBOTS])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    repeats = parser.parse_args().repeats
    config = load_config("exp3")
    arena = load_arena(config.world.arena, ROBOTS)
    commands = np.random.default_rng(0).integers(0, 7, size=(STEPS, 64 * ROBOTS))
    rows = []
    for arenas in (1, 64):
        raw = best(lambda a=arenas: stepped(config, arena, a, commands), repeats)
        rows.append((f"raw world, a season a call, B={arenas}",
                     best(lambda a=arenas: season_in_one_call(config, arena, a), repeats),
                     arenas, None))
        rows.append((f"raw world, a period a call, B={arenas}", raw, arenas, None))
        if arenas == 1:
            rows.append(("ArenaEnv (PettingZoo), B=1",
                         best(lambda: parallel_env(config, commands), repeats), 1, raw))
        rows.append((f"ArenaVectorEnv, B={arenas}",
                     best(lambda a=arenas: vector_env(config, a, commands), repeats),
                     arenas, raw))
    print(f"{'':40} {'robot-steps/s':>14} {'env steps/s':>12} {'x real time':>12} "
          f"{'wrapper cost':>13}")
    for name, seconds, arenas, raw in rows:
        cost = "" if raw is None else f"{100 * (seconds / raw - 1):+.0f} %"
        print(f"{name:40} {STEPS * arenas * ROBOTS / seconds:>14,.0f} "
              f"{STEPS / seconds:>12,.0f} {STEPS * STEP_SECONDS * arenas / seconds:>12,.0f} "
              f"{cost:>13}")


if __name__ == "__main__":
    main()
