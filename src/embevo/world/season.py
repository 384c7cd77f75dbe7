"""The compiled working season: every arena of a batch stepped for a number of control
periods, arenas in parallel (or a large arena's robots in lanes, `world.lanes`). One
step: all robots sense, the network (or the held command, or the rescue routine, or the
reference random walk) picks wheel speeds, all move, contacts are resolved, collisions
start rescues, the supervisor scores the step, and the observer notes where each robot
went (`world.exploration`)."""

from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from embevo.commands import HELD_STEPS, Command
from embevo.fitness import RESCUE, account_step
from embevo.genome import PER_FULL_SPEED
from embevo.ramnet import UNSEEN, network_command
from embevo.world import contacts
from embevo.world.compile_ahead import start_compiling_ahead
from embevo.world.contacts import resolve_contacts, sector_of
from embevo.world.exploration import count_step, end_of_step, watch_robot
from embevo.world.kernel_data import (
    Drive,
    Geometry,
    Observer,
    Population,
    Recorder,
    Scratch,
    Senses,
    kernel,
    scratch_row,
)
from embevo.world.lanes import lane_robots, lane_scratch, lanes_for, meet, new_gates
from embevo.world.motion import integrate_facing, wheel_speeds
from embevo.world.neighbours import clear_robots, file_robots
from embevo.world.noise import step_key
from embevo.world.prefetch import (
    AHEAD,
    EDGES_AHEAD,
    TABLE_AHEAD,
    prefetch_command,
    prefetch_edges,
    prefetch_senses,
)
from embevo.world.rescue import rescue_plan
from embevo.world.sensors import sensor_code
from embevo.world.walk import next_leg

STATUS_FIELDS = ("hold_command", "hold_left", "drive_dir", "drive_left", "turn_dir",
                 "turn_left", "touching", "sector", "collisions", "code")
(HOLD_COMMAND, HOLD_LEFT, DRIVE_DIR, DRIVE_LEFT, TURN_DIR, TURN_LEFT, TOUCHING, SECTOR,
 COLLISIONS, CODE) = range(len(STATUS_FIELDS))
HELD_AND_RESCUE = slice(HOLD_COMMAND, TURN_LEFT + 1)
"""The status fields of a held command and of a rescue in progress (cleared between
seasons: the robots stopped for the mating season)."""
FAST, MEDIUM, RESCUE_SPEED = range(3)
HOLD = HELD_STEPS[Command.TRS2]
TRS2, TLS2 = int(Command.TRS2), int(Command.TLS2)
FF, TRL, TLL = int(Command.FF), int(Command.TRL), int(Command.TLL)
CHOOSING = -1
"""A robot's command while its code is read and its command not yet looked up: a step
senses all robots first and then looks their codes up, each robot's table entry asked for
`TABLE_AHEAD` robots before (`prefetch.prefetch_command`)."""


