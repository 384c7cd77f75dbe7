"""Arena layouts (section 3, Figure 9): walls, boxes and cylinders, loaded from TOML.

An arena file gives its size and its obstacles; the outer walls are implied. On load it
is validated: every obstacle lies inside the arena and there is room for the robots.
Geometry is reduced to segments (walls, box sides) and discs (cylinders) for the engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

from embevo.tomlfiles import read_named_toml, shipped_files

MAX_SIDE = 160.0
"""Largest arena side (m): 6,400 cells a side of the 2.5 cm clearance field (330 MB);
the chapter's arena is 2.5 m, the complex arena tiled 41 x 41 for 10,086 robots 102.5 m."""
MAX_OBSTACLES = 25_000
"""Most walls + boxes + cylinders an arena may have: 20,172 for the complex arena tiled
41 x 41."""


class ArenaError(ValueError):
    """An arena file that cannot be used; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _list_to_tuple(value: object) -> object:
    return tuple(value) if isinstance(value, list) else value


Point = Annotated[tuple[float, float], BeforeValidator(_list_to_tuple)]
"""A point (x, y) in m; TOML and JSON give it as a list of two numbers."""


class Wall(_Strict):
    """A thin wall from `start` to `end` (m)."""

    start: Point
    end: Point

    @model_validator(mode="after")
    def _has_length(self) -> Wall:
        if self.start == self.end:
            raise ValueError("a wall must have length (start and end differ)")
        return self


class Box(_Strict):
    """An axis-aligned box: centre and size (m), optionally rotated by `angle` degrees."""

    centre: Point
    size: Point
    angle: float = 0.0

    @model_validator(mode="after")
    def _positive(self) -> Box:
        if min(self.size) <= 0:
            raise ValueError("box size must be positive")
        return self


class Cylinder(_Strict):
    """A round obstacle: centre (m) and radius (m)."""

    centre: Point
    radius: float = Field(gt=0)


class Layout(_Strict):
    name: Annotated[str, Field(max_length=200)]
    width: float = Field(default=2.5, gt=0, le=MAX_SIDE)
    height: float = Field(default=2.5, gt=0, le=MAX_SIDE)
    walls: list[Wall] = []
    boxes: list[Box] = []
    cylinders: list[Cylinder] = []

    @model_validator(mode="after")
    def _not_too_many(self) -> Layout:
        count = len(self.walls) + len(self.boxes) + len(self.cylinders)
        if count > MAX_OBSTACLES:
            raise ValueError(f"{count} obstacles; an arena may have at most {MAX_OBSTACLES} "
                             "walls, boxes and cylinders in all")
        return self


def box_corners(box: Box) -> np.ndarray:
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
            corners = box_corners(box)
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

    @cached_property
    def box_rows(self) -> np.ndarray:
        """Every box as centre x, y, cos, sin, half width, half height: (K, 6)."""
        rows = [(*b.centre, math.cos(math.radians(b.angle)), math.sin(math.radians(b.angle)),
                 b.size[0] / 2, b.size[1] / 2) for b in self.layout.boxes]
        return np.array(rows, dtype=np.float64).reshape(-1, 6)

    def clearance(self, x: float, y: float) -> float:
        """Distance from point (x, y) to the nearest wall or obstacle edge."""
        from embevo.world.geometry import distances_to_segments

        best = float(distances_to_segments(np.array([x]), np.array([y]), self.segments).min())
        if len(self.discs):
            cx, cy, r = self.discs.T
            best = min(best, float((np.hypot(x - cx, y - cy) - r).min()))
        return best

    def inside_obstacle(self, x: float, y: float) -> bool:
        """Whether (x, y) lies inside a box or cylinder."""
        if len(self.discs):
            cx, cy, r = self.discs.T
            if bool((np.hypot(x - cx, y - cy) < r).any()):
                return True
        bx, by, c, s, hw, hh = self.box_rows.T
        dx, dy = x - bx, y - by
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return bool(((np.abs(lx) < hw) & (np.abs(ly) < hh)).any())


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
        for corner in box_corners(box):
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
        message = first["msg"].removeprefix("Value error, ")
        if first["type"] == "extra_forbidden":
            message = "unknown key"
        raise ArenaError(f"{source}: {where}: {message}") from None
    except RecursionError:
        raise ArenaError(f"{source}: nested too deeply") from None
    _check_inside(layout, source)
    arena = Arena(layout, source)
    from embevo.world.placement import NoRoomError, start_poses

    try:
        start_poses(arena, robots, 0.10, np.random.default_rng(0))
    except NoRoomError:
        raise ArenaError(f"{source}: no room for {robots} robots clear of the obstacles") from None
    return arena


def arena_files() -> dict[str, Traversable]:
    """The arena layouts shipped in the package (`embevo/arenas/`), by name."""
    return shipped_files("arenas")


def load_arena(name_or_path: str | Path, robots: int = 6) -> Arena:
    """The shipped arena called `name_or_path`, or the TOML file at that path."""
    data, path = read_named_toml(name_or_path, arena_files(), "arena", "shipped", ArenaError)
    return build_arena(data, str(path), robots)
