"""One experiment seed, one tree of generators (DESIGN: determinism).

Children are derived by path, never by `SeedSequence.spawn`, which counts how often it
was called: the same path always names the same stream, however often it is asked for.
"""

from __future__ import annotations

import numpy as np


def seed_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """The root SeedSequence of an experiment seed (a non-negative integer)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"a seed must be a non-negative integer, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def child(seed: int | np.random.SeedSequence, *path: int) -> np.random.SeedSequence:
    """The SeedSequence at `path` below `seed`, the same on every call."""
    root = seed_sequence(seed)
    return np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, *path))


def generator(seed: int | np.random.SeedSequence, *path: int) -> np.random.Generator:
    """A Generator on the stream at `path` below `seed`."""
    return np.random.default_rng(child(seed, *path))
