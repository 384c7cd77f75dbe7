"""Benchmark of a whole experiment: Experiment 3 with its defaults (120 generations,
6 robots, 60 s seasons), one replicate and ten replicates, end to end through the
runner (world, mating seasons over the simulated radio, SQLite records), figures apart.
Prints wall time and the factor over the real robots (120 x 60 s working seasons plus
the simulated mating seasons, per replicate).
Run: .venv/bin/python benchmarks/experiment.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run


def timed_run(replicates: int, out: Path) -> tuple[float, float]:
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["replicates"] = replicates
    run = Run.start(parse_config(data), out, force=True)
    mating = []
    start = time.perf_counter()
    run.run(lambda s: mating.append(s.mating_seconds))
    wall = time.perf_counter() - start
    run.close()
    simulated = replicates * (run.config.season.seconds * len(mating) + sum(mating))
    return wall, simulated


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        timed_run(1, Path(tmp) / "warm")
        for replicates in (1, 10):
            wall, simulated = timed_run(replicates, Path(tmp) / f"r{replicates}")
            print(f"exp3, {replicates:2d} replicate(s), 120 generations: {wall:6.2f} s wall, "
                  f"{simulated / 3600:5.1f} h of robot time, {simulated / wall:8,.0f} x real time")


if __name__ == "__main__":
    main()
