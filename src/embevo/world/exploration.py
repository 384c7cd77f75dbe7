"""The observer's exploration measures of a working season: how much of the arena each
robot's centre visited (coverage) and how often it went round in a small circle (loops).

These are what the chapter's human judges saw ("human judgement was the best way to
evaluate the abilities of the robots", section 4.1), measured by the world. They are
never an input to selection: a robot knows only its sensors, motors, bumper and clock.
Metres and collisions a minute cannot tell a robot circling in open space from one
exploring the arena; coverage and loops can.

- **Coverage**: the share of the arena's reachable cells (squares of `COVER_CELL`, each
  holding a point where a robot's centre fits clear of every wall and obstacle) that the
  robot's centre entered in the season, its start cell included.
- **Loop share**: the season is cut into whole windows of `LOOP_SECONDS` from its start
  (a last partial window does not count). A window is a loop when the robot travelled at
  least `LOOP_TRAVEL` in it while every position of its centre in it (the window's start
  and the end of each of its steps) lay within `LOOP_RADIUS` of one point: the smallest
  circle around them has a radius of at most `LOOP_RADIUS`. A robot circling on TRL or
  dithering in place loops; one driving through the arena, or standing still, does not.
- **Joint coverage**: the share of reachable cells entered by any live robot of the
  population.

The compiled season keeps, per robot, its trail (each cell its centre enters, in order;
`world.entered_cells` makes the season's sets of them), the distance travelled in the
current window, the bounding box of the window's positions and a ring of them
(`Observer`); the enclosing circle is worked out only at a window's end, and only when
the box leaves the verdict open. The ring holds each step's positions of all robots side
by side, so that a step writes it in one run of memory (a window of positions per robot
made every robot-step's write a cache miss among thousands of robots), and it is read
back only for the windows the box leaves open. A trail is written only when a robot
changes cell, so that the observer's memory and its cost per robot-step stay flat however
many robots there are.
`tests/world/reference_exploration.py` computes the same measures from a trajectory
recorded every step, with a method of its own, to check them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from embevo.world.arena import Arena
from embevo.world.entered_cells import EnteredCells, cells_from_trails
from embevo.world.geometry import axis_cell, distances_to_segments
from embevo.world.kernel_data import Observer, kernel_part

COVER_CELL = 0.10
"""Side of a coverage cell (m)."""
FIT_SAMPLE = 0.01
"""Spacing (m) of the points at which a cell is tried for room for a robot's centre."""
LOOP_SECONDS = 5.0
"""Length of a loop window (s)."""
LOOP_TRAVEL = 0.3
"""Distance (m) a robot must travel in a window for the window to be a loop."""
LOOP_RADIUS = 0.2
"""Radius (m) of the circle a loop window's positions must fit in."""
X0, X1, Y0, Y1 = range(4)
"""A window's bounding box in `Observer.box`: least and greatest x, least and greatest y."""
ORDER_SEED = 20080401
"""Seed of the fixed order in which the enclosing circle takes a window's points (an
order with no pattern keeps the incremental algorithm's expected time linear)."""


