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
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from embevo.world.kernel_data import Scratch, kernel_part

LANE_ROBOTS = 500
"""Fewest robots a lane steps: below this an arena is stepped by one thread."""
SPINS = 1000
"""Times a lane looks at the gate before it lets another thread have the core: on a busy
machine the lane it waits for may be waiting for a core."""
GATE_FIELDS = 3
"""A gate begins with (lanes arrived, meetings so far), zeros to begin, and whether the
lanes share the contacts' search for candidates (`SHARES_SEARCH`); then, for the
contacts, two rows (by a pass's parity, so that a pass's words are never written while a
lane may still read the last pass's) of one word per lane and one for the pairs, and one
word per lane for the candidate pairs it found (`candidate_words`)."""


@intrinsic
def _atomic_add(typingctx, array, index, value):
    """Add `value` to array[index] at once for every thread; the value before."""
    signature = types.int64(array, types.intp, types.int64)

    def codegen(context, builder, sig, args):
        view = context.make_array(sig.args[0])(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, sig.args[0], view, [args[1]])
        return builder.atomic_rmw("add", pointer, args[2], "seq_cst")
    return signature, codegen


@intrinsic
def _atomic_read(typingctx, array, index):
    """array[index] as every thread sees it now."""
    signature = types.int64(array, types.intp)

    def codegen(context, builder, sig, args):
        view = context.make_array(sig.args[0])(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, sig.args[0], view, [args[1]])
        return builder.load_atomic(pointer, "seq_cst", 8)
    return signature, codegen


@intrinsic
def _let_others_run(typingctx):
    """Give up the core (sched_yield)."""
    signature = types.int32()

    def codegen(context, builder, sig, args):
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.IntType(32), []), "sched_yield")
        return builder.call(function, [])
    return signature, codegen


@kernel_part(_nrt=False)
def meet(gate: np.ndarray, lanes: int) -> None:
    """Wait at `gate` until all `lanes` lanes have come: what each wrote before is then
    seen by all. The last to come opens the gate for the next meeting."""
    meeting = _atomic_read(gate, 1)
    if _atomic_add(gate, 0, 1) == lanes - 1:
        gate[0] = 0
        _atomic_add(gate, 1, 1)
        return
    spins = 0
    while _atomic_read(gate, 1) == meeting:
        spins += 1
        if spins > SPINS:
            _let_others_run()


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


SHARES_SEARCH = 2
"""Where a gate says whether its lanes share the contacts' first search for candidate
pairs (`contacts.resolve_contacts`)."""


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

