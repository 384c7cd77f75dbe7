"""Contacts: keeping bodies apart, and locating a collision in one of 12 bumper sectors."""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.world.clearance import arena_may_be_near
from embevo.world.geometry import cell_of, closest_on_segment, farther_than
from embevo.world.kernel_data import Geometry, Scratch, kernel_part
from embevo.world.neighbours import clear_robots, file_robots, neighbours

SECTORS = 12
SECTOR_WIDTH = 2 * math.pi / SECTORS


@kernel_part()
def sector_of(bearing: float) -> int:
    """The bumper sector (0 centred on the heading, counter-clockwise) of a bearing in rad."""
    return math.floor(bearing / SECTOR_WIDTH + 0.5) % SECTORS


@numba.njit(cache=True, error_model="numpy", inline="always")
def _push_out(pose, r, px, py, reach, tolerance, touching, depth, contact_angle) -> bool:
    """Keep robot r's centre at least `reach` from point p, noting the contact; whether
    its centre moved."""
    dx, dy = pose[r, 0] - px, pose[r, 1] - py
    if farther_than(dx, dy, reach + tolerance):
        return False
    dist = math.hypot(dx, dy)
    overlap = reach - dist
    moved = False
    if overlap > -tolerance:
        if dist > 0:
            push = 0.0 if overlap < 0.0 else overlap
            x, y = pose[r, 0] + dx / dist * push, pose[r, 1] + dy / dist * push
            moved = x != pose[r, 0] or y != pose[r, 1]
            pose[r, 0], pose[r, 1] = x, y
        touching[r] = True
        if overlap >= depth[r]:
            depth[r] = overlap
            contact_angle[r] = math.atan2(-dy, -dx)
    return moved


TOLERANCE = 1e-6
"""Bodies this close (m) count as touching."""
PASSES = 4
"""Most passes of pushing bodies apart in one step."""


@kernel_part(_nrt=False)
def resolve_contacts(pose: np.ndarray, radius: float, geometry: Geometry,
                     scratch: Scratch) -> None:
    """Push every robot of one arena out of walls, obstacles and each other, in place.

    `scratch.touching[r]` becomes True when robot r touches anything, and
    `scratch.contact_angle[r]` the world direction from its centre to the deepest
    contact. Each pass pushes pairs in the order of all pairs (r, q > r), then each
    robot out of the arena. A pass that moves no robot leaves the next ones nothing to
    do, so passes stop there: the next would find the same contacts and note them again
    as they are. (A pair that overlaps by less than a push can move, a rounding's worth,
    overlaps in every pass without moving: passes that stopped only once nothing
    overlapped would run to the limit, and among thousands of robots there is nearly
    always such a pair.) A contact within the tolerance but without overlap still gives
    its direction (depth starts below any overlap).
    """
    robots = pose.shape[0]
    depth, touching, contact_angle, near = scratch.depth, scratch.touching, \
        scratch.contact_angle, scratch.near
    for r in range(robots):
        touching[r] = False
        depth[r] = -math.inf
    segments, seg_start, seg_ids = geometry.segments, geometry.seg_start, geometry.seg_ids
    discs, disc_start, disc_ids = geometry.discs, geometry.disc_start, geometry.disc_ids
    cell, nx, ny = geometry.cell, geometry.nx, geometry.ny
    for _ in range(PASSES):
        moved = False
        file_robots(pose, geometry, scratch)
        for r in range(robots):
            for i in range(neighbours(r, True, geometry, scratch)):
                q = near[i]
                dx, dy = pose[q, 0] - pose[r, 0], pose[q, 1] - pose[r, 1]
                if farther_than(dx, dy, 2 * radius + TOLERANCE):
                    continue
                dist = math.hypot(dx, dy)
                overlap = 2 * radius - dist
                if overlap > -TOLERANCE:
                    ux, uy = (dx / dist, dy / dist) if dist > 0 else (1.0, 0.0)
                    push = 0.5 * (0.0 if overlap < 0.0 else overlap)
                    rx, ry = pose[r, 0] - ux * push, pose[r, 1] - uy * push
                    qx, qy = pose[q, 0] + ux * push, pose[q, 1] + uy * push
                    moved = moved or (rx != pose[r, 0] or ry != pose[r, 1]
                                        or qx != pose[q, 0] or qy != pose[q, 1])
                    pose[r, 0], pose[r, 1], pose[q, 0], pose[q, 1] = rx, ry, qx, qy
                    touching[r] = True
                    touching[q] = True
                    if overlap >= depth[r]:
                        depth[r] = overlap
                        contact_angle[r] = math.atan2(uy, ux)
                    if overlap >= depth[q]:
                        depth[q] = overlap
                        contact_angle[q] = math.atan2(-uy, -ux)
        clear_robots(robots, scratch)
        for r in range(robots):
            if not arena_may_be_near(pose[r, 0], pose[r, 1], radius + TOLERANCE, r, geometry,
                                     scratch):
                continue
            c = cell_of(pose[r, 0], pose[r, 1], cell, nx, ny)
            for n in range(seg_start[c], seg_start[c + 1]):
                s = seg_ids[n]
                px, py = closest_on_segment(pose[r, 0], pose[r, 1], segments[s, 0],
                                            segments[s, 1], segments[s, 2], segments[s, 3])
                if _push_out(pose, r, px, py, radius, TOLERANCE, touching, depth,
                             contact_angle):
                    moved = True
            for n in range(disc_start[c], disc_start[c + 1]):
                d = disc_ids[n]
                if _push_out(pose, r, discs[d, 0], discs[d, 1], radius + discs[d, 2],
                             TOLERANCE, touching, depth, contact_angle):
                    moved = True
        if not moved:
            break
