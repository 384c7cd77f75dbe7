"""Arenas for populations beyond six: the chapter's arena tiled k x k.

A population of N = 6 k^2 robots gets k x k copies of a base arena's walls, boxes and
cylinders side by side, with the outer walls only around the whole. Robots and obstacles
then keep the chapter's density (six robots and one arena's obstacles per 2.5 m x 2.5 m),
so what grows with N is the population, not how crowded it is.
"""

from __future__ import annotations

import math

import tomli_w

from embevo.world.arena import (
    MAX_OBSTACLES,
    MAX_SIDE,
    Arena,
    Box,
    Cylinder,
    Layout,
    Wall,
    build_arena,
)

ROBOTS_PER_TILE = 6
"""The chapter's population, one per copy of its arena."""


def tiles_for(robots: int) -> int:
    """k, for a population of 6 k^2 robots; other sizes are refused with the sizes allowed."""
    k = math.isqrt(robots // ROBOTS_PER_TILE) if robots >= ROBOTS_PER_TILE else 0
    if k < 1 or ROBOTS_PER_TILE * k * k != robots:
        near = [ROBOTS_PER_TILE * j * j for j in range(1, 9)]
        raise ValueError(f"a tiled arena holds 6 x k^2 robots; {robots} is not one "
                         f"(allowed: {', '.join(map(str, near))}, ...)")
    return k


def tiled_layout(base: Layout, tiles: int, name: str | None = None) -> Layout:
    """`tiles` x `tiles` copies of `base`'s obstacles in one arena of that many times its
    sides."""
    if tiles < 1:
        raise ValueError(f"tiles must be at least 1, got {tiles}")
    count = tiles * tiles * (len(base.walls) + len(base.boxes) + len(base.cylinders))
    if count > MAX_OBSTACLES or base.width * tiles > MAX_SIDE or base.height * tiles > MAX_SIDE:
        raise ValueError(f"{tiles} x {tiles} tiles of {base.name!r} make {count} obstacles "
                         f"and a {base.width * tiles} x {base.height * tiles} m arena; an "
                         f"arena has at most {MAX_OBSTACLES} obstacles and {MAX_SIDE} m sides")
    walls, boxes, cylinders = [], [], []
    for i in range(tiles):
        for j in range(tiles):
            dx, dy = i * base.width, j * base.height

            def moved(point: tuple[float, float], dx: float = dx, dy: float = dy):
                return (round(point[0] + dx, 9), round(point[1] + dy, 9))

            walls += [Wall(start=moved(w.start), end=moved(w.end)) for w in base.walls]
            boxes += [Box(centre=moved(b.centre), size=b.size, angle=b.angle)
                      for b in base.boxes]
            cylinders += [Cylinder(centre=moved(c.centre), radius=c.radius)
                          for c in base.cylinders]
    default = base.name if tiles == 1 else f"{base.name}-x{tiles * tiles}"
    return Layout(name=name or default, width=base.width * tiles,
                  height=base.height * tiles, walls=walls, boxes=boxes, cylinders=cylinders)


def population_arena(base: Arena, robots: int) -> Arena:
    """The arena for `robots` robots (6 k^2) at the chapter's density, tiled from `base`."""
    tiles = tiles_for(robots)
    layout = tiled_layout(base.layout, tiles)
    return build_arena(layout.model_dump(mode="python"), f"{base.source} x {tiles * tiles}",
                       robots)


def _inline(item: dict) -> str:
    """One obstacle as an inline TOML table, numbers as `repr` writes them."""
    def value(v: object) -> str:
        return "[" + ", ".join(repr(float(x)) for x in v) + "]" if isinstance(v, tuple) \
            else repr(float(v))
    return "{ " + ", ".join(f"{k} = {value(v)}" for k, v in item.items()) + " }"


def arena_toml(layout: Layout, comment: str = "") -> str:
    """An arena file for `layout`, loadable by `load_arena`: one obstacle a line."""
    data = layout.model_dump(mode="python")
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"name = {tomli_w.dumps({'n': layout.name})[4:].strip()}",
              f"width = {float(layout.width)!r}", f"height = {float(layout.height)!r}"]
    for key in ("walls", "boxes", "cylinders"):
        if data[key]:
            lines += [f"{key} = ["] + [f"    {_inline(item)}," for item in data[key]] + ["]"]
    return "\n".join(lines) + "\n"