@kernel()
def _arena_season(b: int, steps: int, lane: int, lanes: int, gate: np.ndarray,
                  population: Population, geometry: Geometry, senses: Senses, drive: Drive,
                  params: np.ndarray, recorder: Recorder, scratch: Scratch,
                  observer: Observer) -> None:
    """Arena b stepped `steps` control periods, state in place: all its robots, or those
    of lane `lane` of `lanes` (the lanes of an arena meet at its `gate`; the first does
    what the robots share, `world.lanes`)."""
    pose, status, speeds, score = population.pose, population.status, population.speeds, \
        population.score
    tables, words, connectivity = population.tables, population.words, population.connectivity
    code_mask, distance, groups = population.code_mask, population.distance, population.groups
    walkers = population.walkers
    robots = pose.shape[1]
    arena_pose = pose[b]
    radius, wheel_base, dt, back_steps = drive.radius, drive.wheel_base, drive.dt, \
        drive.back_steps
    work = scratch_row(scratch, b)
    left, right, command, rescuing = work.left, work.right, work.command, work.rescuing
    driving, touching, contact_angle, before = work.driving, work.touching, \
        work.contact_angle, work.before
    cos_h, sin_h, facing = work.cos_h, work.sin_h, work.facing
    table_code, table_command = work.table_code, work.table_command
    lo, hi = lane_robots(robots, lane, lanes)
    lead, together = lane == 0, lanes > 1
    for r in range(lo, hi):
        table_code[r] = -1
    trail, entered, last = observer.trail[b], observer.entered[b], observer.last[b]
    ring, box, travel = observer.ring[b], observer.box[b], observer.travel[b]
    per_cell, cells_x, cells_y = 1.0 / observer.cell, observer.nx, observer.ny
    slot, every = recorder.slot[b], recorder.every
    rec_pose, rec_command, rec_code, rec_touching = recorder.pose, recorder.command, \
        recorder.code, recorder.touching
    for t in range(steps):
        if lead:
            file_robots(arena_pose, geometry, work)
        if together:
            meet(gate, lanes)
        key = step_key(population.seeds[b], population.clock[b])
        for r in range(lo, hi):
            if r + AHEAD < hi:
                prefetch_senses(r + AHEAD, arena_pose, geometry, work)
            if r + EDGES_AHEAD < hi:
                prefetch_edges(r + EDGES_AHEAD, arena_pose, senses.reach, geometry, work)
            st = status[b, r]
            rescuing[r] = st[DRIVE_LEFT] > 0 or st[TURN_LEFT] > 0
            driving[r] = st[DRIVE_LEFT] > 0
            if arena_pose[r, 2] != facing[r]:
                facing[r] = arena_pose[r, 2]
                cos_h[r], sin_h[r] = math.cos(facing[r]), math.sin(facing[r])
            if rescuing[r]:
                command[r] = RESCUE
                v = speeds[b, r, RESCUE_SPEED]
                if st[DRIVE_LEFT] > 0:
                    left[r] = right[r] = st[DRIVE_DIR] * v
                    st[DRIVE_LEFT] -= 1
                else:
                    left[r], right[r] = -st[TURN_DIR] * v, st[TURN_DIR] * v
                    st[TURN_LEFT] -= 1
                continue
            if st[HOLD_LEFT] > 0:
                command[r] = st[HOLD_COMMAND]
                st[HOLD_LEFT] -= 1
            elif walkers[b, r]:
                c, held = next_leg(key, r, st[HOLD_COMMAND], dt)
                command[r] = st[HOLD_COMMAND] = c
                st[HOLD_LEFT] = held - 1
            else:
                st[CODE] = sensor_code(arena_pose, r, radius, geometry, senses, work, key,
                                       cos_h[r], sin_h[r]) & code_mask[b, r]
                command[r] = CHOOSING
                continue
            left[r], right[r] = wheel_speeds(command[r], speeds[b, r, FAST], speeds[b, r, MEDIUM])
        for r in range(lo, hi):
            ahead = r + TABLE_AHEAD
            if ahead < hi and command[ahead] == CHOOSING and \
                    status[b, ahead, CODE] != table_code[ahead]:
                prefetch_command(tables[b, ahead], status[b, ahead, CODE])
            if command[r] != CHOOSING:
                continue
            st = status[b, r]
            code = st[CODE]
            if code == table_code[r]:
                c = table_command[r]
            else:
                c = tables[b, r, code]
                if c == UNSEEN:
                    c = network_command(words[b, r], connectivity[b], groups, code)
                    tables[b, r, code] = c
                table_code[r], table_command[r] = code, c
            command[r] = c
            if c == TRS2 or c == TLS2:
                st[HOLD_COMMAND] = c
                st[HOLD_LEFT] = HOLD - 1
            left[r], right[r] = wheel_speeds(c, speeds[b, r, FAST], speeds[b, r, MEDIUM])
        if together:
            meet(gate, lanes)
        if lead:
            clear_robots(robots, work)
        window_step = observer.at[b] + 1
        for r in range(lo, hi):
            before[r, 0], before[r, 1] = arena_pose[r, 0], arena_pose[r, 1]
            (arena_pose[r, 0], arena_pose[r, 1], arena_pose[r, 2], facing[r], cos_h[r],
             sin_h[r]) = integrate_facing(arena_pose[r, 0], arena_pose[r, 1], arena_pose[r, 2],
                                          cos_h[r], sin_h[r], left[r], right[r], wheel_base,
                                          dt)
        resolve_contacts(arena_pose, radius, geometry, work, lane, lanes, gate)
        for r in range(lo, hi):
            st = status[b, r]
            moved = math.hypot(arena_pose[r, 0] - before[r, 0], arena_pose[r, 1] - before[r, 1])
            distance[b, r] += moved
            watch_robot(trail, entered, last, ring, box, travel, r, window_step,
                        arena_pose[r, 0], arena_pose[r, 1], moved, per_cell, cells_x, cells_y)
            collided = touching[r] and (st[TOUCHING] == 0 or not rescuing[r])
            st[TOUCHING] = 1 if touching[r] else 0
            if collided:
                bearing = contact_angle[r] - arena_pose[r, 2]
                bearing = math.atan2(math.sin(bearing), math.cos(bearing))
                st[SECTOR] = sector_of(bearing)
                st[COLLISIONS] += 1
                st[HOLD_LEFT] = 0
                st[DRIVE_DIR], st[DRIVE_LEFT], st[TURN_DIR], st[TURN_LEFT] = rescue_plan(
                    bearing, speeds[b, r, RESCUE_SPEED], wheel_base, dt, back_steps,
                    driving[r])
            c = command[r]
            moving = (c == FF or c == TRL or c == TLL) and speeds[b, r, FAST] > 0.0
            account_step(params, score[b, r], c, moving, collided, st[CODE],
                         speeds[b, r, FAST] * PER_FULL_SPEED)
        end_of_step(observer, b, lo, hi)
        if together:
            meet(gate, lanes)
        if not lead:
            continue
        count_step(observer, b)
        if slot >= 0 and t % every == 0:
            k = t // every
            for r in range(robots):
                rec_pose[slot, k, r, 0] = arena_pose[r, 0]
                rec_pose[slot, k, r, 1] = arena_pose[r, 1]
                rec_pose[slot, k, r, 2] = arena_pose[r, 2]
                rec_command[slot, k, r] = command[r]
                rec_code[slot, k, r] = status[b, r, CODE]
                rec_touching[slot, k, r] = touching[r]
        population.clock[b] += 1


