"""How long this machine's memory takes now: the wait of one read at a random place in
512 MiB, each read's address given by the one before (a pointer chase, so that no read
can start before the last has come back).

A season among 10,086 robots reads its command tables, clearance field and obstacle
edges (about 750 MB) at places that change robot after robot, so its speed follows the
memory's; the six-robot step, whose data fits the caches, follows the cores'. On a shared
machine the two change apart: the memory is shared with other machines' work. Printed
beside a benchmark's figures (`populations.py`), it tells a slow moment of the memory
from a slow moment of the code.

Run: .venv/bin/python benchmarks/memory_latency.py [--mib M] [--reads K]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

MIB = 512
READS = 2_000_000


def chase_ring(mib: int = MIB, seed: int = 0) -> np.ndarray:
    """A ring of `mib` MiB of int64 slots, each holding the index of the next slot to
    read, in a random order that visits every slot once."""
    slots = mib * 2**20 // 8
    order = np.random.default_rng(seed).permutation(slots)
    ring = np.empty(slots, dtype=np.int64)
    ring[order] = np.roll(order, -1)
    return ring


@numba.njit(cache=True)
def _chase(ring: np.ndarray, reads: int) -> int:
    """Follow the ring for `reads` reads; where it ended (returned, so that the reads
    are not optimised away)."""
    at = 0
    for _ in range(reads):
        at = ring[at]
    return at


def random_read_ns(ring: np.ndarray, reads: int = READS) -> float:
    """ns a read following `ring` waits, the median of three runs."""
    _chase(ring, 1000)
    times = []
    for _ in range(3):
        start = time.perf_counter()
        _chase(ring, reads)
        times.append((time.perf_counter() - start) / reads * 1e9)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mib", type=int, default=MIB, help="Size of the ring in MiB.")
    parser.add_argument("--reads", type=int, default=READS, help="Reads a run.")
    args = parser.parse_args()
    if args.mib < 1 or args.reads < 1:
        parser.error("--mib and --reads must be at least 1")
    ns = random_read_ns(chase_ring(args.mib), args.reads)
    print(f"a random read in {args.mib} MiB: {ns:.1f} ns")


if __name__ == "__main__":
    main()
