"""Benchmark of the working-season simulator.

Six robots with random compiled Experiment 1 networks in the complex arena, medium
range, a 60 s working season. Prints robot-steps per second and the factor over real
time (simulated arena-seconds per wall second) for B = 1 and B = 64 arenas in one
process, and the first-call time: cold (numba compiles) and warm (from numba's cache).
Run: .venv/bin/python benchmarks/sim_throughput.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from embevo.fitness import rules_named
from embevo.ramnet import Networks, NetworkSpec, connectivity_matrix
from embevo.world import BatchWorld, SensorModel, load_arena

ROBOTS, SEASON, STEP = 6, 60.0, 0.01


def make_world(arenas: int) -> tuple[BatchWorld, Networks]:
    rng = np.random.default_rng(arenas)
    spec = NetworkSpec()
    connectivity = connectivity_matrix(spec, rng)
    bits = rng.integers(0, 2, size=(arenas, ROBOTS, spec.total_bits), dtype=np.uint8)
    world = BatchWorld(load_arena("complex"), rules_named("chapter-exp1"), arenas=arenas,
                       robots=ROBOTS, seed=arenas,
                       sensors=SensorModel("medium", noise_sd=0.005, false_rate=0.001))
    networks = Networks(spec, connectivity, bits)
    world.configure(networks=networks)
    return world, networks


def first_call() -> str:
    """Seconds to the first season of one arena (serial kernel), then of two (parallel)."""
    times = []
    for arenas in (1, 2):
        start = time.perf_counter()
        make_world(arenas)[0].working_season(0.1)
        times.append(time.perf_counter() - start)
    return " ".join(f"{t:.3f}" for t in times)


def measure(arenas: int, repeats: int = 3) -> float:
    """The best of `repeats` seasons, each of robots just configured (as every
    generation of a run starts: each network asked afresh for each code it meets)."""
    world, networks = make_world(arenas)
    world.working_season(0.1)
    return min(_timed(world, networks) for _ in range(repeats))


def _timed(world: BatchWorld, networks: Networks) -> float:
    world.configure(networks=networks)
    start = time.perf_counter()
    world.working_season(SEASON)
    return time.perf_counter() - start


def main() -> None:
    if "--first-call" in sys.argv:
        print(first_call())
        return
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        cmd = [sys.executable, __file__, "--first-call"]
        cold, warm = (
            [float(t) for t in subprocess.run(cmd, env=env, capture_output=True, text=True,
                                              check=True).stdout.split()]
            for _ in range(2))
    for label, (one, many) in (("cold (numba compiles)", cold), ("warm (numba cache)   ", warm)):
        print(f"first call, {label}: {one:6.2f} s for B = 1, {many:6.2f} s more for B > 1")
    for arenas in (1, 64):
        wall = measure(arenas)
        steps = arenas * ROBOTS * SEASON / STEP
        print(f"B = {arenas:3d}: {steps / wall:12,.0f} robot-steps/s, "
              f"{arenas * SEASON / wall:10,.0f} x real time "
              f"({arenas} x {SEASON:.0f} s season in {wall:.3f} s)")


if __name__ == "__main__":
    main()
