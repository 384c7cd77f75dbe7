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

from embevo.world.clearance import clearance_at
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
from embevo.world.noise import NORMAL_BOUND, keyed_normal, keyed_normal_bound, keyed_uniform

REACH_MARGIN = 1e-9
"""Added to the reach so that rounding in a ray cast never drops an echo (m)."""
THRESHOLD_MARGIN = 1.0 - 1e-6
"""A noise draw is skipped only when its bound is this much inside the gap to the
nearest threshold, so that no rounding of the sum could cross it."""


def sensing_reach(radius: float, sensor_range: float, noise_sd: float) -> float:
    """How far from a robot's centre an echo can still be read (m)."""
    return radius + sensor_range + NORMAL_BOUND * noise_sd + REACH_MARGIN


def ray_offsets(angles: np.ndarray, beam: np.ndarray) -> np.ndarray:
    """The unit direction of every ray in the robot's frame, (sensors * rays, 2): ray m
    of sensor k at angle angles[k] + beam[m] from the heading."""
    total = (np.asarray(angles)[:, None] + np.asarray(beam)[None, :]).ravel()
    return np.ascontiguousarray(np.stack([np.cos(total), np.sin(total)], axis=1))


@kernel_part(_nrt=False)
def _aim(c: float, s: float, offsets: np.ndarray, dirs_x: np.ndarray, dirs_y: np.ndarray,
         free: np.ndarray) -> None:
    """Point every ray of every beam, its offset (`ray_offsets`) turned by the heading
    (c, s: the heading's cosine and sine), and clear its free distance."""
    for k in range(offsets.shape[0]):
        dirs_x[k] = c * offsets[k, 0] - s * offsets[k, 1]
        dirs_y[k] = s * offsets[k, 0] + c * offsets[k, 1]
        free[k] = math.inf


@numba.njit(cache=True, error_model="numpy", inline="always")
def _echo_disc(x: float, y: float, cx: float, cy: float, cr: float, reach: float,
               aimed: bool, c: float, s: float, offsets: np.ndarray, dirs_x: np.ndarray,
               dirs_y: np.ndarray, free: np.ndarray) -> bool:
    """Shorten every ray's free distance to a disc (a cylinder or another robot) within
    reach of (x, y), aiming the rays first if they are not yet; whether they are aimed."""
    if farther_than(x - cx, y - cy, reach + cr):
        return aimed
    if not aimed:
        _aim(c, s, offsets, dirs_x, dirs_y, free)
    for k in range(free.shape[0]):
        free[k] = min(free[k], ray_disc(x, y, dirs_x[k], dirs_y[k], cx, cy, cr))
    return True


@numba.njit(cache=True, error_model="numpy", inline="always")
def sensor_code(pose: np.ndarray, r: int, radius: float, geometry: Geometry, senses: Senses,
                scratch: Scratch, key: np.uint64, cos_h: float, sin_h: float) -> int:
    """The 16-line code robot r's sensor module reads (robots filed in the robot grid):
    bit 2k = sensor k within range, bit 2k+1 = within half the range. Each sensor sees
    the nearest echo over the rays of its beam; other robots reflect IR like obstacles.
    `key` is the step's noise key (`noise.step_key`); cos_h, sin_h the cosine and sine
    of the robot's heading."""
    x, y = pose[r, 0], pose[r, 1]
    reach, offsets = senses.reach, senses.offsets
    reach2 = reach * reach * (1.0 + SQUARED_SLACK)
    free, dirs_x, dirs_y, near = scratch.free, scratch.dirs_x, scratch.dirs_y, scratch.near
    rays = free.shape[0]
    aimed = np.bool_(False)  # a bool, not the literal False: one compile of _module_code
    if clearance_at(x, y, geometry) <= reach:
        segments, seg_start, seg_ids = geometry.segments, geometry.seg_start, geometry.seg_ids
        discs, disc_start, disc_ids = geometry.discs, geometry.disc_start, geometry.disc_ids
        c = cell_of(x, y, geometry.cell, geometry.nx, geometry.ny)
        for n in range(seg_start[c], seg_start[c + 1]):
            s = seg_ids[n]
            ax, ay, bx, by = segments[s, 0], segments[s, 1], segments[s, 2], segments[s, 3]
            if segment_distance2(x, y, ax, ay, bx, by) > reach2:
                continue
            if not aimed:
                _aim(cos_h, sin_h, offsets, dirs_x, dirs_y, free)
                aimed = True
            for k in range(rays):
                free[k] = min(free[k], ray_segment(x, y, dirs_x[k], dirs_y[k], ax, ay, bx, by))
        for n in range(disc_start[c], disc_start[c + 1]):
            d = disc_ids[n]
            aimed = _echo_disc(x, y, discs[d, 0], discs[d, 1], discs[d, 2], reach, aimed,
                               cos_h, sin_h, offsets, dirs_x, dirs_y, free)
    for i in range(neighbours(r, False, geometry, scratch)):
        q = near[i]
        aimed = _echo_disc(x, y, pose[q, 0], pose[q, 1], radius, reach, aimed,
                           cos_h, sin_h, offsets, dirs_x, dirs_y, free)
    return _module_code(r, radius, senses.angles.shape[0], senses.range, senses.noise_sd,
                        senses.false_rate, free, aimed, key)


@kernel_part(_nrt=False)
def _module_code(r: int, radius: float, sensors: int, sensor_range: float, noise_sd: float,
                 false_rate: float, free: np.ndarray, aimed: bool, key: np.uint64) -> int:
    """The sensor module: each sensor's nearest echo over its rays (`free`, sensor by
    sensor), with noise and false readings, to two lines. A false reading replaces the
    sensor's distance, so its noise is not drawn; nor is the noise of an echo too far for
    any draw to bring it into range, nor a draw too small (by its bound) to move the
    reading across either threshold: the lines are what the full draw would give."""
    rays = free.shape[0] // sensors
    audible = sensor_range + NORMAL_BOUND * noise_sd
    code = 0
    for k in range(sensors):
        if false_rate > 0.0 and keyed_uniform(key, r, 32 + k) < false_rate:
            distance = sensor_range * keyed_uniform(key, r, 48 + k)
        elif aimed:
            nearest = free[k * rays]
            for m in range(1, rays):
                nearest = min(nearest, free[k * rays + m])
            distance = max(0.0, nearest - radius)
            if noise_sd > 0.0 and distance < audible:
                gap = min(abs(distance - sensor_range), abs(distance - 0.5 * sensor_range))
                if noise_sd * keyed_normal_bound(key, r, k) >= gap * THRESHOLD_MARGIN:
                    distance += noise_sd * keyed_normal(key, r, k)
        else:
            continue
        if distance < sensor_range:
            code |= 1 << (2 * k)
            if distance < 0.5 * sensor_range:
                code |= 1 << (2 * k + 1)
    return code
