"""A brute-force reference of the working season, for testing the world's kernels.

Everything the fast world finds through grids, the clearance field and the robot grid,
this finds by looking at everything: every ray against every wall, obstacle and other
robot; every pair of robots and every edge in every contact pass, all four passes; every
robot's whole command table compiled before the season. It is written plainly, once,
so that it can be read against the chapter, and it is slow.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.commands import HELD_STEPS, Command
from embevo.fitness import RESCUE, account_step
from embevo.genome import PER_FULL_SPEED
from embevo.world.contacts import sector_of
from embevo.world.geometry import closest_on_segment, ray_disc, ray_segment
from embevo.world.motion import integrate, wheel_speeds
from embevo.world.noise import normal, uniform
from embevo.world.rescue import BACK_OFF_SECONDS, rescue_plan
from embevo.world.season import (
    CODE,
    COLLISIONS,
    DRIVE_DIR,
    DRIVE_LEFT,
    HOLD_COMMAND,
    HOLD_LEFT,
    SECTOR,
    TOUCHING,
    TURN_DIR,
    TURN_LEFT,
)

HOLD = HELD_STEPS[Command.TRS2]
TRS2, TLS2, FF, TRL, TLL = (int(c) for c in (Command.TRS2, Command.TLS2, Command.FF,
                                             Command.TRL, Command.TLL))


@numba.njit(cache=True)
def reference_code(pose, r, radius, offsets, rays, sensor_range, noise_sd, false_rate,
                   segments, discs, seed, clock):
    """Robot r's sensor code, every ray cast at everything."""
    x, y, heading = pose[r, 0], pose[r, 1], pose[r, 2]
    c, s = math.cos(heading), math.sin(heading)
    code = 0
    sensors = offsets.shape[1] // rays
    for k in range(sensors):
        nearest = math.inf
        for m in range(rays):
            ox, oy = offsets[0, m * sensors + k], offsets[1, m * sensors + k]
            dx, dy = c * ox - s * oy, s * ox + c * oy
            for i in range(segments.shape[0]):
                nearest = min(nearest, ray_segment(x, y, dx, dy, segments[i, 0],
                                                   segments[i, 1], segments[i, 2],
                                                   segments[i, 3]))
            for i in range(discs.shape[0]):
                nearest = min(nearest, ray_disc(x, y, dx, dy, discs[i, 0], discs[i, 1],
                                                discs[i, 2]))
            for q in range(pose.shape[0]):
                if q != r:
                    nearest = min(nearest, ray_disc(x, y, dx, dy, pose[q, 0], pose[q, 1],
                                                    radius))
        distance = max(0.0, nearest - radius)
        if noise_sd > 0.0:
            distance += noise_sd * normal(seed, clock, r, k)
        if false_rate > 0.0 and uniform(seed, clock, r, 32 + k) < false_rate:
            distance = sensor_range * uniform(seed, clock, r, 48 + k)
        if distance < sensor_range:
            code |= 1 << (2 * k)
            if distance < 0.5 * sensor_range:
                code |= 1 << (2 * k + 1)
    return code


@numba.njit(cache=True)
def _push_out(pose, r, px, py, reach, touching, depth, contact_angle):
    dx, dy = pose[r, 0] - px, pose[r, 1] - py
    dist = math.hypot(dx, dy)
    overlap = reach - dist
    if overlap > -1e-6:
        if dist > 0:
            pose[r, 0] += dx / dist * max(overlap, 0.0)
            pose[r, 1] += dy / dist * max(overlap, 0.0)
        touching[r] = True
        if overlap >= depth[r]:
            depth[r] = overlap
            contact_angle[r] = math.atan2(-dy, -dx)


