"""Benchmark of the first working season on a cold numba cache: how long, and where its
compile goes.

Two runs, each in a fresh Python process with an empty numba cache:
1. Experiment 3 with its defaults for one generation, through the runner. Prints the
   seconds from the process's start (Python's imports included) until that generation
   (working season, mating season, records) is done, and how much of it the world took,
   its compile included.
2. The first call of `sim_throughput.py` (six robots, complex arena, one arena). Prints
   its wall time and how much of it this process spent compiling (a second process
   compiles the season's late pieces meanwhile, `world/compile_ahead.py`); each compiled
   function's own compile time (without the functions it compiled on the way, which it
   calls), largest first, as seconds and share of the compile; and for the arena season
   itself, LLVM's part by stage (function passes on its body and on its CPython wrapper,
   module passes over it and the pieces linked into it, machine code).
LLVM's pass timings are recorded (NUMBA_LLVM_PASS_TIMINGS=1), which costs a little time
of its own. Runs against an older embevo too (PYTHONPATH=that/src), printing what it can.
Run: .venv/bin/python benchmarks/cold_compile.py [--top N]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections import Counter

from numba.core import event

SHOWN = 12


class CompileClock(event.Listener):
    """numba's compile events, as each function's exclusive compile time."""

    def __init__(self) -> None:
        self.stack: list[list] = []
        self.exclusive: Counter[str] = Counter()
        self.compiles = 0

    def on_start(self, event) -> None:
        name = event.data["dispatcher"].py_func.__qualname__
        self.stack.append([time.perf_counter(), 0.0, name])
        self.compiles += 1

    def on_end(self, event) -> None:
        start, inner, name = self.stack.pop()
        total = time.perf_counter() - start
        self.exclusive[name] += total - inner
        if self.stack:
            self.stack[-1][1] += total


def llvm_stages(dispatcher) -> Counter[str]:
    """LLVM's seconds by stage for the first compiled signature of `dispatcher`."""
    timings = dispatcher.get_metadata(dispatcher.signatures[0]).get("llvm_pass_timings")
    stages: Counter[str] = Counter()
    for record in timings or ():
        name = record.name
        if name.startswith("Function passes on 'cfunc."):
            stage = "function passes, C wrapper"
        elif name.startswith("Function passes on '_ZN7cpython"):
            stage = "function passes, CPython wrapper"
        elif name.startswith("Function passes"):
            stage = "function passes, its body"
        elif name.startswith("Module passes"):
            stage = "module passes (with the linked pieces)"
        else:
            stage = "machine code" if name.startswith("Finalize") else name
        stages[stage] += record.timings.get_total_time()
    return stages


def first_call(shown: int) -> None:
    from sim_throughput import make_world

    clock = CompileClock()
    event.register("numba:compile", clock)
    start = time.perf_counter()
    make_world(slice(0, 1))[0].working_season(0.1)
    wall = time.perf_counter() - start
    compiled = sum(clock.exclusive.values())
    print(f"first call, cold numba cache: {wall:6.2f} s, of which this process compiled "
          f"{compiled:.2f} s ({clock.compiles} compiles of {len(clock.exclusive)} functions)")
    for name, seconds in clock.exclusive.most_common(shown):
        print(f"  {seconds:6.3f} s {100 * seconds / compiled:5.1f} %  {name}")
    rest = clock.exclusive.most_common()[shown:]
    if rest:
        seconds = sum(s for _, s in rest)
        print(f"  {seconds:6.3f} s {100 * seconds / compiled:5.1f} %  "
              f"{len(rest)} more, each under {rest[0][1]:.3f} s")
    try:
        from embevo.world.season import _arena_season
    except ImportError:
        return
    stages = llvm_stages(_arena_season)
    if stages:
        print(f"LLVM in the arena season's compile: {sum(stages.values()):.2f} s")
        for stage, seconds in stages.most_common():
            print(f"  {seconds:6.3f} s  {stage}")


def first_generation(spawned: float) -> None:
    from embevo.experiment.config import load_config, parse_config
    from embevo.experiment.runner import Run

    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = 1
    with tempfile.TemporaryDirectory() as out:
        run = Run.start(parse_config(data), out, force=True)
        run.run(lambda summary: None)
        wall = time.time() - spawned
        world = getattr(run, "timings", {}).get("world")
        run.close()
    share = f", of which the world (compile included) {world:.2f} s" if world else ""
    print(f"exp3, cold numba cache: first generation done {wall:6.2f} s after the process "
          f"started{share}")


def in_fresh_process(args: list[str], pass_timings: bool) -> None:
    """This script with `args` in a new Python process with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache,
               "NUMBA_LLVM_PASS_TIMINGS": "1" if pass_timings else "0"}
        done = subprocess.run([sys.executable, __file__, *args], env=env)
    if done.returncode:
        sys.exit(done.returncode)


def main() -> None:
    shown = int(sys.argv[sys.argv.index("--top") + 1]) if "--top" in sys.argv else SHOWN
    if "--child" in sys.argv:
        first_call(shown)
        return
    if "--child-exp3" in sys.argv:
        first_generation(float(sys.argv[sys.argv.index("--child-exp3") + 1]))
        return
    in_fresh_process(["--child-exp3", repr(time.time())], pass_timings=False)
    in_fresh_process(["--child", "--top", str(shown)], pass_timings=True)


if __name__ == "__main__":
    main()