def run_season(steps: int, population: Population, geometry: Geometry, senses: Senses,
               drive: Drive, params: np.ndarray, recorder: Recorder, scratch: Scratch,
               observer: Observer) -> None:
    """Step every arena `steps` control periods, arenas in parallel; state in place.

    Each arena is one call of the compiled arena season, which releases the GIL; the
    arenas are cut into one run of consecutive arenas per thread (`numba.get_num_threads()`),
    so that two threads never write next to each other (neighbouring arenas share cache
    lines). Fewer arenas than threads, each of many robots, are stepped in lanes instead:
    one call per lane, the lanes of an arena meeting at its gate (`world.lanes`). One
    compiled kernel so serves every batch: a compiled parallel loop around it would be a
    second kernel, compiled apart at as much cost again (8 to 12 s on a cold cache).
    Arenas share nothing, so the order they run in changes nothing. Before the kernel's
    first call in a process, a second process may start compiling its late pieces
    (`compile_ahead`)."""
    # `overloads`, not `signatures`: that builds a list, 80 us a call, more than a control
    # period of six robots costs (an environment calls this every period)
    if not numba.config.DISABLE_JIT and not _arena_season.overloads:
        start_compiling_ahead()
    arenas, robots = population.pose.shape[:2]
    rest = (population, geometry, senses, drive, params, recorder)
    cores = numba.get_num_threads()
    threads = min(arenas, cores)
    # without numba's JIT (a debugger stepping the kernels as Python) the lanes' gate,
    # compiled atomics, cannot run
    lanes = 1 if numba.config.DISABLE_JIT else lanes_for(arenas, robots, cores)
    if lanes > 1:
        _run_in_lanes(steps, lanes, rest, scratch, observer)
        return

    def seasons_of(run: range) -> None:
        for b in run:
            _arena_season(b, steps, 0, 1, _ALONE, *rest, scratch, observer)

    if threads <= 1:
        seasons_of(range(arenas))
        return
    runs = [range(arenas * t // threads, arenas * (t + 1) // threads) for t in range(threads)]
    list(arena_threads(threads).map(seasons_of, runs))


_ALONE = new_gates(1)[0]
"""The gate of an arena stepped in one lane (never met at)."""
_lanes_running = threading.Lock()
"""One season in lanes at a time in a process: the lanes of an arena must all have a
thread at once, or the first would wait for ever at the gate."""


def _run_in_lanes(steps: int, lanes: int, rest: tuple, scratch: Scratch,
                  observer: Observer) -> None:
    """Every arena stepped in `lanes` lanes, each lane on a thread of its own."""
    arenas, robots = rest[0].pose.shape[:2]
    gates = new_gates(arenas, lanes, robots >= contacts.SHARED_SEARCH)
    works = [scratch] + [lane_scratch(scratch) for _ in range(lanes - 1)]

    def lane_of(task: tuple[int, int]) -> None:
        b, lane = task
        _arena_season(b, steps, lane, lanes, gates[b], *rest, works[lane], observer)

    tasks = [(b, lane) for b in range(arenas) for lane in range(lanes)]
    with _lanes_running:
        list(arena_threads(len(tasks)).map(lane_of, tasks))


_pools: dict[tuple[int, int], ThreadPoolExecutor] = {}


def arena_threads(threads: int) -> ThreadPoolExecutor:
    """The threads the arenas run on, started once per process and thread count: a caller
    that steps one control period at a time (an environment, a robot process's world)
    would otherwise start threads at every period, which costs more than the period."""
    key = (os.getpid(), threads)
    if key not in _pools:
        _pools[key] = ThreadPoolExecutor(threads, thread_name_prefix="embevo-arenas")
    return _pools[key]


@kernel()
def sense_all(pose: np.ndarray, code_mask: np.ndarray, seeds: np.ndarray, clock: np.ndarray,
              radius: float, geometry: Geometry, senses: Senses, scratch: Scratch,
              codes: np.ndarray) -> None:
    """Into `codes` (arena, robot): the code every robot's sensor module reads now."""
    for b in range(pose.shape[0]):
        work = scratch_row(scratch, b)
        file_robots(pose[b], geometry, work)
        key = step_key(seeds[b], clock[b])
        for r in range(pose.shape[1]):
            heading = pose[b, r, 2]
            codes[b, r] = sensor_code(pose[b], r, radius, geometry, senses, work, key,
                                      math.cos(heading), math.sin(heading)) & code_mask[b, r]
        clear_robots(pose.shape[1], work)
