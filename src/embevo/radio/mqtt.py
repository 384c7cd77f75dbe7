"""The radio as a topic on a real MQTT broker (paho-mqtt): the shared channel of robots
that run as separate processes.

Frames are the same bytes, with the same CRC, as on the simulated medium. The sender
enforces the link's airtime: a frame is published when its transmission would end
(`Channel.airtime` after the radio is free), so two frames of one radio never overlap and
a 1200 bit/s season takes as long as on the robots, unless `time_scale` shrinks the clock
(0.1: ten times faster than real time, every airtime and timeout alike). The robots
subscribe with MQTT 5's no-local option, so, as on the medium, no radio hears itself.
Loss and corruption can be injected on the receiving side of the link; a frame that
fails its CRC or does not parse is the robot's to drop and count (its evolutionary
control does both).

`drive` is a robot's radio loop: it hands the node its frames and wakes it at its
`wake_at`, on this radio's clock.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from embevo.radio.frames import Channel
from embevo.radio.link import Broker, Link
from embevo.radio.medium import flip_bits
from embevo.radio.transport import Node
from embevo.radio.wire import RADIO

IDLE_POLL = 0.05
"""Longest wall-clock wait of the radio loop when a node asks for no wake-up."""


@dataclass(frozen=True)
class LinkFaults:
    """What the medium does to each frame this robot receives: lost with probability
    `loss`, 1 to 3 bits flipped with probability `corruption` (caught by CRC-16)."""

    loss: float = 0.0
    corruption: float = 0.0

    def __post_init__(self) -> None:
        for name in ("loss", "corruption"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"radio {name} must be within 0..1, got {getattr(self, name)}")


@dataclass
class LinkCounters:
    """What this radio did: frames published and received, and those the injected
    faults lost or damaged (the broker coming back is counted by its link)."""

    sent: int = 0
    received: int = 0
    lost: int = 0
    damaged: int = 0


class MqttRadio:
    """One robot's radio on the broker's shared topic: a `Transport` (send, now) with an
    inbox that `drive` empties."""

    def __init__(self, node_id: int, broker: Broker, channel: Channel = Channel(),
                 time_scale: float = 1.0, faults: LinkFaults = LinkFaults(),
                 rng: np.random.Generator | None = None, topic: str = RADIO,
                 epoch: float | None = None) -> None:
        if time_scale <= 0:
            raise ValueError(f"time scale must be positive, got {time_scale}")
        self.node_id, self.broker, self.channel = node_id, broker, channel
        self.time_scale, self.faults, self.topic = time_scale, faults, topic
        self.rng = rng if rng is not None else np.random.default_rng(node_id)
        self.counters = LinkCounters()
        self.inbox: queue.Queue[tuple[bytes, float]] = queue.Queue()
        self.epoch = time.time() if epoch is None else epoch
        self._busy_until = 0.0
        self._outbox: list[tuple[float, bytes]] = []
        self._lock = threading.Lock()
        self.link = Link(f"radio-{node_id}", broker, [topic],
                         lambda topic, data: self.inbox.put((data, self.now())),
                         qos=0, no_local=True)

    def open(self, timeout: float = 10.0) -> MqttRadio:
        """Connect and subscribe; returns once the channel is heard (or raises)."""
        self.link.open(timeout)
        return self

    def close(self) -> None:
        self.link.close()

    # -- Transport -------------------------------------------------------------------

    def now(self) -> float:
        """This radio's clock in simulated seconds since `epoch` (a wall-clock time every
        robot of a run is given alike, so that their clocks agree across processes)."""
        return (time.time() - self.epoch) / self.time_scale

    def send(self, data: bytes) -> None:
        """Queue a frame behind whatever this radio is still sending; it is published
        when its airtime has passed."""
        with self._lock:
            start = max(self.now(), self._busy_until)
            self._busy_until = start + self.channel.airtime(data)
            self._outbox.append((self._busy_until, bytes(data)))

    # -- the loop's side -------------------------------------------------------------

    @property
    def next_publish(self) -> float | None:
        with self._lock:
            return self._outbox[0][0] if self._outbox else None

    def publish_due(self) -> None:
        """Publish every queued frame whose transmission has ended. A frame sent while
        the broker is away is lost, as a frame sent into noise is."""
        now = self.now()
        with self._lock:
            due = [data for end, data in self._outbox if end <= now]
            self._outbox = [(end, data) for end, data in self._outbox if end > now]
        for data in due:
            if self.link.connected.is_set():
                self.link.publish(self.topic, data, qos=0)
                self.counters.sent += 1

    def receive(self, timeout: float) -> tuple[bytes, float] | None:
        """The next frame heard within `timeout` simulated seconds, after the injected
        faults; None if none."""
        try:
            data, when = self.inbox.get(timeout=max(0.0, timeout) * self.time_scale)
        except queue.Empty:
            return None
        self.counters.received += 1
        lost, damaged = self.rng.random(2)
        if lost < self.faults.loss:
            self.counters.lost += 1
            return None
        if damaged < self.faults.corruption and data:
            self.counters.damaged += 1
            data = flip_bits(data, self.rng)
        return data, when


def drive(node: Node, radio: MqttRadio, until: Callable[[], bool], deadline: float) -> float:
    """Run `node` on `radio` until `until()` holds with nothing left to publish, or the
    radio's clock passes `deadline`; returns the clock.

    Every frame already heard is handed over, at the time it was heard, before any timer
    fires: a robot slowed down by a flood of garbage still takes a call that came in time
    as having come in time."""
    wait = 0.0
    while True:
        heard = radio.receive(wait)
        while heard is not None:
            node.on_frame(*heard)
            heard = radio.receive(0.0)
        radio.publish_due()
        now = radio.now()
        if (until() and radio.next_publish is None) or now > deadline:
            return now
        wake = node.wake_at
        if wake is not None and now >= wake:
            node.on_timer(now)
            wait = 0.0
            continue
        times = [t for t in (wake, radio.next_publish) if t is not None]
        wait = min(min(times) - now if times else IDLE_POLL / radio.time_scale,
                   deadline - now + 1e-3)
