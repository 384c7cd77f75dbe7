"""Lanes: one arena's robots cut among threads that step it together.

An arena of thousands of robots is more work a control period than a thread does in
real time. Its robots are cut into lanes, runs of consecutive robots, one a thread. Each
lane steps its robots through the parts of a control period in which a robot writes
only its own state: sensing and choosing a command, moving, finding which robots it may
touch (in the largest arenas, `contacts.SHARED_SEARCH`), being pushed out of the arena's
walls and obstacles, being scored and watched. The first lane alone does what robots
share: filing the robots into the robot grid, pushing pairs of robots apart (in the
order of all pairs, `world.contacts`), the observer's count of the window, the records
and the clock. Lanes meet at a gate between the parts, and the contacts' passes tell
each other there whether they moved a robot. A robot's arithmetic is the same in any
lane, and the shared parts run in the same order, so the records are those of one
thread.

Lanes pay only where an arena is large: a meeting costs about a microsecond, and six
robots step in about a microsecond. `lanes_for` decides.

A lane that comes to a gate before the others looks at it, then gives up its core between
looks, then sleeps until the last opens it (`world.waiting`). On a busy machine a lane may
have no core: lanes that only looked and yielded, keeping their cores, made the lane they
waited for wait for a core too, and two lanes beside one busy process stepped 10,086
robots three times slower than one thread.
"""

from __future__ import annotations

import numba
import numpy as np

from embevo.world.kernel_data import Scratch, kernel_part
from embevo.world.waiting import atomic_add, atomic_read, let_others_run, sleep_while, wake_all

LANE_ROBOTS = 500
"""Fewest robots a lane steps: below this an arena is stepped by one thread."""
SPINS = 1000
"""Times a lane looks at a gate before it starts to give up its core between looks."""
YIELDS = 500
"""Times it then gives up its core (about 0.3 ms here, longer than the first lane's parts
alone mostly take) before it sleeps until the gate opens."""
ARRIVED, MEETINGS, SHARES_SEARCH, SLEEPERS = range(4)
"""Where a gate holds how many lanes have come, how many meetings there have been, whether
its lanes share the contacts' first search for candidate pairs
(`contacts.resolve_contacts`) and how many lanes sleep at it."""
GATE_FIELDS = 4
"""A gate begins with those four (zeros, but SHARES_SEARCH); then, for the
contacts, two rows (by a pass's parity, so that a pass's words are never written while a
lane may still read the last pass's) of one word per lane and one for the pairs, and one
word per lane for the candidate pairs it found (`candidate_words`)."""


@kernel_part(_nrt=False)
def meet(gate: np.ndarray, lanes: int) -> None:
    """Wait at `gate` until all `lanes` lanes have come: what each wrote before is then
    seen by all. The last to come opens the gate for the next meeting, and wakes the
    lanes that sleep at it. A lane that has looked SPINS times gives up its core between
    looks, and after YIELDS more sleeps: it counts itself among the sleepers before it
    looks again, and the last counts them after it opens, so either the sleeper sees the
    gate open or the last sees the sleeper."""
    meeting = atomic_read(gate, MEETINGS)
    if atomic_add(gate, ARRIVED, 1) == lanes - 1:
        gate[ARRIVED] = 0
        atomic_add(gate, MEETINGS, 1)
        if atomic_read(gate, SLEEPERS) > 0:
            wake_all(gate, MEETINGS)
        return
    spins = 0
    while atomic_read(gate, MEETINGS) == meeting:
        spins += 1
        if spins > SPINS + YIELDS:
            atomic_add(gate, SLEEPERS, 1)
            sleep_while(gate, MEETINGS, meeting)
            atomic_add(gate, SLEEPERS, -1)
        elif spins > SPINS:
            let_others_run()


@numba.njit(cache=True, error_model="numpy", inline="always")
def lane_robots(robots: int, lane: int, lanes: int) -> tuple[int, int]:
    """The robots (first, past the last) of `lane` of `lanes`."""
    return robots * lane // lanes, robots * (lane + 1) // lanes


def lanes_for(arenas: int, robots: int, threads: int) -> int:
    """How many lanes each arena is stepped in: one while there are as many arenas as
    threads (arenas then run side by side), else as many as the threads left to each
    arena allow with at least LANE_ROBOTS robots a lane."""
    if arenas >= threads:
        return 1
    return max(1, min(threads // arenas, robots // LANE_ROBOTS))


def new_gates(arenas: int, lanes: int = 1, shared_search: bool = False) -> np.ndarray:
    """One gate per arena, for `lanes` lanes (sharing the contacts' first search for
    candidates if `shared_search`)."""
    gates = np.zeros((arenas, GATE_FIELDS + 2 * (lanes + 1) + lanes), dtype=np.int64)
    gates[:, SHARES_SEARCH] = shared_search
    return gates


@numba.njit(cache=True, error_model="numpy", inline="always")
def contact_words(p: int, lanes: int) -> int:
    """Where in a gate the words of the contacts' pass p begin: lane k's at this plus k,
    the pairs' at this plus `lanes`."""
    return GATE_FIELDS + (p % 2) * (lanes + 1)


@numba.njit(cache=True, error_model="numpy", inline="always")
def candidate_words(lanes: int) -> int:
    """Where in a gate the contacts' candidate counts begin: lane k's at this plus k."""
    return GATE_FIELDS + 2 * (lanes + 1)


def lane_scratch(scratch: Scratch) -> Scratch:
    """The working arrays for a lane other than the first: the robots' own rows are
    shared, the arrays a robot's sensing works in (rays, neighbour list) are the lane's."""
    return scratch._replace(free=np.full_like(scratch.free, np.inf),
                            dirs_x=np.zeros_like(scratch.dirs_x),
                            dirs_y=np.zeros_like(scratch.dirs_y),
                            near=np.zeros_like(scratch.near))

