"""The infrared sensors and the sensor module: rays to 2-bit codes on 16 lines.

What a sensor reads is fixed by every ray against every wall, obstacle and other robot;
the acceleration structures only decide what need not be looked at. Nothing farther
than `senses.reach` from a robot's centre can be read, noise included, so: the clearance
field skips the arena when nothing static is that near, the obstacle grid lists the few
edges that may be, the robot grid the robots, and rays are aimed only when something is
in reach. The codes are those of casting every ray at everything.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.world.clearance import arena_may_be_near
from embevo.world.geometry import (
    SQUARED_SLACK,
    cell_of,
    farther_than,
    ray_disc,
    ray_segment,
    segment_distance2,
)
from embevo.world.kernel_data import Geometry, Scratch, Senses, kernel_part
from embevo.world.neighbours import neighbours
from embevo.world.noise import (
    NORMAL_BOUND,
    keyed_normal,
    keyed_normal_bound,
    keyed_normal_may_reach,
    keyed_uniform,
)

REACH_MARGIN = 1e-9
"""Added to the reach so that rounding in a ray cast never drops an echo (m)."""
THRESHOLD_MARGIN = 1.0 - 1e-6
"""A noise draw is skipped only when its bound is this much inside the gap to the
nearest threshold, so that no rounding of the sum could cross it."""


def sensing_reach(radius: float, sensor_range: float, noise_sd: float) -> float:
    """How far from a robot's centre an echo can still be read (m)."""
    return radius + sensor_range + NORMAL_BOUND * noise_sd + REACH_MARGIN


def ray_offsets(angles: np.ndarray, beam: np.ndarray) -> np.ndarray:
    """The unit direction of every ray in the robot's frame, (2, rays * sensors): its x
    components, then its y components, ray by ray: column m * sensors + k is ray m of
    sensor k, at angle angles[k] + beam[m] from the heading (so that rays are aimed, and
    each beam reduced to its nearest echo, with vector code)."""
    total = (np.asarray(beam)[:, None] + np.asarray(angles)[None, :]).ravel()
    return np.ascontiguousarray(np.stack([np.cos(total), np.sin(total)]))


@numba.njit(cache=True, error_model="numpy", inline="always")
def _aim(c: float, s: float, offsets: np.ndarray, dirs_x: np.ndarray, dirs_y: np.ndarray,
         free: np.ndarray) -> None:
    """Point every ray of every beam, its offset (`ray_offsets`) turned by the heading
    (c, s: the heading's cosine and sine), and clear its free distance."""
    for k in range(free.shape[0]):
        dirs_x[k] = c * offsets[0, k] - s * offsets[1, k]
        dirs_y[k] = s * offsets[0, k] + c * offsets[1, k]
        free[k] = math.inf


@numba.njit(cache=True, error_model="numpy", inline="always")
def _echo_disc(x: float, y: float, cx: float, cy: float, cr: float, reach: float,
               dirs_x: np.ndarray, dirs_y: np.ndarray, free: np.ndarray) -> None:
    """Shorten every ray's free distance to a disc (a cylinder or another robot) within
    reach of (x, y)."""
    if farther_than(x - cx, y - cy, reach + cr):
        return
    for k in range(free.shape[0]):
        echo = ray_disc(x, y, dirs_x[k], dirs_y[k], cx, cy, cr)
        free[k] = echo if echo < free[k] else free[k]


@numba.njit(cache=True, error_model="numpy", inline="always")
def sensor_code(pose: np.ndarray, r: int, radius: float, geometry: Geometry, senses: Senses,
                scratch: Scratch, key: np.uint64, cos_h: float, sin_h: float) -> int:
    """The 16-line code robot r's sensor module reads (robots filed in the robot grid):
    bit 2k = sensor k within range, bit 2k+1 = within half the range. Each sensor sees
    the nearest echo over the rays of its beam; other robots reflect IR like obstacles.
    `key` is the step's noise key (`noise.step_key`); cos_h, sin_h the cosine and sine
    of the robot's heading. Rays are aimed only when a wall, an obstacle or a robot may
    be in reach: otherwise every ray is free, and the module is told so."""
    x, y = pose[r, 0], pose[r, 1]
    reach = senses.reach
    free, dirs_x, dirs_y, near = scratch.free, scratch.dirs_x, scratch.dirs_y, scratch.near
    arena_near = arena_may_be_near(x, y, reach, r, geometry, scratch)
    robots_near = neighbours(r, False, geometry, scratch)
    aimed = arena_near or robots_near > 0
    if aimed:
        _aim(cos_h, sin_h, senses.offsets, dirs_x, dirs_y, free)
    if arena_near:
        reach2 = reach * reach * (1.0 + SQUARED_SLACK)
        edges, edges_at = geometry.edges, geometry.edges_at
        c = cell_of(x, y, geometry.cell, geometry.nx, geometry.ny)
        for n in range(edges_at[c, 0], edges_at[c, 1]):
            ax, ay, bx, by = edges[n, 0], edges[n, 1], edges[n, 2], edges[n, 3]
            if segment_distance2(x, y, ax, ay, bx, by) > reach2:
                continue
            for k in range(free.shape[0]):
                echo = ray_segment(x, y, dirs_x[k], dirs_y[k], ax, ay, bx, by)
                free[k] = echo if echo < free[k] else free[k]
        for n in range(edges_at[c, 1], edges_at[c + 1, 0]):
            _echo_disc(x, y, edges[n, 0], edges[n, 1], edges[n, 2], reach, dirs_x, dirs_y, free)
    for i in range(robots_near):
        q = near[i]
        _echo_disc(x, y, pose[q, 0], pose[q, 1], radius, reach, dirs_x, dirs_y, free)
    return _module_code(r, radius, senses.angles.shape[0], senses.range, senses.noise_sd,
                        senses.false_rate, free, aimed, key)


