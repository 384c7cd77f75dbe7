"""The compiled working season: every arena of a batch stepped for a number of control
periods, arenas in parallel. One step: all robots sense, the network (or the held command,
or the rescue routine) picks wheel speeds, all move, contacts are resolved, collisions
start rescues, and the supervisor scores the step."""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.commands import HELD_STEPS, Command
from embevo.fitness import RESCUE, account_step
from embevo.world.contacts import resolve_contacts, sector_of
from embevo.world.motion import integrate, wheel_speeds
from embevo.world.rescue import rescue_plan
from embevo.world.sensors import sensor_code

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


@numba.njit(cache=True)
def _arena_season(b, steps, pose, status, score, distance, clock, tables, code_mask, speeds,
                  seeds, params, radius, wheel_base, dt, angles, beam, sensor_range, noise_sd,
                  false_rate, segments, discs, seg_start, seg_ids, disc_start, disc_ids,
                  cell, nx, ny, back_steps, rec_slot, rec_every, rec_pose, rec_command,
                  rec_code, rec_touch):
    robots = pose.shape[1]
    arena_pose = pose[b]
    left = np.zeros(robots)
    right = np.zeros(robots)
    command = np.zeros(robots, dtype=np.int64)
    rescuing = np.zeros(robots, dtype=np.bool_)
    driving = np.zeros(robots, dtype=np.bool_)
    touching = np.zeros(robots, dtype=np.bool_)
    contact_angle = np.zeros(robots)
    before = np.zeros((robots, 2))
    slot = rec_slot[b]
    for t in range(steps):
        now = clock[b]
        for r in range(robots):
            st = status[b, r]
            rescuing[r] = st[DRIVE_LEFT] > 0 or st[TURN_LEFT] > 0
            driving[r] = st[DRIVE_LEFT] > 0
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
            else:
                code = sensor_code(arena_pose, r, radius, angles, beam, sensor_range, noise_sd,
                                   false_rate, segments, discs, seg_start, seg_ids, disc_start,
                                   disc_ids, cell, nx, ny, seeds[b], now) & code_mask[b, r]
                st[CODE] = code
                command[r] = tables[b, r, code]
                if command[r] == TRS2 or command[r] == TLS2:
                    st[HOLD_COMMAND] = command[r]
                    st[HOLD_LEFT] = HOLD - 1
            left[r], right[r] = wheel_speeds(command[r], speeds[b, r, FAST], speeds[b, r, MEDIUM])
        for r in range(robots):
            before[r, 0], before[r, 1] = arena_pose[r, 0], arena_pose[r, 1]
            arena_pose[r, 0], arena_pose[r, 1], arena_pose[r, 2] = integrate(
                arena_pose[r, 0], arena_pose[r, 1], arena_pose[r, 2], left[r], right[r],
                wheel_base, dt)
        resolve_contacts(arena_pose, radius, segments, discs, seg_start, seg_ids, disc_start,
                         disc_ids, cell, nx, ny, touching, contact_angle)
        for r in range(robots):
            st = status[b, r]
            distance[b, r] += math.hypot(arena_pose[r, 0] - before[r, 0],
                                         arena_pose[r, 1] - before[r, 1])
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
            account_step(params, score[b, r], c, moving, collided)
        if slot >= 0 and t % rec_every == 0:
            k = t // rec_every
            for r in range(robots):
                rec_pose[slot, k, r, 0] = arena_pose[r, 0]
                rec_pose[slot, k, r, 1] = arena_pose[r, 1]
                rec_pose[slot, k, r, 2] = arena_pose[r, 2]
                rec_command[slot, k, r] = command[r]
                rec_code[slot, k, r] = status[b, r, CODE]
                rec_touch[slot, k, r] = touching[r]
        clock[b] += 1


@numba.njit(cache=True, parallel=True)
def run_season(steps, pose, status, score, distance, clock, tables, code_mask, speeds, seeds,
               params, radius, wheel_base, dt, angles, beam, sensor_range, noise_sd, false_rate,
               segments, discs, seg_start, seg_ids, disc_start, disc_ids, cell, nx, ny,
               back_steps, rec_slot, rec_every, rec_pose, rec_command, rec_code, rec_touch):
    """Step every arena `steps` control periods, arenas in parallel; state in place."""
    for b in numba.prange(pose.shape[0]):
        _arena_season(b, steps, pose, status, score, distance, clock, tables, code_mask,
                      speeds, seeds, params, radius, wheel_base, dt, angles, beam, sensor_range,
                      noise_sd, false_rate, segments, discs, seg_start, seg_ids, disc_start,
                      disc_ids, cell, nx, ny, back_steps, rec_slot, rec_every, rec_pose,
                      rec_command, rec_code, rec_touch)


@numba.njit(cache=True)
def run_season_serial(steps, pose, status, score, distance, clock, tables, code_mask, speeds,
                      seeds, params, radius, wheel_base, dt, angles, beam, sensor_range,
                      noise_sd, false_rate, segments, discs, seg_start, seg_ids, disc_start,
                      disc_ids, cell, nx, ny, back_steps, rec_slot, rec_every, rec_pose,
                      rec_command, rec_code, rec_touch):
    """`run_season` on one thread: a single arena gains nothing from threads, and this
    kernel compiles in a fraction of the parallel one's time. (Both spell out their
    arguments: forwarding them as *args compiles about a second slower.)"""
    for b in range(pose.shape[0]):
        _arena_season(b, steps, pose, status, score, distance, clock, tables, code_mask,
                      speeds, seeds, params, radius, wheel_base, dt, angles, beam, sensor_range,
                      noise_sd, false_rate, segments, discs, seg_start, seg_ids, disc_start,
                      disc_ids, cell, nx, ny, back_steps, rec_slot, rec_every, rec_pose,
                      rec_command, rec_code, rec_touch)


@numba.njit(cache=True)
def sense_all(pose, code_mask, seeds, clock, radius, angles, beam, sensor_range, noise_sd,
              false_rate, segments, discs, seg_start, seg_ids, disc_start, disc_ids,
              cell, nx, ny):
    """The code every robot's sensor module reads now, shape (arena, robot)."""
    codes = np.zeros(code_mask.shape, dtype=np.int64)
    for b in range(pose.shape[0]):
        for r in range(pose.shape[1]):
            codes[b, r] = sensor_code(pose[b], r, radius, angles, beam, sensor_range, noise_sd,
                                      false_rate, segments, discs, seg_start, seg_ids,
                                      disc_start, disc_ids, cell, nx, ny, seeds[b],
                                      clock[b]) & code_mask[b, r]
    return codes
