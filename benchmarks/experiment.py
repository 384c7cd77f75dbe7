"""Benchmark of a whole experiment: Experiment 3 with its defaults (120 generations,
6 robots, 60 s seasons), end to end through the runner (world, mating seasons over the
simulated radio, SQLite records), with the figures timed apart.

Prints, for one replicate (warm numba cache): wall time, the factor over the real robots
(120 x 60 s working seasons plus the simulated mating seasons), and where the time went
(world, tables, mating, records, figures) as seconds and share, so that the next
bottleneck is visible; then the wall time of 30 replicates in one run.
Runs against an older embevo too (PYTHONPATH=that/src), printing what it can, so that
speed-ups are measured side by side.
Run: .venv/bin/python benchmarks/experiment.py [--replicates N]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run


def timed_run(replicates: int, out: Path, figures: bool = False) -> dict[str, float]:
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["replicates"] = replicates
    run = Run.start(parse_config(data), out, force=True)
    mating = []
    start = time.perf_counter()
    run.run(lambda s: mating.append(s.mating_seconds))
    wall = time.perf_counter() - start
    result = {"wall": wall, **getattr(run, "timings", {})}
    result["simulated"] = replicates * (run.config.season.seconds * len(mating) + sum(mating))
    if figures:
        from embevo.monitor.plots import experiment_figures

        start = time.perf_counter()
        experiment_figures(run.store, out / "figures", run.config.experiment.name)
        result["figures"] = time.perf_counter() - start
    run.close()
    return result


def main() -> None:
    many = int(sys.argv[sys.argv.index("--replicates") + 1]) if "--replicates" in sys.argv \
        else 30
    with tempfile.TemporaryDirectory() as tmp:
        timed_run(1, Path(tmp) / "warm", figures=True)
        one = min((timed_run(1, Path(tmp) / f"one{k}", figures=True) for k in range(3)),
                  key=lambda r: r["wall"])
        print(f"exp3, 1 replicate, 120 generations: {one['wall']:6.2f} s wall (best of 3), "
              f"{one['simulated'] / 3600:4.1f} h of robot time, "
              f"{one['simulated'] / one['wall']:8,.0f} x real time")
        phases = [p for p in ("world", "tables", "mating", "records") if p in one]
        total = one["wall"] + one["figures"]
        if phases:
            other = one["wall"] - sum(one[p] for p in phases)
            rows = [*((p, one[p]) for p in phases), ("other", other)]
        else:
            rows = [("run", one["wall"])]
        for name, seconds in [*rows, ("figures", one["figures"])]:
            print(f"  {name:8s} {seconds:6.3f} s  {100 * seconds / total:5.1f} %")
        result = timed_run(many, Path(tmp) / "many")
        print(f"exp3, {many} replicates in one run: {result['wall']:6.2f} s wall, "
              f"{result['simulated'] / result['wall']:8,.0f} x real time")


if __name__ == "__main__":
    main()
