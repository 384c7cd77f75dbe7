"""Prefetching: asking the processor to load, a few robots ahead, what a robot's step will
look up in the arena's grids.

Robots are numbered in no order of place, so among thousands each one's cell of the
robot grid, of the clearance field and of the obstacle grid lies far in memory from the
last robot's, and every look-up waits for memory. A robot's sensing takes longer than the
processor can look ahead by itself; a prefetch `AHEAD` robots before lets those loads run
while the robots between are stepped. A prefetch is a hint: what is computed is the same
with or without it.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from embevo.world.clearance import carried_bound_rules_out
from embevo.world.geometry import cell_of
from embevo.world.kernel_data import Geometry, Scratch

AHEAD = 12
"""How many robots ahead the look-ups are prefetched: enough for the loads to arrive
before the robot is stepped (among 10,086 robots a step without prefetching took 1.05
times as long as with it 4 ahead, 1.10 times as with it 12 ahead)."""
TABLE_AHEAD = 48
"""How many robots ahead a robot's command-table entry is prefetched, once every robot's
code is read: looking a code up takes a few ns, so the entry is asked for many robots
before."""
EDGES_AHEAD = 6
"""How many robots ahead the edges a robot's sensing reads are prefetched: fewer than
`AHEAD`, so that where they lie (prefetched `AHEAD` robots before) is there to be read."""


@intrinsic
def _prefetch(typingctx, array, index):
    """Hint that array[index] will be read soon (llvm.prefetch: a read, kept in every
    cache level)."""
    signature = types.void(array, types.intp)

    def codegen(context, builder, sig, args):
        view = context.make_array(sig.args[0])(context, builder, args[0])
        pointer = cgutils.get_item_pointer(context, builder, sig.args[0], view, [args[1]])
        byte_pointer = ir.IntType(8).as_pointer()
        word = ir.IntType(32)
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [byte_pointer, word, word, word]),
            "llvm.prefetch.p0")
        builder.call(function, [builder.bitcast(pointer, byte_pointer), ir.Constant(word, 0),
                                ir.Constant(word, 3), ir.Constant(word, 1)])
        return context.get_dummy_value()
    return signature, codegen


@numba.njit(cache=True, error_model="numpy", inline="always")
def prefetch_neighbours(r: int, geometry: Geometry, scratch: Scratch) -> None:
    """Prefetch the robot grid's cells around filed robot r (three runs of three cells)."""
    stride = geometry.robot_ny + 2
    home = scratch.home[r]
    for side in range(-1, 2):
        _prefetch(scratch.head, home + side * stride - 1)


@numba.njit(cache=True, error_model="numpy", inline="always")
def prefetch_senses(r: int, pose: np.ndarray, geometry: Geometry, scratch: Scratch) -> None:
    """Prefetch what robot r's sensing looks up first: its cells of the robot grid, of the
    clearance field and of the obstacle grid's list."""
    x, y = pose[r, 0], pose[r, 1]
    prefetch_neighbours(r, geometry, scratch)
    _prefetch(geometry.clearance, cell_of(x, y, geometry.clear_cell, geometry.clear_nx,
                                          geometry.clear_ny))
    _prefetch(geometry.edges_at[:, 0], cell_of(x, y, geometry.cell, geometry.nx, geometry.ny))


@numba.njit(cache=True, error_model="numpy", inline="always")
def prefetch_edges(r: int, pose: np.ndarray, reach: float, geometry: Geometry,
                   scratch: Scratch) -> None:
    """Prefetch the first rows of the edges robot r's sensing will read in its cell of the
    obstacle grid, unless its carried clearance bound rules the arena out. Called fewer
    robots ahead than `prefetch_senses`, whose prefetch of where the cell's rows start has
    arrived by then."""
    x, y = pose[r, 0], pose[r, 1]
    if carried_bound_rules_out(x, y, reach, r, scratch):
        return
    c = cell_of(x, y, geometry.cell, geometry.nx, geometry.ny)
    first, end = geometry.edges_at[c, 0], geometry.edges_at[c + 1, 0]
    for row in range(first, end if end < first + 4 else first + 4, 2):
        _prefetch(geometry.edges[:, 0], row)


@numba.njit(cache=True, error_model="numpy", inline="always")
def prefetch_command(table: np.ndarray, code: int) -> None:
    """Prefetch a robot's command-table entry for `code` (64 kB a robot: among thousands
    of robots every entry read is a miss)."""
    _prefetch(table, code)
