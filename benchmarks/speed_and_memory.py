"""A large arena's speed beside the machine's memory, run after run: when 10,086 robots
step slowly on this shared machine, is its memory slow, or its cores?

Builds the six-robot arena and the N-robot one (as `populations.py` does) once, then
for each run: the wait of a random read in 512 MiB (`memory_latency.py`), the six-robot
season (enough 20 s seasons for a million robot-steps; its data fits the caches, so it
times the cores), one 20 s season of the N robots, and the memory's wait again. Prints a
row a run (ns a robot-step, the N robots' cost over the six's, their speed over real
time), then how many runs reached five times real time, split at the median of the
memory's wait (the mean of its two readings around the run), how many kept the N-robot
step within 1.5 times the six-robot one, and how the N-robot step goes with each: the
correlation with the memory's wait and with the six-robot step.

Run: .venv/bin/python benchmarks/speed_and_memory.py [--runs K] [--robots N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from embevo.world.tiling import tiles_for
from memory_latency import chase_ring, random_read_ns
from populations import (
    SEASON,
    per_robot_step_ns,
    ready_world,
    season_wall,
    seasons_for,
    timed_season,
)

GOAL = 5.0
"""Times real time the issue asked of 10,000 robots."""
COST_GOAL = 1.5
"""At most this many times the six-robot robot-step, the issue asked of a robot-step among
10,000 robots."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30, help="Runs (at least 3).")
    parser.add_argument("--robots", type=int, default=10086, help="Robots of the large arena.")
    args = parser.parse_args()
    if args.runs < 3:
        parser.error("--runs must be at least 3")
    try:
        tiles_for(args.robots)
    except ValueError as error:
        parser.error(f"--robots: {error}")
    ring = chase_ring()
    worlds = {robots: ready_world(robots)[:2] for robots in (6, args.robots)}
    print(f"{args.robots} robots, one {SEASON:.0f} s season a run; ns a robot-step:")
    print("  time       memory (ns)   six robots   N robots   N / six   x real time")
    rows = []
    for _ in range(args.runs):
        clock = time.strftime("%H:%M:%S")
        before = random_read_ns(ring)
        six = per_robot_step_ns(season_wall(*worlds[6], seasons_for(6)), 6)
        wall = timed_season(*worlds[args.robots])
        large = per_robot_step_ns(wall, args.robots)
        after = random_read_ns(ring)
        rows.append(((before + after) / 2, six, large, SEASON / wall))
        print(f"  {clock}  {before:6.1f} {after:6.1f}  {six:11.1f}  {large:9.1f}  "
              f"{large / six:8.2f}  {SEASON / wall:11.1f}", flush=True)
    memory, six, large, speed = np.array(rows).T
    print(f"runs at {GOAL:.0f} times real time or more: {int((speed >= GOAL).sum())} of "
          f"{len(rows)} (median {np.median(speed):.1f} times)")
    order = np.argsort(memory, kind="stable")
    half = len(rows) // 2
    for name, runs in (("quicker", order[:half]), ("slower", order[half:])):
        print(f"  memory the {name} half ({memory[runs].min():.1f} to "
              f"{memory[runs].max():.1f} ns): {int((speed[runs] >= GOAL).sum())} of "
              f"{len(runs)}, median {np.median(speed[runs]):.1f} times, "
              f"{np.median(large[runs]):.1f} ns a robot-step")
    cost = large / six
    print(f"runs whose N-robot step is within {COST_GOAL} times the six-robot one: "
          f"{int((cost <= COST_GOAL).sum())} of {len(rows)} (median {np.median(cost):.2f}, "
          f"{cost.min():.2f} to {cost.max():.2f})")
    print(f"correlation of the N-robot step with the memory's wait "
          f"{np.corrcoef(memory, large)[0, 1]:.2f}, with the six-robot step "
          f"{np.corrcoef(six, large)[0, 1]:.2f}")


if __name__ == "__main__":
    main()
