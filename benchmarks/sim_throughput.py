"""Benchmark of the working-season simulator.

Six robots with random Experiment 1 networks in the complex arena, medium range, noise
on, a 60 s working season, every robot freshly configured before it (as every generation
of a run starts). Prints robot-steps per second and the factor over real time
(simulated arena-seconds per wall second) for
- B = 1: arenas 0..7 of the batch below, each run alone in a batch of one (one thread);
- B = 64: the 64 arenas in one batch, in parallel on every core;
and the first-call time: cold (numba compiles) and warm (from numba's cache).
Runs against an older embevo too (PYTHONPATH=that/src; robots then get compiled tables),
so that speed-ups are measured side by side.
Run: .venv/bin/python benchmarks/sim_throughput.py [--repeats N]   (best of N seasons, 3)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from embevo.fitness import rules_named
from embevo.ramnet import NetworkSpec, compile_tables, connectivity_matrix
from embevo.seeding import child
from embevo.world import BatchWorld, SensorModel, load_arena

try:
    from embevo.ramnet import Networks
except ImportError:
    Networks = None

ROBOTS, SEASON, STEP, BATCH, ALONE, SEED = 6, 60.0, 0.01, 64, 8, 64


def networks(arenas: slice) -> tuple[NetworkSpec, np.ndarray, np.ndarray]:
    """One connectivity and the arenas' robots' network bits, the same whichever slice."""
    rng = np.random.default_rng(SEED)
    spec = NetworkSpec()
    connectivity = connectivity_matrix(spec, rng)
    bits = rng.integers(0, 2, size=(BATCH, ROBOTS, spec.total_bits), dtype=np.uint8)
    return spec, connectivity, bits[arenas]


def make_world(arenas: slice) -> tuple[BatchWorld, object]:
    spec, connectivity, bits = networks(arenas)
    count = bits.shape[0]
    world = BatchWorld(load_arena("complex"), rules_named("chapter-exp1"), arenas=count,
                       robots=ROBOTS,
                       seed=[child(SEED, b) for b in range(BATCH)[arenas]],
                       sensors=SensorModel("medium", noise_sd=0.005, false_rate=0.001))
    if Networks is not None:
        configuration = {"networks": Networks(spec, connectivity, bits)}
    else:
        tables = compile_tables(spec, connectivity, bits.reshape(-1, spec.total_bits))
        configuration = {"tables": tables.reshape(count, ROBOTS, -1)}
    world.configure(**configuration)
    return world, configuration


def first_call() -> str:
    """Seconds to the first season of one arena, then more for two (arenas on threads,
    the same compiled kernel: an older embevo compiled a parallel kernel here)."""
    times = []
    for arenas in (slice(0, 1), slice(0, 2)):
        start = time.perf_counter()
        make_world(arenas)[0].working_season(0.1)
        times.append(time.perf_counter() - start)
    return " ".join(f"{t:.3f}" for t in times)


def season_wall(arenas: slice, repeats: int = 3) -> float:
    """The best of `repeats` seasons, each of robots just configured."""
    world, configuration = make_world(arenas)
    world.working_season(0.1)
    best = np.inf
    for _ in range(repeats):
        world.configure(**configuration)
        start = time.perf_counter()
        world.working_season(SEASON)
        best = min(best, time.perf_counter() - start)
    return best


def report(label: str, arenas: int, wall: float) -> float:
    steps = arenas * ROBOTS * SEASON / STEP
    print(f"{label}: {steps / wall:12,.0f} robot-steps/s, {arenas * SEASON / wall:10,.0f} x "
          f"real time ({arenas} x {SEASON:.0f} s seasons in {wall:.3f} s)")
    return steps / wall


def main() -> None:
    if "--first-call" in sys.argv:
        print(first_call())
        return
    repeats = int(sys.argv[sys.argv.index("--repeats") + 1]) if "--repeats" in sys.argv else 3
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        cmd = [sys.executable, __file__, "--first-call"]
        cold, warm = (
            [float(t) for t in subprocess.run(cmd, env=env, capture_output=True, text=True,
                                              check=True).stdout.split()]
            for _ in range(2))
    for label, (one, many) in (("cold (numba compiles)", cold), ("warm (numba cache)   ", warm)):
        print(f"first call, {label}: {one:6.2f} s for B = 1, {many:6.2f} s more for B > 1")
    alone = sum(season_wall(slice(b, b + 1), repeats) for b in range(ALONE))
    single = report(f"B =   1 (arenas 0..{ALONE - 1} one at a time)", ALONE, alone)
    batch = report(f"B = {BATCH:3d} (in parallel)                ", BATCH,
                   season_wall(slice(0, BATCH), repeats))
    print(f"B = {BATCH} over B = 1: {batch / single:.2f} x on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