@kernel_part()
def _echo_distance(nearest: float, radius: float) -> float:
    """How far a sensor's nearest echo is from the body (0 for one inside it)."""
    distance = nearest - radius
    return distance if distance > 0.0 else 0.0


@kernel_part()
def _gap(distance: float, sensor_range: float) -> float:
    """How far a reading is from the nearer of the module's two thresholds (the range and
    half of it)."""
    to_range, to_half = abs(distance - sensor_range), abs(distance - 0.5 * sensor_range)
    return to_half if to_half < to_range else to_range


@kernel_part(_nrt=False)
def _module_code(r: int, radius: float, sensors: int, sensor_range: float, noise_sd: float,
                 false_rate: float, free: np.ndarray, aimed: bool, key: np.uint64) -> int:
    """The sensor module: each sensor's nearest echo over its rays (`free`, ray by ray as
    `ray_offsets` orders them, reduced in place to one per sensor; nothing is in reach
    unless `aimed`), with noise and false readings, to two lines per sensor.

    All sensors are read at once without a branch, so the loop compiles to vector code:
    a sensor's lines are those of its echo as it is, unless its reading is false or its
    noise may move it across a threshold (`noise.keyed_normal_may_reach`); those few are
    read again one by one (`_sensor_lines`). The lines are what drawing every sensor's
    noise would give."""
    for m in range(1, free.shape[0] // sensors):
        for k in range(sensors):
            echo = free[m * sensors + k]
            free[k] = echo if echo < free[k] else free[k]
    audible = sensor_range + NORMAL_BOUND * noise_sd
    drawn = noise_sd > 0.0
    falsified = false_rate > 0.0
    code = 0
    again = 0
    for k in range(sensors):
        distance = _echo_distance(free[k], radius)
        gap = _gap(distance, sensor_range)
        false = falsified & (keyed_uniform(key, r, 32 + k) < false_rate)
        crossing = aimed & drawn & (distance < audible) & keyed_normal_may_reach(
            key, r, k, noise_sd, gap * THRESHOLD_MARGIN)
        plain = aimed & ~false & ~crossing
        code |= (np.int64(plain & (distance < sensor_range)) << (2 * k)) | (
            np.int64(plain & (distance < 0.5 * sensor_range)) << (2 * k + 1))
        again |= np.int64(false | crossing) << k
    if again:
        for k in range(sensors):
            if (again >> k) & 1:
                code |= _sensor_lines(k, r, radius, sensor_range, noise_sd, false_rate,
                                      free[k], aimed, key)
    return code


@kernel_part(_nrt=False)
def _sensor_lines(k: int, r: int, radius: float, sensor_range: float, noise_sd: float,
                  false_rate: float, nearest: float, aimed: bool, key: np.uint64) -> int:
    """Sensor k's two lines, as bits of the module's code, from its nearest echo. A false
    reading replaces the sensor's distance, so its noise is not drawn; nor is the noise of
    an echo too far for any draw to bring it into range, nor a draw too small (by its
    bound, `noise.keyed_normal_bound`) to move the reading across either threshold."""
    if false_rate > 0.0 and keyed_uniform(key, r, 32 + k) < false_rate:
        distance = sensor_range * keyed_uniform(key, r, 48 + k)
    elif aimed:
        distance = _echo_distance(nearest, radius)
        audible = sensor_range + NORMAL_BOUND * noise_sd
        if noise_sd > 0.0 and distance < audible:
            gap = _gap(distance, sensor_range)
            if noise_sd * keyed_normal_bound(key, r, k) >= gap * THRESHOLD_MARGIN:
                distance += noise_sd * keyed_normal(key, r, k)
    else:
        return 0
    lines = 0
    if distance < sensor_range:
        lines |= 1 << (2 * k)
        if distance < 0.5 * sensor_range:
            lines |= 1 << (2 * k + 1)
    return lines
