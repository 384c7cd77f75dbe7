"""Counter-based random numbers for compiled code.

Each draw is a hash of (arena seed, clock, robot, channel), so an arena's noise does not
depend on which other arenas share its batch or on thread scheduling: one seed fixes a run.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.world.kernel_data import kernel_part

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@kernel_part()
def splitmix(z: np.uint64) -> np.uint64:
    """The splitmix64 finaliser: a bijective scramble of 64 bits."""
    z = z + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


NORMAL_BOUND = 8.6
"""No `normal` draw exceeds this in size: u1 < 1 is a multiple of 2**-53, so
sqrt(-2 ln(1 - u1)) <= sqrt(106 ln 2) = 8.5717. A distance more than NORMAL_BOUND
noise deviations past a threshold can never be read below it."""


@numba.njit(cache=True, error_model="numpy")
def step_key(seed: np.uint64, clock: np.int64) -> np.uint64:
    """The part of every draw that only the arena and the step fix (worked out once a step)."""
    return splitmix(seed ^ splitmix(np.uint64(clock)))


@kernel_part()
def keyed_uniform(key: np.uint64, robot: np.int64, channel: np.int64) -> float:
    """`uniform` from a step's key."""
    z = splitmix(key ^ np.uint64(robot * 64 + channel))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True, error_model="numpy")
def keyed_normal(key: np.uint64, robot: np.int64, channel: np.int64) -> float:
    """`normal` from a step's key (Box-Muller over two uniform channels)."""
    u1 = keyed_uniform(key, robot, 2 * channel)
    u2 = keyed_uniform(key, robot, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


NORMAL_BUCKETS = 4096


def _normal_bounds() -> np.ndarray:
    """For each bucket i of the first uniform u1 of a `keyed_normal` draw (u1 in
    [i, i+1) / NORMAL_BUCKETS), a bound of the draw's size: sqrt(-2 ln(1 - u1)) grows
    with u1, so its value at the bucket's top bounds the bucket (widened a little for
    rounding); the last bucket is bounded by NORMAL_BOUND."""
    top = np.arange(1, NORMAL_BUCKETS + 1) / NORMAL_BUCKETS
    with np.errstate(divide="ignore"):
        bounds = np.sqrt(-2.0 * np.log(1.0 - top)) * (1.0 + 1e-9)
    bounds[-1] = NORMAL_BOUND
    return bounds


NORMAL_BOUNDS = _normal_bounds()


@numba.njit(cache=True, error_model="numpy")
def keyed_normal_bound(key: np.uint64, robot: np.int64, channel: np.int64) -> float:
    """A bound of |keyed_normal(key, robot, channel)| from its first uniform alone, at the
    cost of one hash: enough to tell, most of the time, that the draw cannot move a
    reading across a threshold, so that the draw itself (a log and a cosine) is skipped."""
    u1 = keyed_uniform(key, robot, 2 * channel)
    return NORMAL_BOUNDS[np.int64(u1 * NORMAL_BUCKETS)]


NORMAL_REACH_SLACK = 1.0 + 1e-9
"""Widens `keyed_normal_may_reach`'s bound past any rounding of the draw."""


@numba.njit(cache=True, error_model="numpy")
def keyed_normal_may_reach(key: np.uint64, robot: np.int64, channel: np.int64, scale: float,
                           size: float) -> bool:
    """Whether |scale * keyed_normal(key, robot, channel)| may reach `size`: False only
    when it surely does not. Like `keyed_normal_bound`, from the first uniform alone, but
    without a table or a logarithm, so that it compiles to vector code: the draw's size
    is at most sqrt(-2 ln(1 - u1)), and -ln(1 - u) <= u (2 - u) / (2 (1 - u)) (term by
    term of their series), so the test is scale^2 u1 (2 - u1) >= size^2 (1 - u1)."""
    u1 = keyed_uniform(key, robot, 2 * channel)
    return scale * scale * u1 * (2.0 - u1) * NORMAL_REACH_SLACK >= size * size * (1.0 - u1)


@numba.njit(cache=True, error_model="numpy")
def uniform(seed: np.uint64, clock: np.int64, robot: np.int64, channel: np.int64) -> float:
    """A uniform draw in [0, 1) for this arena, step, robot and channel."""
    return keyed_uniform(step_key(seed, clock), robot, channel)


@numba.njit(cache=True, error_model="numpy")
def normal(seed: np.uint64, clock: np.int64, robot: np.int64, channel: np.int64) -> float:
    """A standard normal draw for this arena, step, robot and channel, |draw| < NORMAL_BOUND."""
    return keyed_normal(step_key(seed, clock), robot, channel)
