"""One experiment seed, one tree of generators (DESIGN: determinism).

Children are derived by path, never by `SeedSequence.spawn`, which counts how often it
was called: the same path always names the same stream, however often it is asked for.

The tree: replicate b is child b of the experiment seed (so replicate b of a
10-replicate run is a 1-replicate run's replicate b), and below each replicate every
stream has its number in `Stream`; below the arena's, `ArenaStream`'s. Every use of a
stream names it from here.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Stream(IntEnum):
    """The streams below a replicate."""

    CONNECTIVITY = 0
    """The connectivity matrix its robots share."""
    CHROMOSOMES = 1
    """The initial chromosomes."""
    ARENA = 2
    """The arena: placement and sensor noise (`ArenaStream`)."""
    RADIO = 3
    """The simulated medium: loss, corruption, duplication."""
    ROBOT = 4
    """(ROBOT, i): robot i's own choices (its mating, mutation, back-off)."""
    SELECTION = 5
    """The population's shared selection seed."""
    TEAM_ARENA = 6
    """(TEAM_ARENA, t): the arena of team t >= 1 of a central baseline (team 0 plays in the
    replicate's own ARENA, so a baseline of one team meets the embedded run's arena)."""
    CENTRAL = 7
    """(CENTRAL, g): a central baseline's selection and variation after generation g."""
    LINK = 9
    """(LINK, i): the faults robot i's real-time radio link injects (process mode)."""


class ArenaStream(IntEnum):
    """The streams below a replicate's arena."""

    NOISE = 0
    """The seed of the sensors' counter-based noise."""
    PLACEMENT = 1
    """Where the robots start."""


def replicate_seed(seed: int | np.random.SeedSequence, b: int) -> np.random.SeedSequence:
    """Replicate b's node of the tree."""
    return child(seed, b)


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
