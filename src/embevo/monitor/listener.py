"""The monitor's radio: a passive receiver that decodes every frame it hears."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from embevo.radio.frames import Frame, FrameError, decode


@dataclass(frozen=True)
class Heard:
    """One reception: when, the raw bytes, the frame (None if undecodable), damage."""

    time: float
    data: bytes
    frame: Frame | None
    damaged: bool


class Listener:
    """Hears every transmission; never transmits. Attach with `medium.listen(listener)`."""

    def __init__(self) -> None:
        self.heard: list[Heard] = []

    def __call__(self, data: bytes, time: float, damaged: bool) -> None:
        try:
            frame: Frame | None = decode(data)
        except FrameError:
            frame, damaged = None, True
        self.heard.append(Heard(time, bytes(data), frame, damaged))

    def __iter__(self) -> Iterator[Heard]:
        return iter(self.heard)

    def drain(self) -> list[Heard]:
        """Everything heard since the last drain, oldest first."""
        out, self.heard = self.heard, []
        return out