@numba.njit(cache=True)
def reference_contacts(pose, radius, segments, discs, touching, contact_angle):
    """Four passes of every pair, then every robot against every edge."""
    robots = pose.shape[0]
    depth = np.full(robots, -math.inf)
    touching[:] = False
    for _ in range(4):
        for r in range(robots):
            for q in range(r + 1, robots):
                dx, dy = pose[q, 0] - pose[r, 0], pose[q, 1] - pose[r, 1]
                dist = math.hypot(dx, dy)
                overlap = 2 * radius - dist
                if overlap > -1e-6:
                    ux, uy = (dx / dist, dy / dist) if dist > 0 else (1.0, 0.0)
                    push = 0.5 * max(overlap, 0.0)
                    pose[r, 0] -= ux * push
                    pose[r, 1] -= uy * push
                    pose[q, 0] += ux * push
                    pose[q, 1] += uy * push
                    touching[r] = True
                    touching[q] = True
                    if overlap >= depth[r]:
                        depth[r] = overlap
                        contact_angle[r] = math.atan2(uy, ux)
                    if overlap >= depth[q]:
                        depth[q] = overlap
                        contact_angle[q] = math.atan2(-uy, -ux)
        for r in range(robots):
            for s in range(segments.shape[0]):
                px, py = closest_on_segment(pose[r, 0], pose[r, 1], segments[s, 0],
                                            segments[s, 1], segments[s, 2], segments[s, 3])
                _push_out(pose, r, px, py, radius, touching, depth, contact_angle)
            for d in range(discs.shape[0]):
                _push_out(pose, r, discs[d, 0], discs[d, 1], radius + discs[d, 2], touching,
                          depth, contact_angle)


@numba.njit(cache=True)
def reference_season(steps, pose, status, score, distance, clock, tables, code_mask, speeds,
                     seeds, params, radius, wheel_base, dt, offsets, rays, sensor_range,
                     noise_sd, false_rate, segments, discs, back_steps):
    """`steps` control periods of every arena (shapes as `BatchWorld`), state in place."""
    robots = pose.shape[1]
    for b in range(pose.shape[0]):
        arena_pose = pose[b]
        left, right = np.zeros(robots), np.zeros(robots)
        command = np.zeros(robots, dtype=np.int64)
        rescuing = np.zeros(robots, dtype=np.bool_)
        driving = np.zeros(robots, dtype=np.bool_)
        touching = np.zeros(robots, dtype=np.bool_)
        contact_angle = np.zeros(robots)
        before = np.zeros((robots, 2))
        for _ in range(steps):
            for r in range(robots):
                st = status[b, r]
                rescuing[r] = st[DRIVE_LEFT] > 0 or st[TURN_LEFT] > 0
                driving[r] = st[DRIVE_LEFT] > 0
                if rescuing[r]:
                    command[r] = RESCUE
                    v = speeds[b, r, 2]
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
                    code = reference_code(arena_pose, r, radius, offsets, rays, sensor_range,
                                          noise_sd, false_rate, segments, discs, seeds[b],
                                          clock[b]) & code_mask[b, r]
                    st[CODE] = code
                    command[r] = tables[b, r, code]
                    if command[r] == TRS2 or command[r] == TLS2:
                        st[HOLD_COMMAND] = command[r]
                        st[HOLD_LEFT] = HOLD - 1
                left[r], right[r] = wheel_speeds(command[r], speeds[b, r, 0], speeds[b, r, 1])
            for r in range(robots):
                before[r, 0], before[r, 1] = arena_pose[r, 0], arena_pose[r, 1]
                arena_pose[r, 0], arena_pose[r, 1], arena_pose[r, 2] = integrate(
                    arena_pose[r, 0], arena_pose[r, 1], arena_pose[r, 2], left[r], right[r],
                    wheel_base, dt)
            reference_contacts(arena_pose, radius, segments, discs, touching, contact_angle)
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
                        bearing, speeds[b, r, 2], wheel_base, dt, back_steps, driving[r])
                c = command[r]
                moving = (c == FF or c == TRL or c == TLL) and speeds[b, r, 0] > 0.0
                account_step(params, score[b, r], c, moving, collided, st[CODE],
                             speeds[b, r, 0] * PER_FULL_SPEED)
            clock[b] += 1


def reference_step(world, tables: np.ndarray, steps: int, score: np.ndarray,
                   distance: np.ndarray) -> None:
    """Advance a `BatchWorld`'s bodies as `world.step` does, by the reference, with every
    robot's whole command table given."""
    sensors, body = world.sensors, world.body
    from embevo.world.sensors import ray_offsets

    reference_season(steps, world.pose, world.status, score, distance, world.clock,
                     np.ascontiguousarray(tables, dtype=np.uint8), world.code_mask,
                     world.speeds(), world.seeds, world.rules.params(world.step_seconds),
                     body.radius, body.wheel_base, world.step_seconds,
                     ray_offsets(sensors.angles, sensors.beam), sensors.beam.shape[0],
                     sensors.range, sensors.noise_sd, sensors.false_rate,
                     world.arena.segments, world.arena.discs,
                     int(round(BACK_OFF_SECONDS / world.step_seconds)))
