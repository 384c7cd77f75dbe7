"""Contacts: keeping bodies apart, and locating a collision in one of 12 bumper sectors."""

from __future__ import annotations

import math

import numba
import numpy as np

from embevo.world.clearance import arena_may_be_near
from embevo.world.geometry import cell_of, closest_on_segment, farther_than
from embevo.world.kernel_data import Geometry, Scratch, kernel_part
from embevo.world.lanes import SHARES_SEARCH, candidate_words, contact_words, lane_robots, meet
from embevo.world.neighbours import clear_robots, file_robots, neighbours
from embevo.world.prefetch import AHEAD, prefetch_neighbours

SECTORS = 12
SECTOR_WIDTH = 2 * math.pi / SECTORS


@kernel_part()
def sector_of(bearing: float) -> int:
    """The bumper sector (0 centred on the heading, counter-clockwise) of a bearing in rad."""
    return math.floor(bearing / SECTOR_WIDTH + 0.5) % SECTORS


@numba.njit(cache=True, error_model="numpy", inline="always")
def _push_out(pose, r, px, py, reach, tolerance, touching, depth, contact_angle,
              shift) -> bool:
    """Keep robot r's centre at least `reach` from point p, noting the contact; whether
    its centre moved (and by how much at most, added to `shift[r]`)."""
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
            shift[r] += abs(x - pose[r, 0]) + abs(y - pose[r, 1])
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
MARGIN = 0.01
"""Pairs this much (m) farther apart than touching in a step's first pass are kept as the
candidates of its later passes (`resolve_contacts`)."""
SHIFT_LIMIT = 0.5 * MARGIN - 1e-9
"""The candidates stand while no robot has been pushed farther than this in the step
(half the margin, less far more than any rounding of the pushes' lengths)."""


@kernel_part(_nrt=False)
def _push_pair(pose, r, q, radius, touching, depth, contact_angle,
               shift) -> tuple[bool, bool]:
    """Push robots r and q apart if they overlap, noting the contact: (whether they are
    within MARGIN of touching, so a candidate for the step's later passes; whether either
    moved, each by how much at most added to its `shift`)."""
    dx, dy = pose[q, 0] - pose[r, 0], pose[q, 1] - pose[r, 1]
    if farther_than(dx, dy, 2 * radius + TOLERANCE):
        return not farther_than(dx, dy, 2 * radius + TOLERANCE + MARGIN), False
    dist = math.hypot(dx, dy)
    overlap = 2 * radius - dist
    moved = False
    if overlap > -TOLERANCE:
        ux, uy = (dx / dist, dy / dist) if dist > 0 else (1.0, 0.0)
        push = 0.5 * (0.0 if overlap < 0.0 else overlap)
        rx, ry = pose[r, 0] - ux * push, pose[r, 1] - uy * push
        qx, qy = pose[q, 0] + ux * push, pose[q, 1] + uy * push
        moved = rx != pose[r, 0] or ry != pose[r, 1] or qx != pose[q, 0] or qy != pose[q, 1]
        shift[r] += abs(rx - pose[r, 0]) + abs(ry - pose[r, 1])
        shift[q] += abs(qx - pose[q, 0]) + abs(qy - pose[q, 1])
        pose[r, 0], pose[r, 1], pose[q, 0], pose[q, 1] = rx, ry, qx, qy
        touching[r] = True
        touching[q] = True
        if overlap >= depth[r]:
            depth[r] = overlap
            contact_angle[r] = math.atan2(uy, ux)
        if overlap >= depth[q]:
            depth[q] = overlap
            contact_angle[q] = math.atan2(-uy, -ux)
    return True, moved


@kernel_part(_nrt=False)
def _scan_pairs(pose, radius, geometry, scratch, first, after, listed) -> tuple[bool, int]:
    """The pairs (r, q > r) of filed robots in neighbouring cells pushed apart in order,
    from robot `first`'s pairs with q above `after` on: (whether a robot moved, how many
    candidates are listed: `listed` of them before, counted on; -1 if none are to be, or
    if they cannot stand: too many, or a robot pushed farther than SHIFT_LIMIT)."""
    near, pairs, shift = scratch.near, scratch.pairs, scratch.shift
    touching, depth, contact_angle = scratch.touching, scratch.depth, scratch.contact_angle
    moved = False
    for r in range(first, pose.shape[0]):
        for i in range(neighbours(r, True, geometry, scratch)):
            q = near[i]
            if r == first and q <= after:
                continue
            candidate, pushed = _push_pair(pose, r, q, radius, touching, depth,
                                           contact_angle, shift)
            if pushed:
                moved = True
                if shift[r] > SHIFT_LIMIT or shift[q] > SHIFT_LIMIT:
                    listed = -1
            if candidate and listed >= 0:
                if listed < pairs.shape[0]:
                    pairs[listed, 0], pairs[listed, 1] = r, q
                    listed += 1
                else:
                    listed = -1
    return moved, listed


