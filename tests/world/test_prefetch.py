"""Prefetching: a hint compiled into the kernels that changes nothing they compute."""

from __future__ import annotations

import numba
import numpy as np

from embevo.world.prefetch import _prefetch


@numba.njit
def _sum_prefetching(values, ahead):
    total = 0.0
    for i in range(values.shape[0]):
        if i + ahead < values.shape[0]:
            _prefetch(values, i + ahead)
        total += values[i]
    return total


def test_a_prefetch_compiles_to_the_processors_hint_and_leaves_the_result_alone():
    values = np.random.default_rng(5).uniform(size=1000)
    in_order = 0.0
    for value in values:
        in_order += float(value)
    assert _sum_prefetching(values, 12) == _sum_prefetching(values, 10_000) == in_order
    assert "llvm.prefetch" in _sum_prefetching.inspect_llvm(_sum_prefetching.signatures[0])
