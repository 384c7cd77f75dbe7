"""The frames on air, and which of them a new frame can meet.

Without a range every frame meets every other frame that overlaps it in time: a list.
With a range R, frame b can take frame a from a receiver only if some node hears both
senders (or a's sender hears b's), so only if the senders are at most 2 R apart: frames
are filed by their sender's cell on a grid of side 2 R, and a new frame looks at its own
cell and the eight around it. Among ten thousand robots calling in one window a frame
then looks at a handful of frames instead of the thousand or more on air at once, and
the medium's outcomes are those of looking at all of them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

CELL_SLACK = 1e-9
"""The grid's cells are this much (relative) wider than 2 R, beyond any rounding."""


class OnAir(Protocol):
    sender: int
    end: float


class Airspace:
    """The frames on air until their end; `place(sender)` is where a sender is (m), asked
    only with a range."""

    def __init__(self, reach: float | None, place: Callable[[int], tuple[float, float]]):
        self._side = None if reach is None else 2.0 * reach * (1.0 + CELL_SLACK)
        self._place = place
        self._cells: dict[tuple[int, int], list[OnAir]] = {}

    def _cell(self, sender: int) -> tuple[int, int]:
        if self._side is None:
            return (0, 0)
        x, y = self._place(sender)
        return (math.floor(x / self._side), math.floor(y / self._side))

    def meeting(self, frame: OnAir, start: float) -> list[OnAir]:
        """The frames still on air at `start` (ending after it) whose senders may share a
        receiver with `frame`'s; frames that ended are dropped."""
        cx, cy = self._cell(frame.sender)
        around = ((cx, cy),) if self._side is None else [
            (cx + i, cy + j) for i in (-1, 0, 1) for j in (-1, 0, 1)]
        found: list[OnAir] = []
        for cell in around:
            frames = self._cells.get(cell)
            if not frames:
                continue
            live = [other for other in frames if other.end > start]
            if len(live) != len(frames):
                self._cells[cell] = live
            found += live
        return found

    def add(self, frame: OnAir) -> None:
        """`frame` is on air from now until its end."""
        self._cells.setdefault(self._cell(frame.sender), []).append(frame)

    def clear(self) -> None:
        self._cells.clear()
