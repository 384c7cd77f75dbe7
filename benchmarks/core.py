"""Benchmark of the evolutionary core: compiling RAM networks and evaluating commands.

Prints the time to compile one Experiment 1 network (7 groups x 7 neurons x 2 inputs)
to its 65,536-entry command table, the same per network when 64 compile at once, and
commands per second from the reference evaluation and from the compiled table.
Run: .venv/bin/python benchmarks/core.py
"""

from __future__ import annotations

import time

import numpy as np

from embevo.ramnet import CODE_COUNT, NetworkSpec, compile_tables, connectivity_matrix, evaluate


def best_of(repeats: int, fn) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    rng = np.random.default_rng(0)
    spec = NetworkSpec(groups=7, neurons=7, inputs=2)
    connectivity = connectivity_matrix(spec, rng)
    bits = rng.integers(0, 2, size=spec.total_bits, dtype=np.uint8)
    stack = rng.integers(0, 2, size=(64, spec.total_bits), dtype=np.uint8)

    one = best_of(20, lambda: compile_tables(spec, connectivity, bits))
    many = best_of(5, lambda: compile_tables(spec, connectivity, stack))

    codes = rng.integers(0, CODE_COUNT, size=20_000)
    reference = best_of(3, lambda: [evaluate(spec, connectivity, bits, int(c)) for c in codes])

    table = compile_tables(spec, connectivity, bits)
    lookups = rng.integers(0, CODE_COUNT, size=10_000_000)
    lookup = best_of(5, lambda: table[lookups])

    print(f"network                     : {spec.groups}x{spec.neurons}x{spec.inputs}, "
          f"{spec.total_bits} bits")
    print(f"compile one network         : {one * 1e3:8.2f} ms")
    print(f"compile 64 at once          : {many / 64 * 1e3:8.2f} ms per network")
    print(f"reference evaluation        : {len(codes) / reference:12,.0f} commands/s")
    print(f"compiled table lookup       : {len(lookups) / lookup:12,.0f} commands/s")


if __name__ == "__main__":
    main()
