"""Compiling ahead: on a cold numba cache, a second process compiles the pieces that the
arena season calls late in its step (the contacts, the observer, the motion, the rescue)
into numba's cache, while this process compiles the season itself. When the season's typing reaches
a piece, numba finds it in the cache and loads it.

numba compiles one function at a time in a process, and typing the season compiles each
piece the first time it meets it. The contacts alone are a fifth of a cold first season.
With two processes, two cores compile at once. Each piece is compiled for exactly the
types the season calls it with, so the season loads the code it would have compiled
itself, and the records stay the same. Nothing waits on the second process: if a piece
is not in the cache yet when the season needs it, the season compiles it itself.
"""

from __future__ import annotations

import atexit
import functools
import os
import subprocess
import sys
import threading

from numba import typeof, types

from embevo._numba_cache import season_compiled
from embevo.world.contacts import resolve_contacts, sector_of
from embevo.world.exploration import end_of_step
from embevo.world.kernel_data import Drive, Geometry, Observer, Population, Scratch
from embevo.world.lanes import new_gates
from embevo.world.motion import integrate_facing, wheel_speeds
from embevo.world.rescue import rescue_plan


def late_pieces(population: Population, geometry: Geometry, drive: Drive,
                scratch: Scratch, observer: Observer) -> list[tuple[object, tuple]]:
    """The pieces the arena season calls after the robots have sensed, each with the
    argument types it is called with there (read off the season's records), in the
    order they are compiled: the largest first, the contacts, then the observer's end of
    a step (with the enclosing circle it calls)."""
    row = Scratch(*(column[0] for column in scratch))
    f64, i64 = types.float64, types.int64
    return [
        (resolve_contacts, (typeof(population.pose[0]), typeof(drive.radius),
                            typeof(geometry), typeof(row), i64, i64, typeof(new_gates(1)[0]))),
        (end_of_step, (typeof(observer), i64, i64, i64)),
        (wheel_speeds, (typeof(row.command[0]), f64, f64)),
        (integrate_facing, (f64,) * 9),
        (sector_of, (f64,)),
        (rescue_plan, (f64, f64, typeof(drive.wheel_base), typeof(drive.dt),
                       typeof(drive.back_steps), typeof(row.driving[0]))),
    ]


@functools.cache
def start_compiling_ahead() -> subprocess.Popen | None:
    """Start the second process, at most once in a process: only when numba's cache does
    not hold the arena season yet and there is a second core. The process started, or
    None. It is reaped when it ends, and stopped if this process exits first."""
    if (os.cpu_count() or 1) < 2 or season_compiled(dict(os.environ)):
        return None
    try:
        helper = subprocess.Popen(
            [sys.executable, "-c", f"from {__name__} import main; main()"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None
    threading.Thread(target=helper.wait, name="embevo-compile-ahead", daemon=True).start()
    atexit.register(_stop, helper)
    return helper


def _stop(helper: subprocess.Popen) -> None:
    """End the second process if it is still compiling (numba writes each cache file
    whole, so nothing half-written is left)."""
    if helper.poll() is None:
        helper.kill()
        helper.wait()


def main() -> None:
    """The second process: compile the late pieces for the records of a world like any
    other (their types depend neither on the arena nor on the number of robots)."""
    from embevo.fitness import rules_named
    from embevo.world.arena import load_arena
    from embevo.world.batch import BatchWorld

    world = BatchWorld(load_arena("simple"), rules_named("chapter-exp1"), arenas=1, robots=1)
    population, geometry, _, drive, _, _, scratch, observer = world.kernel_arguments(
        *world.begin_season())
    for piece, signature in late_pieces(population, geometry, drive, scratch, observer):
        piece.compile(signature)