@kernel_part(_nrt=False)
def _listed_pairs(pose, radius, geometry, scratch, listed, filed) -> tuple[bool, int]:
    """The `listed` candidate pairs pushed apart in order, as `_scan_pairs` pushes every
    pair: while no robot has been pushed farther than SHIFT_LIMIT in the step, a pair not
    listed is farther apart than touching. Once one is, the pairs after are scanned (the
    robots filed for it unless `filed` already), and the candidates stand no more:
    (whether a robot moved, the candidates or -1)."""
    pairs, shift = scratch.pairs, scratch.shift
    touching, depth, contact_angle = scratch.touching, scratch.depth, scratch.contact_angle
    moved = False
    for i in range(listed):
        r, q = pairs[i, 0], pairs[i, 1]
        _, pushed = _push_pair(pose, r, q, radius, touching, depth, contact_angle, shift)
        if pushed:
            moved = True
            if shift[r] > SHIFT_LIMIT or shift[q] > SHIFT_LIMIT:
                if not filed:
                    file_robots(pose, geometry, scratch)
                _scan_pairs(pose, radius, geometry, scratch, r, q, -1)
                if not filed:
                    clear_robots(pose.shape[0], scratch)
                return True, -1
    return moved, listed


@numba.njit(cache=True, error_model="numpy", inline="always")
def _candidate_rows(rows: int, robots: int, lane: int, lanes: int) -> tuple[int, int]:
    """The rows of the candidates' list (of `rows`) that lane `lane` of `lanes` fills, in
    proportion to its robots."""
    lo, hi = lane_robots(robots, lane, lanes)
    return rows * lo // robots, rows * hi // robots


@kernel_part(_nrt=False)
def _find_candidates(pose, radius, geometry, scratch, lane, lanes) -> int:
    """The candidate pairs (r, q > r) of lane `lane`'s robots r with the filed robots in
    neighbouring cells: those within MARGIN of touching, as `_push_pair` tells them, in the
    order of all pairs, into the lane's rows of `scratch.pairs` (`_candidate_rows`). How
    many, or -1 if more than its rows hold."""
    near, pairs = scratch.near, scratch.pairs
    lo, hi = lane_robots(pose.shape[0], lane, lanes)
    start, end = _candidate_rows(pairs.shape[0], pose.shape[0], lane, lanes)
    row = start
    for r in range(lo, hi):
        if r + AHEAD < hi:
            prefetch_neighbours(r + AHEAD, geometry, scratch)
        for i in range(neighbours(r, True, geometry, scratch)):
            q = near[i]
            if farther_than(pose[q, 0] - pose[r, 0], pose[q, 1] - pose[r, 1],
                            2 * radius + TOLERANCE + MARGIN):
                continue
            if row == end:
                return -1
            pairs[row, 0], pairs[row, 1] = r, q
            row += 1
    return row - start


@kernel_part(_nrt=False)
def _gather_candidates(scratch, robots, lanes, counts) -> int:
    """The lanes' candidates (`counts[k]` in lane k's rows) moved into one list in lane
    order, which is the order of all pairs: how many, or -1 if a lane had more than room."""
    pairs = scratch.pairs
    listed = 0
    for k in range(lanes):
        if counts[k] < 0:
            return -1
        start, _ = _candidate_rows(pairs.shape[0], robots, k, lanes)
        for i in range(start, start + counts[k]):
            pairs[listed, 0], pairs[listed, 1] = pairs[i, 0], pairs[i, 1]
            listed += 1
    return listed


@kernel_part(_nrt=False)
def _first_pass_pairs(pose, radius, geometry, scratch, lane, lanes, gate) -> tuple[bool, int]:
    """The first pass's pairs in lanes: the first lane files the robots, each lane finds
    its robots' candidates, and the first pushes them (as `_listed_pairs`; through the grid
    as `_scan_pairs` if a lane's candidates outgrew its rows). The candidates are found
    before any pair is pushed: a pair farther than MARGIN from touching then is still
    apart while no robot has been pushed farther than SHIFT_LIMIT, as in the later passes.
    For the first lane: (whether a robot moved, the candidates or -1)."""
    lead = lane == 0
    if lead:
        file_robots(pose, geometry, scratch)
    meet(gate, lanes)
    first = candidate_words(lanes)
    counts = gate[first:first + lanes]
    counts[lane] = _find_candidates(pose, radius, geometry, scratch, lane, lanes)
    meet(gate, lanes)
    if not lead:
        return False, 0
    listed = _gather_candidates(scratch, pose.shape[0], lanes, counts)
    if listed < 0:
        moved, listed = _scan_pairs(pose, radius, geometry, scratch, 0, -1, -1)
    else:
        moved, listed = _listed_pairs(pose, radius, geometry, scratch, listed, True)
    clear_robots(pose.shape[0], scratch)
    return moved, listed