def reachable_cells(arena: Arena, radius: float, cell: float = COVER_CELL,
                    sample: float = FIT_SAMPLE) -> np.ndarray:
    """(nx, ny) booleans: whether the cell holds a point, on a `sample` grid, at which a
    robot's centre fits (at least `radius` from every wall and obstacle edge, and not
    inside a box or cylinder). Each obstacle updates only the points near its bounding
    box, so building costs the obstacles' area, not the arena's."""
    nx, ny = math.ceil(arena.width / cell - 1e-9), math.ceil(arena.height / cell - 1e-9)
    px = (np.arange(math.ceil(arena.width / sample - 1e-9)) + 0.5) * sample
    py = (np.arange(math.ceil(arena.height / sample - 1e-9)) + 0.5) * sample
    fits = np.ones((len(px), len(py)), dtype=bool)

    def window(x0: float, y0: float, x1: float, y1: float) -> tuple[slice, slice]:
        return (slice(max(0, math.floor((x0 - radius) / sample)),
                      min(len(px), math.ceil((x1 + radius) / sample) + 1)),
                slice(max(0, math.floor((y0 - radius) / sample)),
                      min(len(py), math.ceil((y1 + radius) / sample) + 1)))

    for s in arena.segments:
        ix, iy = window(min(s[0], s[2]), min(s[1], s[3]), max(s[0], s[2]), max(s[1], s[3]))
        gx, gy = np.meshgrid(px[ix], py[iy], indexing="ij")
        near = distances_to_segments(gx.ravel(), gy.ravel(), s[None, :])[:, 0] < radius
        fits[ix, iy] &= ~near.reshape(gx.shape)
    for x, y, r in arena.discs:
        ix, iy = window(x - r, y - r, x + r, y + r)
        gx, gy = np.meshgrid(px[ix], py[iy], indexing="ij")
        fits[ix, iy] &= np.hypot(gx - x, gy - y) - r >= radius
    for box in arena.layout.boxes:
        c, s = math.cos(math.radians(box.angle)), math.sin(math.radians(box.angle))
        half = math.hypot(*box.size) / 2
        ix, iy = window(box.centre[0] - half, box.centre[1] - half, box.centre[0] + half,
                        box.centre[1] + half)
        dx = px[ix][:, None] - box.centre[0]
        dy = py[iy][None, :] - box.centre[1]
        inside = (np.abs(c * dx + s * dy) < box.size[0] / 2) & (
            np.abs(-s * dx + c * dy) < box.size[1] / 2)
        fits[ix, iy] &= ~inside
    cx = np.minimum((px / cell).astype(np.int64), nx - 1)
    cy = np.minimum((py / cell).astype(np.int64), ny - 1)
    out = np.zeros((nx, ny), dtype=bool)
    gx, gy = np.nonzero(fits)
    out[cx[gx], cy[gy]] = True
    return out


def window_steps(step_seconds: float) -> int:
    """Control periods in a loop window."""
    return int(round(LOOP_SECONDS / step_seconds))


TRAIL_ENTRY_BYTES = 4
"""A trail entry: one int32 cell index."""
BOX_BYTES = 32
"""A window's bounding box: four float64 (`Observer.box`)."""


def observer_bytes(robots: int, steps: int, step_seconds: float) -> int:
    """Memory of the observer's arrays for `robots` robots in all (over every arena of a
    batch) for a season of `steps` control periods: a trail that can hold a cell a step,
    a window ring, the window's box and the counters."""
    return robots * (TRAIL_ENTRY_BYTES * (steps + 1) + 16 * (window_steps(step_seconds) + 1)
                     + BOX_BYTES + 40)


def new_observer(arenas: int, robots: int, reachable: np.ndarray,
                 step_seconds: float) -> Observer:
    """The observer's working arrays for `arenas` x `robots` robots, made once with the
    world (the kernels allocate nothing; `begin_watching` gives the trails room for a
    season)."""
    nx, ny = reachable.shape
    steps = window_steps(step_seconds)
    order = np.random.default_rng(ORDER_SEED).permutation(steps + 1).astype(np.int64)
    return Observer(float(COVER_CELL), int(nx), int(ny),
                    np.zeros((arenas, robots, 1), dtype=np.int32),
                    np.zeros((arenas, robots), dtype=np.int64),
                    np.zeros((arenas, robots), dtype=np.int64),
                    np.zeros((arenas, steps + 1, robots, 2)), np.zeros((arenas, robots, 4)),
                    np.zeros((arenas, robots)),
                    np.zeros((arenas, robots), dtype=np.int64),
                    np.zeros(arenas, dtype=np.int64), np.zeros(arenas, dtype=np.int64),
                    order, float(LOOP_TRAVEL), float(LOOP_RADIUS))


def cells_of(x: np.ndarray, y: np.ndarray, observer: Observer) -> np.ndarray:
    """The coverage cell index of each point, as the kernels find it (`axis_cell`)."""
    per_metre = 1.0 / observer.cell
    ix = np.clip(np.asarray(x * per_metre).astype(np.int64), 0, observer.nx - 1)
    iy = np.clip(np.asarray(y * per_metre).astype(np.int64), 0, observer.ny - 1)
    return ix * observer.ny + iy


