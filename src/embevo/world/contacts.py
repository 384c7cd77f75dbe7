"""Contacts: keeping bodies apart, and locating a collision in one of 12 bumper sectors."""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.world.geometry import closest_on_segment

SECTORS = 12
SECTOR_WIDTH = 2 * math.pi / SECTORS


@numba.njit(cache=True, inline="always")
def sector_of(bearing: float) -> int:
    """The bumper sector (0 centred on the heading, counter-clockwise) of a bearing in rad."""
    return int(math.floor(bearing / SECTOR_WIDTH + 0.5)) % SECTORS


@numba.njit(cache=True, inline="always")
def cell_of(x: float, y: float, cell: float, nx: int, ny: int) -> int:
    ix = min(nx - 1, max(0, int(x / cell)))
    iy = min(ny - 1, max(0, int(y / cell)))
    return ix * ny + iy


@numba.njit(cache=True, inline="always")
def _push_out(pose, r, px, py, reach, tolerance, touching, depth, contact_angle) -> None:
    """Keep robot r's centre at least `reach` from point p, noting the contact."""
    dx, dy = pose[r, 0] - px, pose[r, 1] - py
    dist = math.hypot(dx, dy)
    overlap = reach - dist
    if overlap > -tolerance:
        if dist > 0:
            pose[r, 0] += dx / dist * max(overlap, 0.0)
            pose[r, 1] += dy / dist * max(overlap, 0.0)
        touching[r] = True
        if overlap >= depth[r]:
            depth[r] = overlap
            contact_angle[r] = math.atan2(-dy, -dx)


@numba.njit(cache=True)
def resolve_contacts(pose: np.ndarray, radius: float, segments: np.ndarray, discs: np.ndarray,
                     seg_start: np.ndarray, seg_ids: np.ndarray, disc_start: np.ndarray,
                     disc_ids: np.ndarray, cell: float, nx: int, ny: int,
                     touching: np.ndarray, contact_angle: np.ndarray) -> None:
    """Push every robot of one arena out of walls, obstacles and each other, in place.

    `touching[r]` becomes True when robot r touches anything, and `contact_angle[r]` the
    world direction from its centre to the deepest contact.
    """
    robots = pose.shape[0]
    depth = np.zeros(robots)
    for r in range(robots):
        touching[r] = False
    tolerance = 1e-6
    for _ in range(4):
        for r in range(robots):
            for q in range(r + 1, robots):
                dx, dy = pose[q, 0] - pose[r, 0], pose[q, 1] - pose[r, 1]
                dist = math.hypot(dx, dy)
                overlap = 2 * radius - dist
                if overlap > -tolerance:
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
            c = cell_of(pose[r, 0], pose[r, 1], cell, nx, ny)
            for n in range(seg_start[c], seg_start[c + 1]):
                s = seg_ids[n]
                px, py = closest_on_segment(pose[r, 0], pose[r, 1], segments[s, 0],
                                            segments[s, 1], segments[s, 2], segments[s, 3])
                _push_out(pose, r, px, py, radius, tolerance, touching, depth, contact_angle)
            for n in range(disc_start[c], disc_start[c + 1]):
                d = disc_ids[n]
                _push_out(pose, r, discs[d, 0], discs[d, 1], radius + discs[d, 2], tolerance,
                          touching, depth, contact_angle)
