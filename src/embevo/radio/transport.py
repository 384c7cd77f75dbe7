"""The one small interface between a robot and its radio (cf. httpx's transports).

A robot only ever calls `send` and `now`; frames arrive through the callback the driver
of the transport calls (`Node.on_frame`), and the robot asks to be woken with
`Node.wake_at`. The simulated medium (`radio.medium`) sits behind it; any other link
(a real radio, a message broker) is another implementation of these two methods.
"""

from __future__ import annotations

from typing import Protocol


class Transport(Protocol):
    """What a robot's communication module can do with its radio."""

    def send(self, data: bytes) -> None:
        """Put a frame on air (queued behind any frame this radio is still sending)."""

    def now(self) -> float:
        """The robot's clock, in seconds."""


class Node(Protocol):
    """Something on the radio that reacts to frames and to its own timer."""

    node_id: int

    def on_frame(self, data: bytes, now: float) -> None:
        """A frame (possibly damaged) was received."""

    def on_timer(self, now: float) -> None:
        """The time this node asked for in `wake_at` has come."""

    @property
    def wake_at(self) -> float | None:
        """When this node next wants `on_timer`, or None."""
