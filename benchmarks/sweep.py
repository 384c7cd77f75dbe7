"""Benchmark of sweeps: 30 replicates of each of exp1, exp2 and exp3 (120 generations)
as one `embevo sweep` on a local Dask cluster with 1 and with 2 workers, against
`embevo run --replicates 30` run three times in sequence. Prints wall time, replicates per
minute and the speed-up over the sequential runs. Every figure is of whole commands (the
cluster's start and the records included).
Run: .venv/bin/python benchmarks/sweep.py [--replicates N]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PRESETS = ("exp1", "exp2", "exp3")


def timed(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--replicates", type=int, default=30)
    replicates = parser.parse_args().replicates
    embevo = [sys.executable, "-m", "embevo"]
    total = replicates * len(PRESETS)
    with tempfile.TemporaryDirectory() as tmp:
        timed([*embevo, "run", "exp1", "--generations", "2", "--out", f"{tmp}/warm"])
        sequential = sum(timed([*embevo, "run", p, "--replicates", str(replicates),
                                "--out", f"{tmp}/run-{p}"]) for p in PRESETS)
        rows = [("run --replicates, 3 in sequence", sequential)]
        for workers in (1, 2):
            others = [a for p in PRESETS[1:] for a in ("--preset", p)]
            wall = timed([*embevo, "sweep", PRESETS[0], *others, "--replicates",
                          str(replicates), "--workers", str(workers),
                          "--out", str(Path(tmp) / f"sweep-{workers}")])
            rows.append((f"sweep, {workers} worker(s)", wall))
    print(f"{total} replicate-runs of 120 generations ({', '.join(PRESETS)}, "
          f"{replicates} replicates each)")
    for name, wall in rows:
        print(f"{name:34s} {wall:7.1f} s wall  {total / wall * 60:6.1f} replicates/min  "
              f"speed-up {sequential / wall:4.2f}x")


if __name__ == "__main__":
    main()
