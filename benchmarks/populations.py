"""Benchmark of populations beyond six: N = 6, 24, 96 and 384 robots in the chapter's
complex arena tiled so that the density stays the chapter's (embevo.world.tiling).

Prints two tables:
- the working season: wall time of a 20 s season of N robots with random networks (one
  arena, one thread), the cost per robot-step, and that cost over the cost at N = 6.
  Robots find each other through the robot grid, so the cost per robot-step should
  stay flat as N grows.
- the mating season: its simulated length (the chapter's protocol calls robot after
  robot at 1200 bit/s) and the wall time to simulate it, per N, through the runner.
  A frame names its robot in one byte, so the protocol addresses at most 255 robots.
Run: .venv/bin/python benchmarks/populations.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run
from embevo.fitness import rules_named
from embevo.radio.frames import MAX_ROBOT_ID
from embevo.ramnet import Networks, NetworkSpec, connectivity_matrix
from embevo.world import BatchWorld, SensorModel, load_arena
from embevo.world.tiling import arena_toml, population_arena

POPULATIONS = (6, 24, 96, 384)
MATING_POPULATIONS = (6, 24, 96, 216, 384)
"""216 = 6 x 6^2: the largest tiled population the radio can address."""
SEASON = 20.0
REPEATS = 3


def season_seconds(robots: int) -> float:
    """Best wall time of a SEASON s working season of `robots` robots."""
    rng = np.random.default_rng(robots)
    spec = NetworkSpec()
    networks = Networks(spec, connectivity_matrix(spec, rng)[None],
                        rng.integers(0, 2, size=(1, robots, spec.total_bits), dtype=np.uint8))
    world = BatchWorld(population_arena(load_arena("complex"), robots),
                       rules_named("chapter-exp1"), robots=robots, seed=robots,
                       sensors=SensorModel("medium", noise_sd=0.005, false_rate=0.001))
    world.configure(networks=networks)
    world.working_season(0.1)
    best = np.inf
    for _ in range(REPEATS):
        world.configure(networks=networks)
        start = time.perf_counter()
        world.working_season(SEASON)
        best = min(best, time.perf_counter() - start)
    return best


def mating_season(robots: int, out: Path) -> tuple[float, float]:
    """(simulated length in s, wall time in s) of one mating season of `robots` robots."""
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = 1
    data["population"]["robots"] = robots
    data["season"]["seconds"] = 2.0
    arena = out.with_suffix(".toml")
    arena.write_text(arena_toml(population_arena(load_arena("complex"), robots).layout))
    data["world"]["arena"] = str(arena)
    data["record"]["trajectory_replicates"] = []
    run = Run.start(parse_config(data), out, force=True)
    summary = run.step()
    run.close()
    return summary.mating_seconds, run.timings["mating"]


def main() -> None:
    print(f"working season, {SEASON:.0f} s, one arena at the chapter's density:")
    print("      N   arena   wall (s)   ns per robot-step   vs N = 6")
    base = None
    for robots in POPULATIONS:
        wall = season_seconds(robots)
        per_step = wall / (robots * SEASON / 0.01) * 1e9
        base = base or per_step
        side = 2.5 * np.sqrt(robots / 6)
        print(f"  {robots:5d}  {side:4.1f} m  {wall:9.3f}  {per_step:18.1f}  "
              f"{per_step / base:8.2f}")
    print("mating season (the chapter's protocol, 1200 bit/s):")
    print("      N   simulated (s)   wall (s)")
    with tempfile.TemporaryDirectory() as tmp:
        for robots in MATING_POPULATIONS:
            if robots > MAX_ROBOT_ID:
                print(f"  {robots:5d}   not addressable: a frame names its robot in one byte "
                      f"(1..{MAX_ROBOT_ID})")
                continue
            simulated, wall = mating_season(robots, Path(tmp) / str(robots))
            print(f"  {robots:5d}   {simulated:13.1f}   {wall:8.3f}")


if __name__ == "__main__":
    main()
