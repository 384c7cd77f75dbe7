"""What a lane's memory costs, apart from the model: robot-steps that only read and write
their own rows, and read the positions of a few others, at N robots on one thread.

A 10,086-robot working season costs 1.6 to 1.85 times the six-robot one per robot-step
on one core (docs/performance.md), and a lane of 5,043 robots holds about 2.7 MB of its
own rows, more than a core's 1 MB second-level cache. This asks whether that size is what
costs: each robot-step reads and writes `--bytes` of its own rows in `--passes` passes
over the robots (as a step's parts do), laid out as embevo lays them (one array a field,
one row per robot each: `separate`) or as one record a robot (`record`); and then also
reads the positions (three fields) of `--gathers` other robots, drawn at random among all
(robots numbered without regard to place) or among the 64 numbered next to it (robots
numbered by place). Prints ns a robot-step, the best of 5 repeats.

Run: .venv/bin/python benchmarks/row_streams.py [--robots 507,5043,50000] [--bytes 512]
     [--passes 4] [--gathers 3]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

REPEATS = 5
TOUCHES = 20_000_000
"""Field reads a measurement makes (its steps are as many as that takes)."""
NEAR = 64
"""Robots numbered by place see others among the NEAR numbered next to them."""
PAD = 136
"""Entries between two fields' rows of the `separate` layout, so that rows do not start
at the same offset in a memory page (as separate arrays do not), which would make them
compete for the same cache sets."""


@numba.njit(cache=True)
def step_rows(rows: np.ndarray, by_robot: bool, passes: int, others: np.ndarray,
              steps: int) -> float:
    """`steps` steps of every robot (one row of `others` each): per pass, read and write
    its share of the fields, then read the first three fields of each robot in its row
    of `others`."""
    n = others.shape[0]
    fields = rows.shape[1] if by_robot else rows.shape[0]
    per = fields // passes
    total = 0.0
    for _ in range(steps):
        for p in range(passes):
            for r in range(n):
                t = 0.0
                for f in range(p * per, (p + 1) * per):
                    if by_robot:
                        t += rows[r, f]
                        rows[r, f] = t * 0.5 + 1.0
                    else:
                        t += rows[f, r]
                        rows[f, r] = t * 0.5 + 1.0
                if p == 0:
                    for q in others[r]:
                        for f in range(3):
                            t += rows[q, f] if by_robot else rows[f, q]
                total += t
    return total


def others_of(n: int, gathers: int, by_place: bool, rng: np.random.Generator) -> np.ndarray:
    """Whom each robot looks at: at random among all, or among the NEAR numbered beside it."""
    if not by_place:
        return rng.integers(0, n, size=(n, gathers))
    shift = rng.integers(-NEAR // 2, NEAR // 2, size=(n, gathers))
    return np.clip(np.arange(n)[:, None] + shift, 0, n - 1)


def ns_a_robot_step(n: int, fields: int, by_robot: bool, passes: int,
                    others: np.ndarray) -> float:
    """The best of REPEATS measurements of one layout."""
    rng = np.random.default_rng(1)
    rows = rng.random((n, fields)) if by_robot else rng.random((fields, n + PAD))
    steps = max(3, TOUCHES // (n * fields))
    step_rows(rows, by_robot, passes, others, 1)
    best = np.inf
    for _ in range(REPEATS):
        start = time.perf_counter()
        step_rows(rows, by_robot, passes, others, steps)
        best = min(best, time.perf_counter() - start)
    return best / (n * steps) * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="507,5043,50000",
                        help="comma-separated robot counts (a lane of 1,014 and of 10,086 "
                             "robots, and one far beyond)")
    parser.add_argument("--bytes", type=int, default=512, help="of its own rows a robot-step "
                                                              "reads and writes")
    parser.add_argument("--passes", type=int, default=4)
    parser.add_argument("--gathers", type=int, default=3,
                        help="other robots whose positions a robot-step reads")
    args = parser.parse_args()
    try:
        counts = [int(n) for n in args.robots.split(",")]
    except ValueError:
        parser.error(f"--robots {args.robots!r}: give whole numbers separated by commas")
    fields = args.bytes // 8
    if min(counts) < NEAR or fields < max(3, args.passes) or args.passes < 1 or args.gathers < 0:
        parser.error(f"need --robots of at least {NEAR}, --bytes of at least 8 a pass and 24, "
                     "--passes of at least 1 and --gathers of 0 or more")
    numba.set_num_threads(1)
    print(f"{fields * 8} bytes a robot-step in {args.passes} passes, one thread; "
          f"ns a robot-step (best of {REPEATS}):")
    print(f"{'N':>7}  {'layout':>8}  {'own rows':>9}  "
          f"{f'+{args.gathers} at random':>14}  {f'+{args.gathers} by place':>13}")
    rng = np.random.default_rng(2)
    for n in counts:
        alone = np.zeros((n, 0), dtype=np.int64)
        scattered, near = (others_of(n, args.gathers, by_place, rng) for by_place in (False, True))
        for name, by_robot in (("separate", False), ("record", True)):
            cost = [ns_a_robot_step(n, fields, by_robot, args.passes, o)
                    for o in (alone, scattered, near)]
            print(f"{n:>7}  {name:>8}  {cost[0]:>9.1f}  {cost[1]:>14.1f}  {cost[2]:>13.1f}")


if __name__ == "__main__":
    main()
