"""Benchmark of populations beyond six: N = 6, 96, 1,014 and 10,086 robots in the
chapter's complex arena tiled so that the density stays the chapter's
(embevo.world.tiling).

Prints two tables:
- the working season: wall time of a 20 s season of N robots with random networks (one
  arena; the median of enough seasons for a million robot-steps, and of at least 3), the
  wall time per robot-step, that over the figure at N = 6, and the season's speed over
  real time; and the time to build the arena and the world (placement, grids, clearance
  field). An arena of 1,000 robots or more is stepped in lanes, one thread a lane
  (`world.lanes`; `--threads 1` for one thread, the cost of a robot-step on one core).
  Robots find each other through the robot grid and the observer keeps only the cells
  each robot entered, so what grows with N on one core is how often a robot's data
  misses the processor's caches.
- the mating season, per protocol: its simulated length and the wall time to simulate it,
  per N, through the runner (10,086 robots for the local protocols only). The chapter's
  protocol calls robot after robot on one channel every robot hears; the local protocols
  (`mating.protocol` neighbourhood and gossip, 3 hops) use a 1 m radio range with carrier
  sense and 6 s call windows (as the swarm-1000 preset).
Before and after the working season's table it prints the wait of a random read in
512 MiB (`memory_latency.py`): a large arena's speed follows the machine's memory, which
other machines' work shares and slows at times, the six-robot step follows its cores.
Run: .venv/bin/python benchmarks/populations.py [--largest N] [--no-mating] [--threads T]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from embevo.experiment.config import ConfigError, load_config, parse_config
from embevo.experiment.runner import Run
from embevo.fitness import rules_named
from embevo.ramnet import Networks, NetworkSpec, connectivity_matrix
from embevo.world import BatchWorld, SensorModel, load_arena
from embevo.world.tiling import arena_toml, population_arena
from memory_latency import MIB, chase_ring, random_read_ns

POPULATIONS = (6, 96, 1014, 10086)
"""6 k^2 robots for k = 1, 4, 13, 41: the tiled arenas nearest 6, 100, 1,000 and 10,000."""
MATING_POPULATIONS = (6, 96, 1014, 10086)
GLOBAL_LARGEST = 1014
"""The chapter's protocol is not run beyond this: 10,086 robots' calls in turn would take
1.8 hours of radio time a season."""
PROTOCOLS = {"chapter": {}, "neighbourhood": {"window": 6.0},
             "gossip": {"window": 6.0, "hops": 3}}
LOCAL_RADIO = {"range": 1.0, "carrier_sense": True}
SEASON = 20.0
STEP = 0.01
"""The control period (s) of every arena here."""
REPEATS = 3
ROBOT_STEPS = 1_000_000


def random_networks(robots: int) -> Networks:
    """`robots` random networks of the chapter's size, seeded by their number."""
    rng = np.random.default_rng(robots)
    spec = NetworkSpec()
    return Networks(spec, connectivity_matrix(spec, rng)[None],
                    rng.integers(0, 2, size=(1, robots, spec.total_bits), dtype=np.uint8))


def tiled_world(robots: int) -> BatchWorld:
    """`robots` robots in the complex arena tiled to the chapter's density, with the
    chapter's Experiment 1 rules and noisy medium sensors."""
    return BatchWorld(population_arena(load_arena("complex"), robots),
                      rules_named("chapter-exp1"), robots=robots, seed=robots,
                      sensors=SensorModel("medium", noise_sd=0.005, false_rate=0.001),
                      step_seconds=STEP)


def season_seconds(robots: int) -> tuple[float, float]:
    """(median wall time of a SEASON s working season of `robots` robots, wall time to
    build their arena and world)."""
    world, networks, built = ready_world(robots)
    return season_wall(world, networks, seasons_for(robots)), built


def ready_world(robots: int) -> tuple[BatchWorld, Networks, float]:
    """A `tiled_world` configured with its `random_networks` and stepped a tenth of a
    second, so that every kernel is loaded before anything is timed; with the wall time
    its arena and world took to build."""
    networks = random_networks(robots)
    start = time.perf_counter()
    world = tiled_world(robots)
    built = time.perf_counter() - start
    world.configure(networks=networks)
    world.working_season(0.1)
    return world, networks, built


def robot_steps(robots: int, season: float = SEASON) -> float:
    """Robot-steps in a `season` s working season of `robots` robots (10 ms steps)."""
    return robots * season / STEP


