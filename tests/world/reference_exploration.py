"""The observer's exploration measures worked out apart from the kernels, for testing
them: from a robot's positions recorded every step, in plain numpy, with the smallest
enclosing circle found over the convex hull (scipy) in plain Python."""

from __future__ import annotations

import math

import numpy as np

from embevo.world.exploration import COVER_CELL, LOOP_RADIUS, LOOP_TRAVEL, window_steps


def trajectory_exploration(positions: np.ndarray, reachable: np.ndarray, step_seconds: float,
                           cell: float = COVER_CELL) -> tuple[float, float]:
    """(coverage, loop share) of one robot from its centre's positions (N + 1, 2): at the
    season's start and after each of its N control periods."""
    positions = np.asarray(positions, dtype=np.float64)
    nx, ny = reachable.shape
    per_metre = 1.0 / cell
    ix = np.clip((positions[:, 0] * per_metre).astype(np.int64), 0, nx - 1)
    iy = np.clip((positions[:, 1] * per_metre).astype(np.int64), 0, ny - 1)
    entered = np.zeros((nx, ny), dtype=bool)
    entered[ix, iy] = True
    share = float((entered & reachable).sum()) / max(1, int(reachable.sum()))
    length = window_steps(step_seconds)
    windows = (len(positions) - 1) // length
    if windows == 0:
        return share, float("nan")
    loops = 0
    for w in range(windows):
        points = positions[w * length: (w + 1) * length + 1]
        travelled = 0.0
        for d in np.hypot(*np.diff(points, axis=0).T):
            travelled += d
        if travelled >= LOOP_TRAVEL and _hull_radius(points) <= LOOP_RADIUS:
            loops += 1
    return share, loops / windows


def _hull_radius(points: np.ndarray) -> float:
    """The smallest enclosing circle's radius: the convex hull's vertices (scipy), taken
    in a shuffled order by the incremental algorithm, in plain Python."""
    from scipy.spatial import ConvexHull, QhullError

    unique = np.unique(points, axis=0)
    try:
        hull = [tuple(p) for p in unique[ConvexHull(unique).vertices]]
    except (QhullError, ValueError):  # a point, or every point on one line
        d = np.hypot(*(unique[:, None, :] - unique[None, :, :]).transpose(2, 0, 1))
        return float(d.max()) / 2
    np.random.default_rng(len(hull)).shuffle(hull)

    def inside(p: tuple, circle: tuple) -> bool:
        return (p[0] - circle[0]) ** 2 + (p[1] - circle[1]) ** 2 <= circle[2] * (1 + 1e-12)

    circle = _circle_on([hull[0]])
    for i, p in enumerate(hull):
        if inside(p, circle):
            continue
        circle = _circle_on([p])
        for j, q in enumerate(hull[:i]):
            if inside(q, circle):
                continue
            circle = _circle_on([p, q])
            for s in hull[:j]:
                if not inside(s, circle):
                    circle = _circle_on([p, q, s])
    return math.sqrt(circle[2])


def _circle_on(boundary: list) -> tuple[float, float, float]:
    """The circle (centre x, y, squared radius) with every point of `boundary` on it: one
    point, two as diameter, or the circumcircle of three (hull vertices: never on a line)."""
    if len(boundary) == 1:
        return boundary[0][0], boundary[0][1], 0.0
    (ax, ay), (bx, by) = boundary[0], boundary[1]
    if len(boundary) == 2:
        return (ax + bx) / 2, (ay + by) / 2, ((ax - bx) ** 2 + (ay - by) ** 2) / 4
    cx, cy = boundary[2]
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
    uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    return ux, uy, (ax - ux) ** 2 + (ay - uy) ** 2