def with_room(observer: Observer, steps: int) -> Observer:
    """The observer with trails that can take `steps` more control periods after those
    already written (a robot enters at most one cell a period); the trails so far kept."""
    needed = int(observer.entered.max(initial=0)) + steps + 1
    capacity = observer.trail.shape[2]
    if needed <= capacity:
        return observer
    trail = np.zeros((*observer.trail.shape[:2], max(needed, 2 * capacity)), dtype=np.int32)
    trail[..., :capacity] = observer.trail
    return observer._replace(trail=trail)


def begin_watching(observer: Observer, pose: np.ndarray, steps: int = 0) -> Observer:
    """A new season for the observer: nothing entered but each robot's start cell, the
    first window starting at each robot's pose (B, R, 3), no loops counted; trails with
    room for `steps` control periods (`with_room` makes more when a season needs it)."""
    cells = cells_of(pose[..., 0], pose[..., 1], observer)
    observer.entered[...] = 1
    observer.last[...] = cells
    observer.trail[..., 0] = cells
    observer.ring[:, 0] = pose[..., :2]
    observer.box[..., X0] = observer.box[..., X1] = pose[..., 0]
    observer.box[..., Y0] = observer.box[..., Y1] = pose[..., 1]
    observer.travel[...] = 0.0
    observer.loops[...] = 0
    observer.at[...] = 0
    observer.windows[...] = 0
    return with_room(observer, steps)


@numba.njit(cache=True, error_model="numpy", inline="always")
def watch_robot(trail: np.ndarray, entered: np.ndarray, last: np.ndarray, ring: np.ndarray,
                box: np.ndarray, travel: np.ndarray, r: int, k: int, x: float, y: float,
                moved: float, per_metre: float, nx: int, ny: int) -> None:
    """The observer's part of one control period of robot r of one arena (its rows of
    the observer's arrays, and its place in the window's ring): its centre is at (x, y)
    after moving `moved` metres, the k-th step of the loop window; cells are
    1 / `per_metre` wide. A cell other than the last one goes on the robot's trail (which
    `with_room` made long enough)."""
    cell = axis_cell(x, per_metre, nx) * ny + axis_cell(y, per_metre, ny)
    if cell != last[r]:
        last[r] = cell
        trail[r, entered[r]] = cell
        entered[r] += 1
    ring[k, r, 0] = x
    ring[k, r, 1] = y
    bounds = box[r]
    bounds[X0] = x if x < bounds[X0] else bounds[X0]
    bounds[X1] = x if x > bounds[X1] else bounds[X1]
    bounds[Y0] = y if y < bounds[Y0] else bounds[Y0]
    bounds[Y1] = y if y > bounds[Y1] else bounds[Y1]
    travel[r] += moved


@kernel_part(_nrt=False)
def end_of_step(observer: Observer, b: int, first: int, past: int) -> None:
    """After robots first..past - 1 of arena b were watched for a control period: at the
    window's end judge each one's loop and start its next window where the last one
    ended. The arena's count of the step is `count_step`'s, once every robot was judged
    (robots may be judged in lanes, `world.lanes`)."""
    last = observer.ring.shape[1] - 1
    if observer.at[b] + 1 < last:
        return
    ring = observer.ring[b]
    for r in range(first, past):
        bounds = observer.box[b, r]
        if observer.travel[b, r] >= observer.loop_travel and fits_in_circle(
                bounds, ring[:, r], observer.order, observer.loop_radius):
            observer.loops[b, r] += 1
        x, y = ring[last, r, 0], ring[last, r, 1]
        ring[0, r, 0], ring[0, r, 1] = x, y
        bounds[X0] = bounds[X1] = x
        bounds[Y0] = bounds[Y1] = y
        observer.travel[b, r] = 0.0


@numba.njit(cache=True, error_model="numpy", inline="always")
def count_step(observer: Observer, b: int) -> None:
    """Count a control period into arena b's loop window; at its end, start the next."""
    k = observer.at[b] + 1
    if k < observer.ring.shape[1] - 1:
        observer.at[b] = k
    else:
        observer.windows[b] += 1
        observer.at[b] = 0


@kernel_part()
def fits_in_circle(box: np.ndarray, points: np.ndarray, order: np.ndarray,
                   radius: float) -> bool:
    """Whether every point (N, 2) lies within `radius` of one point, given the points'
    bounding box (X0, X1, Y0, Y1): the box decides most windows; otherwise the smallest
    enclosing circle does."""
    width, height = box[X1] - box[X0], box[Y1] - box[Y0]
    if width > 2.0 * radius or height > 2.0 * radius:
        return False
    if width * width + height * height <= 4.0 * radius * radius:
        return True
    return enclosing_radius(points, order) <= radius


