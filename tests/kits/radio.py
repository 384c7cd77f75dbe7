"""A node for medium tests: it records every frame it hears, and never asks to wake."""

from __future__ import annotations


class Recorder:
    def __init__(self, node_id: int) -> None:
        self.node_id, self.got, self.wake_at = node_id, [], None

    def on_frame(self, data: bytes, now: float) -> None:
        self.got.append((now, data))

    def on_timer(self, now: float) -> None:
        pass
