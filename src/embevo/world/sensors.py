"""The infrared sensors and the sensor module: rays to 2-bit codes on 16 lines."""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.world.contacts import cell_of
from embevo.world.geometry import ray_disc, ray_segment, segment_distance
from embevo.world.noise import normal, uniform


@numba.njit(cache=True)
def sensor_code(arena_pose: np.ndarray, r: int, radius: float, angles: np.ndarray,
                beam: np.ndarray,
                sensor_range: float, noise_sd: float, false_rate: float,
                segments: np.ndarray, discs: np.ndarray, seg_start: np.ndarray,
                seg_ids: np.ndarray, disc_start: np.ndarray, disc_ids: np.ndarray,
                cell: float, nx: int, ny: int,
                seed: np.uint64, clock: np.int64) -> int:
    """The 16-line code robot r's sensor module reads: bit 2k = sensor k within range,
    bit 2k+1 = within half the range. Each sensor sees the nearest echo over the rays of
    its beam (offsets `beam`, rad). Other robots reflect IR like obstacles."""
    x, y, heading = arena_pose[r, 0], arena_pose[r, 1], arena_pose[r, 2]
    reach = radius + sensor_range
    c = cell_of(x, y, cell, nx, ny)
    sensors, rays = angles.shape[0], beam.shape[0]
    free = np.full(sensors * rays, math.inf)
    dirs_x = np.empty(sensors * rays)
    dirs_y = np.empty(sensors * rays)
    for k in range(sensors):
        for m in range(rays):
            dirs_x[k * rays + m] = math.cos(heading + angles[k] + beam[m])
            dirs_y[k * rays + m] = math.sin(heading + angles[k] + beam[m])
    for n in range(seg_start[c], seg_start[c + 1]):
        s = seg_ids[n]
        ax, ay, bx, by = segments[s, 0], segments[s, 1], segments[s, 2], segments[s, 3]
        if segment_distance(x, y, ax, ay, bx, by) > reach:
            continue
        for k in range(free.shape[0]):
            free[k] = min(free[k], ray_segment(x, y, dirs_x[k], dirs_y[k], ax, ay, bx, by))
    for n in range(disc_start[c], disc_start[c + 1]):
        d = disc_ids[n]
        if math.hypot(x - discs[d, 0], y - discs[d, 1]) - discs[d, 2] > reach:
            continue
        for k in range(free.shape[0]):
            free[k] = min(free[k], ray_disc(x, y, dirs_x[k], dirs_y[k],
                                            discs[d, 0], discs[d, 1], discs[d, 2]))
    for q in range(arena_pose.shape[0]):
        if q == r:
            continue
        qx, qy = arena_pose[q, 0], arena_pose[q, 1]
        if math.hypot(x - qx, y - qy) - radius > reach:
            continue
        for k in range(free.shape[0]):
            free[k] = min(free[k], ray_disc(x, y, dirs_x[k], dirs_y[k], qx, qy, radius))
    code = 0
    for k in range(sensors):
        nearest = free[k * rays]
        for m in range(1, rays):
            nearest = min(nearest, free[k * rays + m])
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
