"""Side by side: one working season of N robots in two source trees, stepped in turn.

On a shared machine whose speed changes from minute to minute (the same six-robot season
has measured 219 and 534 ns a robot-step on one day), two benchmark runs one after the
other compare the machine's moods as much as the code. Here two worker processes, one
per source tree, each build the same arena and world once (as `populations.py` does:
the complex arena tiled to N robots, random networks, noisy medium sensors) and then
step a season of it whenever told, in turn (old, new, new, old, ...), so that each
round's two seasons ran a few seconds apart. Prints each tree's median ns per
robot-step and the ratio old / new round by round, with its median.

With `--busy B`, B processes that only spin run beside the rounds (each takes a core), as
on a busy machine: how the lanes of a large arena fare when a core is taken.

Run: .venv/bin/python benchmarks/side_by_side.py OLD_SRC [--new-src SRC] [--robots N]
     [--threads T] [--season S] [--rounds K] [--busy B]
OLD_SRC is the `src` folder of another checkout, e.g. of an older commit:
`git worktree add --detach /tmp/old <commit>`, then OLD_SRC = /tmp/old/src.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve()


def worker(robots: int, threads: int, season: float) -> None:
    """Build the world (`populations.ready_world`), say "ready", then step a season for
    every line read and print its ns per robot-step (embevo imported from PYTHONPATH:
    the tree under test)."""
    import numba

    from populations import per_robot_step_ns, ready_world, timed_season

    numba.set_num_threads(threads)
    world, networks, _ = ready_world(robots)
    print("ready", flush=True)
    for _ in sys.stdin:
        wall = timed_season(world, networks, season)
        print(f"{per_robot_step_ns(wall, robots, season):.3f}", flush=True)


def _start(src: Path, args: argparse.Namespace) -> subprocess.Popen:
    """A worker on the tree at `src`, once its world is built."""
    env = dict(os.environ, PYTHONPATH=str(src))
    process = subprocess.Popen(
        [sys.executable, str(HERE), "--worker", "--robots", str(args.robots), "--threads",
         str(args.threads), "--season", str(args.season)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    if process.stdout.readline().strip() != "ready":
        sys.exit(f"the worker on {src} did not start (see its error above)")
    return process


def _season(process: subprocess.Popen) -> float:
    process.stdin.write("go\n")
    process.stdin.flush()
    return float(process.stdout.readline())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old_src", nargs="?", type=Path, help="the other tree's src folder")
    parser.add_argument("--new-src", type=Path, default=HERE.parent.parent / "src")
    parser.add_argument("--robots", type=int, default=10086)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--season", type=float, default=5.0, help="simulated seconds")
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--busy", type=int, default=0,
                        help="processes that only spin, run beside the rounds")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.robots, args.threads, args.season)
        return
    if args.old_src is None:
        parser.error("give the other tree's src folder (OLD_SRC)")
    for src in (args.old_src, args.new_src):
        if not (src / "embevo" / "__init__.py").is_file():
            parser.error(f"{src} holds no embevo package")
    if args.robots < 1 or args.threads < 1 or args.season <= 0 or args.rounds < 1:
        parser.error("robots, threads and rounds must be at least 1, the season above 0")
    if args.busy < 0:
        parser.error("--busy must be 0 or more")
    old, new = _start(args.old_src, args), _start(args.new_src, args)
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(args.busy)]
    walls: dict[str, list[float]] = {"old": [], "new": []}
    try:
        for k in range(args.rounds):
            order = (("old", old), ("new", new)) if k % 2 == 0 else (("new", new),
                                                                     ("old", old))
            for name, process in order:
                walls[name].append(_season(process))
    finally:
        for spinner in busy:
            spinner.kill()
            spinner.wait()
    for process in (old, new):
        process.stdin.close()
        process.wait()
    ratios = [a / b for a, b in zip(walls["old"], walls["new"], strict=True)]
    beside = f", beside {args.busy} busy process(es)" if args.busy else ""
    print(f"{args.robots} robots, {args.threads} thread(s), {args.season:g} s seasons, "
          f"{args.rounds} rounds{beside}; ns per robot-step:")
    for name in ("old", "new"):
        print(f"  {name}: median {statistics.median(walls[name]):.1f}  "
              + " ".join(f"{w:.1f}" for w in walls[name]))
    print(f"  old / new: median {statistics.median(ratios):.3f}  "
          + " ".join(f"{r:.2f}" for r in ratios))


if __name__ == "__main__":
    main()