SHARED_SEARCH = 2000
"""Fewest robots of an arena in lanes for its lanes to share the first pass's search for
candidates (`_first_pass_pairs`; `season.run_season` says so at their gate); below, the
first lane's one scan costs less than the two meetings more a step. Measured in two
lanes (`benchmarks/side_by_side.py`, sharing against not): 1,014 robots stepped 1.19
times slower sharing, 2,400 robots 1.04 times faster, 5,046 about the same, 10,086
1.10 times faster."""
MOVED, DROPPED = 1, 2
"""What a part of a pass tells the others (`resolve_contacts`): it moved a robot; the
candidate pairs stand no more (a robot pushed farther than SHIFT_LIMIT in the step, or
more candidates than room)."""


@kernel_part(_nrt=False)
def _push_out_of_arena(pose, radius, geometry, scratch, lo, hi) -> int:
    """Robots lo up to hi pushed out of the walls and obstacles, in order: MOVED if one
    moved, DROPPED if one has now been pushed farther than SHIFT_LIMIT in the step."""
    touching, depth, contact_angle, shift = scratch.touching, scratch.depth, \
        scratch.contact_angle, scratch.shift
    edges, edges_at = geometry.edges, geometry.edges_at
    cell, nx, ny = geometry.cell, geometry.nx, geometry.ny
    said = 0
    for r in range(lo, hi):
        if not arena_may_be_near(pose[r, 0], pose[r, 1], radius + TOLERANCE, r, geometry,
                                 scratch):
            continue
        c = cell_of(pose[r, 0], pose[r, 1], cell, nx, ny)
        for n in range(edges_at[c, 0], edges_at[c, 1]):
            px, py = closest_on_segment(pose[r, 0], pose[r, 1], edges[n, 0], edges[n, 1],
                                        edges[n, 2], edges[n, 3])
            if _push_out(pose, r, px, py, radius, TOLERANCE, touching, depth, contact_angle,
                         shift):
                said |= MOVED
        for n in range(edges_at[c, 1], edges_at[c + 1, 0]):
            if _push_out(pose, r, edges[n, 0], edges[n, 1], radius + edges[n, 2], TOLERANCE,
                         touching, depth, contact_angle, shift):
                said |= MOVED
        if shift[r] > SHIFT_LIMIT:
            said |= DROPPED
    return said


@kernel_part(_nrt=False)
def resolve_contacts(pose: np.ndarray, radius: float, geometry: Geometry, scratch: Scratch,
                     lane: int, lanes: int, gate: np.ndarray) -> None:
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

    The first pass finds pairs through the robot grid and lists those within MARGIN of
    touching; the later passes push the listed pairs only, as long as no robot has been
    pushed farther than SHIFT_LIMIT in the step (every pair not listed is then still
    apart: it was more than MARGIN from touching, or in cells apart, farther than a robot
    grid cell, which is wider than touching by more than the sensors' range; and each of
    its robots has moved less than half the margin since). The pushes are those of finding
    every pair through the grid in every pass.

    In lanes (`world.lanes`: this is lane `lane` of `lanes`, meeting at `gate`), each
    lane readies and pushes out of the arena its own robots, and, if the gate says so
    (`lanes.SHARES_SEARCH`, among SHARED_SEARCH robots or more), finds its robots'
    candidates for the first pass (`_first_pass_pairs`); the first alone pushes the
    pairs. Between the parts they meet, and tell each other at the gate whether they
    moved a robot. A robot's push out of the arena depends on it alone, and the
    candidates are the pairs near enough to touch in the order of all pairs, so the
    pushes are those of one lane. Only a pass that finds pairs through the grid files the
    robots in it.
    """
    robots = pose.shape[0]
    lo, hi = lane_robots(robots, lane, lanes)
    lead, together = lane == 0, lanes > 1
    depth, touching, shift = scratch.depth, scratch.touching, scratch.shift
    for r in range(lo, hi):
        touching[r] = False
        depth[r] = -math.inf
        shift[r] = 0.0
    if together:
        meet(gate, lanes)
    listed = 0
    for p in range(PASSES):
        words = contact_words(p, lanes)
        moved = False
        if p == 0 and together and gate[SHARES_SEARCH]:
            moved, listed = _first_pass_pairs(pose, radius, geometry, scratch, lane, lanes,
                                              gate)
        elif lead and (p == 0 or listed < 0):
            file_robots(pose, geometry, scratch)
            moved, listed = _scan_pairs(pose, radius, geometry, scratch, 0, -1, listed)
            clear_robots(robots, scratch)
        elif lead:
            moved, listed = _listed_pairs(pose, radius, geometry, scratch, listed, False)
        pairs_said = 0
        if lead:
            pairs_said = (MOVED if moved else 0) | (DROPPED if listed < 0 else 0)
        if together:
            if lead:
                gate[words + lanes] = pairs_said
            meet(gate, lanes)
        arena_said = _push_out_of_arena(pose, radius, geometry, scratch, lo, hi)
        said = pairs_said | arena_said
        if together:
            gate[words + lane] = arena_said
            meet(gate, lanes)
            for k in range(lanes + 1):
                said |= gate[words + k]
        if said & DROPPED:
            listed = -1
        if not said & MOVED:
            break
