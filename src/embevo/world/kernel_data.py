"""The world as the compiled kernels read it: a few named records instead of long
argument lists. Each groups what one part of the model owns; numba compiles them as
typed tuples, so reading a field costs what reading a local does."""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np


class Geometry(NamedTuple):
    """The static arena and the grids that find what is near a point.

    Obstacle grid: cell c of side `cell` holds in `edges` rows `edges_at[c, 0]` up to
    `edges_at[c, 1]` the segments (ax, ay, bx, by) and from there up to `edges_at[c + 1, 0]`
    the discs (x, y, radius, 0) a robot in it may touch or see (`grid.cell_edges`).
    Clearance field: `clearance[c]` bounds from below the distance from any point of fine
    cell c to any edge. Robot grid: cells of side `robot_cell`, wide
    enough that robots that can see or touch each other are in neighbouring cells.
    """

    edges: np.ndarray
    edges_at: np.ndarray
    cell: float
    nx: int
    ny: int
    clearance: np.ndarray
    clear_cell: float
    clear_nx: int
    clear_ny: int
    robot_cell: float
    robot_nx: int
    robot_ny: int


class Senses(NamedTuple):
    """The IR sensors: directions (rad), beam ray offsets (rad), every ray's unit
    direction in the robot's frame (`sensors.ray_offsets`), range, noise, and `reach`, the
    distance from a robot's centre beyond which nothing can be read, noise included."""

    angles: np.ndarray
    beam: np.ndarray
    offsets: np.ndarray
    range: float
    noise_sd: float
    false_rate: float
    reach: float


class Drive(NamedTuple):
    """The body and its control period: radius, wheel base (m), step (s), and the rescue
    routine's back-off in steps."""

    radius: float
    wheel_base: float
    dt: float
    back_steps: int


class Population(NamedTuple):
    """Every arena's robots, shaped (arena, robot, ...): bodies, the supervisor's status
    and score, and each robot's configuration. `tables[b, r, code]` is the command for a
    code, or UNSEEN until the robot's network (`words`, read through the arena's
    `connectivity`, winner among `groups`) has been asked. A robot marked in `walkers`
    is driven instead by the sensor-blind random walk (`world.walk`), a reference
    controller."""

    pose: np.ndarray
    status: np.ndarray
    score: np.ndarray
    distance: np.ndarray
    clock: np.ndarray
    tables: np.ndarray
    code_mask: np.ndarray
    speeds: np.ndarray
    seeds: np.ndarray
    words: np.ndarray
    connectivity: np.ndarray
    groups: int
    walkers: np.ndarray


class Recorder(NamedTuple):
    """Trajectory buffers: arena b records into slot[b] (-1: not recorded) every `every`
    steps its poses, commands, codes and contacts."""

    slot: np.ndarray
    every: int
    pose: np.ndarray
    command: np.ndarray
    code: np.ndarray
    touching: np.ndarray


class Observer(NamedTuple):
    """The observer's exploration measures of the season under way (`world.exploration`):
    coverage cells of side `cell` (nx x ny, numbered ix * ny + iy); per arena and robot
    the cells its centre entered, in order (`trail`, of which `entered` are written, the
    latest also in `last`), the distance it travelled in the current loop window, the
    loops counted and the bounding box of the window's positions (`box`); per arena the
    window's positions of all its robots (`ring`, (steps + 1, robots, 2), start included),
    the steps into the current window (`at`) and the whole windows so far; the order in which
    the enclosing circle takes a window's points; a loop's least travel and largest
    radius (m)."""

    cell: float
    nx: int
    ny: int
    trail: np.ndarray
    entered: np.ndarray
    last: np.ndarray
    ring: np.ndarray
    box: np.ndarray
    travel: np.ndarray
    loops: np.ndarray
    at: np.ndarray
    windows: np.ndarray
    order: np.ndarray
    loop_travel: float
    loop_radius: float


