"""Arena layouts (section 3, Figure 9): walls, boxes and cylinders, loaded from TOML.

An arena file gives its size and its obstacles; the outer walls are implied. On load it
is validated: every obstacle lies inside the arena and there is room for the robots.
Geometry is reduced to segments (walls, box sides) and discs (cylinders) for the engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from embevo.tomlfiles import read_named_toml, shipped_files

ARENA_DIR = Path(__file__).resolve().parents[3] / "arenas"


class ArenaError(ValueError):
    """An arena file that cannot be used; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Wall(_Strict):
    """A thin wall from `start` to `end` (m)."""

    start: tuple[float, float]
    end: tuple[float, float]


class Box(_Strict):
    """An axis-aligned box: centre and size (m), optionally rotated by `angle` degrees."""

    centre: tuple[float, float]
    size: tuple[float, float]
    angle: float = 0.0

    @model_validator(mode="after")
    def _positive(self) -> Box:
        if min(self.size) <= 0:
            raise ValueError("box size must be positive")
        return self


class Cylinder(_Strict):
    """A round obstacle: centre (m) and radius (m)."""

    centre: tuple[float, float]
    radius: float = Field(gt=0)


class Layout(_Strict):
    name: str
    width: float = Field(default=2.5, gt=0)
    height: float = Field(default=2.5, gt=0)
    walls: list[Wall] = []
    boxes: list[Box] = []
    cylinders: list[Cylinder] = []


def _box_corners(box: Box) -> np.ndarray:
    w, h = box.size[0] / 2, box.size[1] / 2
    c, s = math.cos(math.radians(box.angle)), math.sin(math.radians(box.angle))
    local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
    rotation = np.array([[c, -s], [s, c]])
    return local @ rotation.T + np.asarray(box.centre)


@dataclass(frozen=True)
class Arena:
    """A validated arena: its layout and the geometry the engine reads."""

    layout: Layout
    source: str = "<memory>"

    @property
    def name(self) -> str:
        return self.layout.name

    @property
    def width(self) -> float:
        return self.layout.width

    @property
    def height(self) -> float:
        return self.layout.height

    @cached_property
    def segments(self) -> np.ndarray:
        """Every straight edge, outer walls first: (S, 4) as x1, y1, x2, y2."""
        w, h = self.width, self.height
        rows = [(0, 0, w, 0), (w, 0, w, h), (w, h, 0, h), (0, h, 0, 0)]
        rows += [(*wall.start, *wall.end) for wall in self.layout.walls]
        for box in self.layout.boxes:
            corners = _box_corners(box)
            rows += [(*corners[i], *corners[(i + 1) % 4]) for i in range(4)]
        return np.array(rows, dtype=np.float64).reshape(-1, 4)

    @cached_property
    def discs(self) -> np.ndarray:
        """Every cylinder: (C, 3) as x, y, radius."""
        rows = [(*c.centre, c.radius) for c in self.layout.cylinders]
        return np.array(rows, dtype=np.float64).reshape(-1, 3)

    def obstacle_perimeter(self) -> float:
        """Length of the obstacles' edges inside the arena (outer walls excluded)."""
        inner = self.segments[4:]
        edges = np.hypot(inner[:, 2] - inner[:, 0], inner[:, 3] - inner[:, 1]).sum()
        return float(edges + (2 * np.pi * self.discs[:, 2]).sum())

    def clearance(self, x: float, y: float) -> float:
        """Distance from point (x, y) to the nearest wall or obstacle edge."""
        from embevo.world.geometry import segment_distance

        best = min(segment_distance(x, y, *s) for s in self.segments)
        for cx, cy, r in self.discs:
            best = min(best, math.hypot(x - cx, y - cy) - r)
        return best

    def inside_obstacle(self, x: float, y: float) -> bool:
        """Whether (x, y) lies inside a box or cylinder."""
        for cx, cy, r in self.discs:
            if math.hypot(x - cx, y - cy) < r:
                return True
        for box in self.layout.boxes:
            c, s = math.cos(math.radians(box.angle)), math.sin(math.radians(box.angle))
            dx, dy = x - box.centre[0], y - box.centre[1]
            lx, ly = c * dx + s * dy, -s * dx + c * dy
            if abs(lx) < box.size[0] / 2 and abs(ly) < box.size[1] / 2:
                return True
        return False


def _check_inside(layout: Layout, source: str) -> None:
    w, h = layout.width, layout.height

    def inside(point: tuple[float, float]) -> bool:
        return 0.0 <= point[0] <= w and 0.0 <= point[1] <= h

    for i, wall in enumerate(layout.walls):
        for end in ("start", "end"):
            if not inside(getattr(wall, end)):
                raise ArenaError(f"{source}: walls[{i}].{end} {getattr(wall, end)} is outside "
                                 f"the {w} x {h} m arena")
    for i, box in enumerate(layout.boxes):
        for corner in _box_corners(box):
            if not inside(tuple(corner)):
                raise ArenaError(f"{source}: boxes[{i}] reaches outside the {w} x {h} m arena")
    for i, cyl in enumerate(layout.cylinders):
        x, y = cyl.centre
        if x - cyl.radius < 0 or y - cyl.radius < 0 or x + cyl.radius > w or y + cyl.radius > h:
            raise ArenaError(f"{source}: cylinders[{i}] reaches outside the {w} x {h} m arena")


def build_arena(data: dict, source: str = "<memory>", robots: int = 6) -> Arena:
    """Validate a parsed arena table and check there is room for `robots` robots."""
    try:
        layout = Layout.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(file)"
        raise ArenaError(f"{source}: {where}: {first['msg']}") from None
    _check_inside(layout, source)
    arena = Arena(layout, source)
    from embevo.world.placement import NoRoomError, start_poses

    try:
        start_poses(arena, robots, 0.10, np.random.default_rng(0))
    except NoRoomError:
        raise ArenaError(f"{source}: no room for {robots} robots clear of the obstacles") from None
    return arena


def arena_files() -> dict[str, Path]:
    """The arena layouts shipped in `arenas/`, by name."""
    return shipped_files(ARENA_DIR)


def load_arena(name_or_path: str | Path, robots: int = 6) -> Arena:
    """The arena called `name_or_path` in `arenas/`, or the TOML file at that path."""
    data, path = read_named_toml(name_or_path, arena_files(), "arena", "shipped", ArenaError)
    return build_arena(data, str(path), robots)