@kernel_part()
def enclosing_radius(points: np.ndarray, order: np.ndarray) -> float:
    """The radius of the smallest circle around the points (N, 2), taken in `order`: the
    incremental algorithm (Welzl's, unrolled), expected linear time for an order with no
    pattern."""
    first = order[0]
    cx, cy, r2 = points[first, 0], points[first, 1], 0.0
    for a in range(1, order.shape[0]):
        i = order[a]
        if _outside(points, i, cx, cy, r2):
            cx, cy, r2 = points[i, 0], points[i, 1], 0.0
            for bb in range(a):
                j = order[bb]
                if _outside(points, j, cx, cy, r2):
                    cx = 0.5 * (points[i, 0] + points[j, 0])
                    cy = 0.5 * (points[i, 1] + points[j, 1])
                    r2 = _distance2(points, i, cx, cy)
                    for cc in range(bb):
                        k = order[cc]
                        if _outside(points, k, cx, cy, r2):
                            cx, cy, r2 = _circle_through(points, i, j, k)
    return math.sqrt(r2)


ENCLOSING_SLACK = 1e-12
"""Relative slack of the enclosing circle's inside test (m^2 of rounding)."""


@kernel_part()
def _distance2(points: np.ndarray, i: int, cx: float, cy: float) -> float:
    dx, dy = points[i, 0] - cx, points[i, 1] - cy
    return dx * dx + dy * dy


@kernel_part()
def _outside(points: np.ndarray, i: int, cx: float, cy: float, r2: float) -> bool:
    return _distance2(points, i, cx, cy) > r2 * (1.0 + ENCLOSING_SLACK) + 1e-18


@kernel_part()
def _circle_through(points: np.ndarray, i: int, j: int, k: int):
    """The circle through three points (centre x, y, squared radius); for three points on
    a line, the circle on the farthest two as diameter."""
    ax, ay = points[i, 0], points[i, 1]
    bx, by = points[j, 0] - ax, points[j, 1] - ay
    cx, cy = points[k, 0] - ax, points[k, 1] - ay
    d = 2.0 * (bx * cy - by * cx)
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    if abs(d) > 1e-15:
        ux = (cy * b2 - by * c2) / d
        uy = (bx * c2 - cx * b2) / d
        return ax + ux, ay + uy, ux * ux + uy * uy
    ex, ey = cx - bx, cy - by
    e2 = ex * ex + ey * ey
    if b2 >= c2 and b2 >= e2:
        return ax + 0.5 * bx, ay + 0.5 * by, 0.25 * b2
    if c2 >= e2:
        return ax + 0.5 * cx, ay + 0.5 * cy, 0.25 * c2
    return ax + 0.5 * (bx + cx), ay + 0.5 * (by + cy), 0.25 * e2


def entered_cells(observer: Observer) -> list[EnteredCells]:
    """Per arena, the cells each robot's centre entered this season."""
    return cells_from_trails(observer.trail, observer.entered, observer.nx, observer.ny)


def coverage(entered: Sequence[EnteredCells], reachable: np.ndarray) -> np.ndarray:
    """(B, R): the share of reachable cells each robot's centre entered this season."""
    total = max(1, int(reachable.sum()))
    return np.array([cells.counts(reachable) / total for cells in entered]).reshape(
        len(entered), -1)


def loop_share(observer: Observer) -> np.ndarray:
    """(B, R): the share of this season's whole windows that were loops; NaN for a season
    shorter than one window."""
    windows = observer.windows[:, None].astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(windows > 0, observer.loops / windows, np.nan)


def joint_coverage(entered: EnteredCells, reachable: np.ndarray,
                   live: Sequence[bool] | np.ndarray | None = None) -> float:
    """The share of reachable cells that any robot of one arena entered; only the robots
    marked in `live` count, when it is given."""
    cells = entered.union(live)
    return float(np.asarray(reachable, dtype=bool).ravel()[cells].sum()) / max(
        1, int(reachable.sum()))