class Scratch(NamedTuple):
    """Working arrays, one row per arena, made once with the world (`new_scratch`):
    the robot grid's lists (`head` per cell, border included, `next` per robot, `home`
    cell per robot), a neighbour list, the rays' free distances and directions, contact
    depths and angles, and the step's wheel speeds, commands, flags and each heading's
    cosine and sine (of the heading in `facing`, kept from step to step: NaN until worked
    out), and the last code each robot looked up in its command table with the command
    found (`table_code`, -1 for none yet in this call of the kernel: a robot's table may
    change between calls), so that a robot reading the same code again, as robots mostly
    do, needs no read of its 64 kB table, which thousands of robots' tables make a cache
    miss; and where each robot last read the clearance field, with the bound read
    (`clear_x`, `clear_y`, `clear_bound`, -inf until read: `clearance.arena_may_be_near`);
    and the contacts' candidate pairs with how far each robot has been pushed in the step
    (`pairs`, `shift`: `contacts.resolve_contacts`)."""

    head: np.ndarray
    next: np.ndarray
    home: np.ndarray
    near: np.ndarray
    free: np.ndarray
    dirs_x: np.ndarray
    dirs_y: np.ndarray
    depth: np.ndarray
    contact_angle: np.ndarray
    touching: np.ndarray
    left: np.ndarray
    right: np.ndarray
    command: np.ndarray
    rescuing: np.ndarray
    driving: np.ndarray
    before: np.ndarray
    cos_h: np.ndarray
    sin_h: np.ndarray
    facing: np.ndarray
    table_code: np.ndarray
    table_command: np.ndarray
    clear_x: np.ndarray
    clear_y: np.ndarray
    clear_bound: np.ndarray
    pairs: np.ndarray
    shift: np.ndarray


PAIRS_PER_ROBOT = 4
"""Candidate pairs of contacts kept per robot (`contacts.resolve_contacts`); beyond, its
later passes find pairs through the robot grid."""


def new_scratch(arenas: int, robots: int, geometry: Geometry, senses: Senses) -> Scratch:
    """Working arrays for `arenas` arenas of `robots` robots."""
    rays = senses.angles.shape[0] * senses.beam.shape[0]
    shape = (arenas, robots)
    return Scratch(
        np.full((arenas, (geometry.robot_nx + 2) * (geometry.robot_ny + 2)), -1, dtype=np.int64),
        np.full(shape, -1, dtype=np.int64), np.zeros(shape, dtype=np.int64),
        np.zeros(shape, dtype=np.int64), np.full((arenas, rays), np.inf),
        np.zeros((arenas, rays)), np.zeros((arenas, rays)), np.zeros(shape), np.zeros(shape),
        np.zeros(shape, dtype=np.bool_), np.zeros(shape), np.zeros(shape),
        np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=np.bool_),
        np.zeros(shape, dtype=np.bool_), np.zeros((arenas, robots, 2)), np.zeros(shape),
        np.zeros(shape), np.full(shape, np.nan), np.full(shape, -1, dtype=np.int64),
        np.zeros(shape, dtype=np.int64), np.zeros(shape), np.zeros(shape),
        np.full(shape, -np.inf), np.zeros((arenas, PAIRS_PER_ROBOT * robots + 16, 2),
                                          dtype=np.int64), np.zeros(shape))


@numba.njit(cache=True, error_model="numpy", inline="always")
def scratch_row(scratch: Scratch, b: int) -> Scratch:
    """Arena b's working arrays."""
    return Scratch(scratch.head[b], scratch.next[b], scratch.home[b], scratch.near[b],
                   scratch.free[b], scratch.dirs_x[b], scratch.dirs_y[b], scratch.depth[b],
                   scratch.contact_angle[b], scratch.touching[b], scratch.left[b],
                   scratch.right[b], scratch.command[b], scratch.rescuing[b],
                   scratch.driving[b], scratch.before[b], scratch.cos_h[b],
                   scratch.sin_h[b], scratch.facing[b], scratch.table_code[b],
                   scratch.table_command[b], scratch.clear_x[b], scratch.clear_y[b],
                   scratch.clear_bound[b], scratch.pairs[b], scratch.shift[b])


def kernel():
    """numba.njit for the world's outer kernels: cached, and compiled without numba's
    reference counting (`_nrt=False`). The kernels allocate nothing (their arrays come
    in, `new_scratch`), and counting references to every array a record hands out costs
    more than the model's arithmetic: about twice the time of a working season. They
    release the GIL, so that a run records one generation while the next one works, and
    so that threads can step arenas side by side (`season.run_season`). They are called
    from Python only, so they are compiled without the C entry point (`no_cfunc_wrapper`)."""
    return numba.njit(cache=True, _nrt=False, error_model="numpy", nogil=True,
                      no_cfunc_wrapper=True)


def kernel_part(**options):
    """numba.njit for a compiled piece that only the kernels call: cached, and compiled
    without numba's entry points from Python (its CPython and C wrappers), which would be
    compiled for nothing and, for a piece that takes records, cost more to compile than
    the piece itself. Compiled code writes min, max and int of scalars as a conditional
    and an np.int64 cast: numba compiles those builtins as functions of their own."""
    return numba.njit(cache=True, error_model="numpy", no_cpython_wrapper=True,
                      no_cfunc_wrapper=True, **options)