def per_robot_step_ns(wall: float, robots: int, season: float = SEASON) -> float:
    """ns a robot-step of a `season` s season of `robots` robots that took `wall` s."""
    return wall / robot_steps(robots, season) * 1e9


def seasons_for(robots: int) -> int:
    """How many SEASON s seasons of `robots` robots make ROBOT_STEPS (at least REPEATS)."""
    return max(REPEATS, math.ceil(ROBOT_STEPS / robot_steps(robots)))


def timed_season(world: BatchWorld, networks: Networks, season: float = SEASON) -> float:
    """Wall time of one `season` s working season of a built world, begun from
    `networks` (so that every season timed starts from the same command tables)."""
    world.configure(networks=networks)
    start = time.perf_counter()
    world.working_season(season)
    return time.perf_counter() - start


def season_wall(world: BatchWorld, networks: Networks, seasons: int) -> float:
    """Median wall time of `seasons` SEASON s working seasons of a built world."""
    return float(np.median([timed_season(world, networks) for _ in range(seasons)]))


def mating_season(robots: int, out: Path, protocol: str) -> tuple[float, float]:
    """(simulated length in s, wall time in s) of one mating season of `robots` robots."""
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = 1
    data["population"]["robots"] = robots
    data["season"]["seconds"] = 2.0
    data["mating"].update(protocol=protocol, **PROTOCOLS[protocol])
    if protocol != "chapter":
        data["radio"].update(LOCAL_RADIO)
    arena = out.with_suffix(".toml")
    arena.write_text(arena_toml(population_arena(load_arena("complex"), robots).layout))
    data["world"]["arena"] = str(arena)
    data["record"]["trajectory_replicates"] = []
    run = Run.start(parse_config(data), out, force=True)
    summary = run.step()
    run.close()
    return summary.mating_seconds, run.timings["mating"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--largest", type=int, default=max(POPULATIONS),
                        help="Skip populations above this.")
    parser.add_argument("--no-mating", action="store_true",
                        help="Only the working season (to compare two versions side by side "
                             "with PYTHONPATH=other/src).")
    parser.add_argument("--threads", type=int, default=None,
                        help="Threads to step with (default: numba's, one a core).")
    args = parser.parse_args()
    if args.threads is not None:
        if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
            parser.error(f"--threads must be 1 to {numba.config.NUMBA_NUM_THREADS}")
        numba.set_num_threads(args.threads)
    largest = args.largest
    ring = chase_ring()
    print(f"the machine's memory now: a random read in {MIB} MiB waits "
          f"{random_read_ns(ring):.1f} ns")
    print(f"working season, {SEASON:.0f} s, one arena at the chapter's density, "
          f"{numba.get_num_threads()} thread{'s' if numba.get_num_threads() > 1 else ''}:")
    print("      N   arena   wall (s)   ns per robot-step   vs N = 6   x real time   built (s)")
    base = None
    for robots in (n for n in POPULATIONS if n <= largest):
        side = 2.5 * np.sqrt(robots / 6)
        try:
            wall, built = season_seconds(robots)
        except (ConfigError, MemoryError, ValueError) as error:
            print(f"  {robots:5d}  {side:5.1f} m  refused: {error}")
            continue
        per_step = per_robot_step_ns(wall, robots)
        base = base or per_step
        print(f"  {robots:5d}  {side:5.1f} m  {wall:9.3f}  {per_step:18.1f}  "
              f"{per_step / base:8.2f}  {SEASON / wall:11.1f}  {built:10.1f}")
    print(f"the machine's memory after: a random read in {MIB} MiB waits "
          f"{random_read_ns(ring):.1f} ns")
    del ring
    if args.no_mating:
        return
    print("mating season at 1200 bit/s, per protocol:")
    print("  protocol            N   simulated (s)   wall (s)")
    with tempfile.TemporaryDirectory() as tmp:
        for protocol in PROTOCOLS:
            for robots in (n for n in MATING_POPULATIONS if n <= largest and (
                    protocol != "chapter" or n <= GLOBAL_LARGEST)):
                simulated, wall = mating_season(robots, Path(tmp) / f"{protocol}{robots}",
                                                protocol)
                print(f"  {protocol:14s} {robots:6d}   {simulated:13.1f}   {wall:8.3f}")


if __name__ == "__main__":
    main()
