"""A simulated shared radio medium with its own clock (section 3: 418 MHz AM, 1.2 kbit/s).

By default every node hears every other node, as in the chapter's arena. With a `range`
(metres) and the nodes' positions (`place`), a frame reaches only the nodes within range
of its sender, so senders out of each other's range share the air. A frame occupies the
channel for its airtime on the link's `Channel` (bit rate, bits a byte with start and
stop bits). A reception is lost to a collision when the receiver also hears another
transmission that overlaps it in time, or is itself transmitting (half-duplex): with
every node in range of every other, two overlapping frames are lost to everyone; with a
range, two senders that cannot hear each other both get through to their own
neighbours, and a receiver between them (the hidden terminal) hears neither. With
`carrier_sense`, a radio that hears the channel busy when its frame is due defers it
until the channel is free, plus a random back-off of up to `backoff` seconds.
Each reception is independently lost with probability `loss`, damaged with probability
`corruption` (1 to 3 bits flipped, which CRC-16 always catches), and delivered twice
with probability `duplication`. Dead nodes neither send nor hear. Everything random
comes from the generator given.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from embevo.radio.airspace import Airspace
from embevo.radio.frames import Channel
from embevo.radio.transport import Node


@dataclass(frozen=True)
class MediumConfig:
    """How the simulated radio behaves; rates are per frame and receiver."""

    channel: Channel = Channel()
    loss: float = 0.0
    corruption: float = 0.0
    duplication: float = 0.0
    duplicate_delay: float = 0.005
    range: float | None = None
    carrier_sense: bool = False
    backoff: float = 0.02

    def __post_init__(self) -> None:
        for name in ("loss", "corruption", "duplication"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"radio {name} must be within 0..1, got {value}")
        if self.range is not None and not (self.range > 0 and math.isfinite(self.range)):
            raise ValueError(f"radio range must be a positive number of metres, got "
                             f"{self.range}")
        if not self.backoff >= 0:
            raise ValueError(f"radio back-off must be at least 0 s, got {self.backoff}")


@dataclass
class Transmission:
    """A frame on air; `lost_at` the nodes to which a collision loses it."""

    sender: int
    data: bytes
    start: float
    end: float
    collided: bool = False
    lost_at: set[int] = field(default_factory=set)


@dataclass
class MediumStats:
    """What happened on air: frames sent, collided, lost, damaged, duplicated."""

    sent: int = 0
    collided: int = 0
    lost: int = 0
    damaged: int = 0
    duplicated: int = 0
    deferred: int = 0
    log: list[Transmission] = field(default_factory=list)


class SimPort:
    """A node's transport on the simulated medium."""

    def __init__(self, medium: SimMedium, node_id: int) -> None:
        self._medium, self.node_id = medium, node_id

    def send(self, data: bytes) -> None:
        self._medium.transmit(self.node_id, bytes(data))

    def now(self) -> float:
        return self._medium.clock


Listener = Callable[[bytes, float, bool], None]

ACTION = -1
"""An event that is an action to call, not a node's timer. A timer is (when, order, node,
wake): numbers only, so the garbage collector stops tracking it. With a thousand robots
every reception moves a timer, and a closure a timer made the collector's full passes
(over every robot's state) half a season's wall time."""


class SimMedium:
    """The shared channel and the event loop that drives every node attached to it."""

    def __init__(self, config: MediumConfig, rng: np.random.Generator, start: float = 0.0):
        self.config, self.rng = config, rng
        self.clock = start
        self.stats = MediumStats()
        self._nodes: dict[int, Node] = {}
        self._ids: tuple[int, ...] = ()
        self._dead: dict[int, float] = {}
        self._listeners: list[Listener] = []
        self._events: list[tuple[float, int, int, float | Callable[[], None]]] = []
        self._order = itertools.count()
        self._busy_until: dict[int, float] = {}
        self._air = Airspace(config.range, self._position)
        self._timers: dict[int, float | None] = {}
        self._pending = 0
        self._positions: dict[int, tuple[float, float]] = {}
        self._in_range: dict[int, frozenset[int]] = {}
        self._places: tuple[np.ndarray, np.ndarray] | None = None

    def place(self, positions: Mapping[int, tuple[float, float]]) -> None:
        """Where each node is (metres) for the frames to come: with a range, who hears
        whom. Nodes keep their places until placed again."""
        self._positions.update({int(k): (float(x), float(y)) for k, (x, y) in
                                positions.items()})
        self._in_range.clear()
        self._places = None

    def in_range(self, sender: int) -> frozenset[int]:
        """The nodes within radio range of `sender` (every other node without a range),
        worked out once per placing."""
        found = self._in_range.get(sender)
        if found is None:
            found = frozenset(self._neighbours(sender))
            self._in_range[sender] = found
        return found

    def _neighbours(self, sender: int) -> tuple[int, ...]:
        limit = self.config.range
        if limit is None:
            return tuple(n for n in self._ids if n != sender)
        if self._places is None:
            missing = [n for n in self._ids if n not in self._positions]
            if missing:
                raise RuntimeError(f"radio range set but node {missing[0]} was never placed")
            self._places = (np.array(self._ids, dtype=np.int64),
                            np.array([self._positions[n] for n in self._ids]))
        ids, places = self._places
        near = ((places - np.array(self._position(sender))) ** 2).sum(axis=1) <= limit * limit
        return tuple(int(n) for n in ids[near] if n != sender)

    def _position(self, node: int) -> tuple[float, float]:
        found = self._positions.get(node)
        if found is None:
            raise RuntimeError(f"radio range set but node {node} was never placed")
        return found

    def attach(self, node: Node) -> None:
        """Put `node` on the channel; it is woken by its own `wake_at`."""
        self._nodes[node.node_id] = node
        self._ids = tuple(sorted(self._nodes))
        self._in_range.clear()
        self._places = None
        self._rearm(node.node_id)

    def wake(self, node_id: int) -> None:
        """Re-read `node_id`'s `wake_at` after it was driven from outside the loop."""
        self._rearm(node_id)

    def advance(self, seconds: float) -> None:
        """Let `seconds` pass with nothing on air (a working season)."""
        self.clock += seconds

    def settle(self) -> None:
        """Drop what a finished season leaves behind: stale timers, the transmission log
        and the counters (the monitor has heard it all)."""
        self._events.clear()
        self._timers.clear()
        self._air.clear()
        self.stats = MediumStats()

    def state(self) -> dict:
        """The medium between seasons as plain data: clock, random stream, the dead and
        when each radio is free again (nothing is on air or scheduled after `settle`)."""
        if self._events or self._pending:
            raise RuntimeError("medium state asked for while frames are on air")
        return {"clock": self.clock, "rng": self.rng.bit_generator.state,
                "dead": sorted(self._dead.items()), "busy": sorted(self._busy_until.items())}

    def restore(self, state: dict) -> None:
        """Take back what `state()` gave."""
        self.clock = float(state["clock"])
        self.rng.bit_generator.state = state["rng"]
        self._dead = {int(k): float(v) for k, v in state["dead"]}
        self._busy_until = {int(k): float(v) for k, v in state["busy"]}

    def port(self, node_id: int) -> SimPort:
        return SimPort(self, node_id)

    def listen(self, listener: Listener) -> None:
        """A passive receiver (the monitor) that hears every transmission, lossless:
        listener(bytes, reception time, damaged by a collision)."""
        self._listeners.append(listener)

    def kill(self, node_id: int, at: float | None = None) -> None:
        """Node `node_id` dies at time `at` (now by default): silent and deaf from then."""
        self._dead[node_id] = self.clock if at is None else at

    def alive(self, node_id: int, when: float | None = None) -> bool:
        if node_id not in self._dead:
            return True
        return (self.clock if when is None else when) < self._dead[node_id]

    def schedule(self, when: float, action: Callable[[], None]) -> None:
        heapq.heappush(self._events, (when, next(self._order), ACTION, action))

    def transmit(self, sender: int, data: bytes) -> None:
        if not self.alive(sender):
            return
        start = max(self.clock, self._busy_until.get(sender, self.clock))
        end = start + self.config.channel.airtime(data)
        self._busy_until[sender] = end
        self._pending += 1
        self.schedule(start, lambda: self._begin(Transmission(sender, data, start, end)))

    def _begin(self, tx: Transmission) -> None:
        if not self.alive(tx.sender):
            self._pending -= 1
            return
        on_air = self._air.meeting(tx, tx.start)
        if self.config.carrier_sense and self._defer(tx, on_air):
            return
        for other in on_air:
            self._overlap(other, tx)
            self._overlap(tx, other)
        self._air.add(tx)
        self.stats.sent += 1
        self.stats.log.append(tx)
        self.schedule(tx.end, lambda: self._end(tx))

    def _defer(self, tx: Transmission, on_air: list[Transmission]) -> bool:
        """Carrier sense: if the sender hears a frame on air, its own waits until the
        channel is free plus a random back-off (then it listens again)."""
        hears = self.in_range(tx.sender)
        busy = [other.end for other in on_air if other.sender in hears]
        if not busy:
            return False
        self.stats.deferred += 1
        start = max(busy) + self.config.backoff * float(self.rng.random())
        airtime = tx.end - tx.start
        tx.start, tx.end = start, start + airtime
        self._busy_until[tx.sender] = max(self._busy_until.get(tx.sender, 0.0), tx.end)
        self.schedule(start, lambda: self._begin(tx))
        return True

    def _overlap(self, tx: Transmission, other: Transmission) -> None:
        """`other` overlaps `tx`: tx is lost to every node that hears other's sender, and
        to other's sender itself, which is transmitting."""
        tx.lost_at.add(other.sender)
        tx.lost_at.update(self.in_range(other.sender))

    def _end(self, tx: Transmission) -> None:
        self._pending -= 1
        receivers = sorted(self.in_range(tx.sender))
        tx.collided = any(n in tx.lost_at for n in receivers)
        if tx.collided:
            self.stats.collided += 1
        for listener in self._listeners:
            listener(tx.data, tx.end, tx.collided)
        for node_id in receivers:
            if not self.alive(node_id, tx.end):
                continue
            if node_id in tx.lost_at:
                self.stats.lost += 1
                continue
            self._receive(node_id, tx)

    def _receive(self, node_id: int, tx: Transmission) -> None:
        c = self.config
        lost, damaged, twice = self.rng.random(3).tolist()
        if lost < c.loss:
            self.stats.lost += 1
            return
        data = tx.data
        if damaged < c.corruption:
            self.stats.damaged += 1
            data = flip_bits(data, self.rng)
        self._deliver(node_id, data)
        if twice < c.duplication:
            self.stats.duplicated += 1
            self.schedule(self.clock + c.duplicate_delay, lambda: self._deliver(node_id, data))

    def _deliver(self, node_id: int, data: bytes) -> None:
        if self.alive(node_id):
            self._nodes[node_id].on_frame(data, self.clock)
            self._rearm(node_id)

    def _rearm(self, node_id: int) -> None:
        wake = self._nodes[node_id].wake_at
        if wake is None or self._timers.get(node_id) == wake:
            return
        self._timers[node_id] = wake
        heapq.heappush(self._events, (max(wake, self.clock), next(self._order), node_id, wake))

    def _fire(self, node_id: int, wake: float) -> None:
        if self._timers.get(node_id) != wake or not self.alive(node_id):
            return
        self._timers[node_id] = None
        self._nodes[node_id].on_timer(self.clock)
        self._rearm(node_id)

    def run(self, until: Callable[[], bool], deadline: float) -> float:
        """Process events until `until()` holds and nothing is left on air, or the clock
        passes `deadline`."""
        while self._events and (self._pending > 0 or not until()):
            when, _, node_id, what = heapq.heappop(self._events)
            if when > deadline:
                heapq.heappush(self._events, (when, next(self._order), node_id, what))
                break
            self.clock = max(self.clock, when)
            if node_id == ACTION:
                what()
            else:
                self._fire(node_id, what)
        return self.clock


def flip_bits(data: bytes, rng: np.random.Generator) -> bytes:
    """`data` with 1 to 3 distinct random bits flipped (a short noise burst)."""
    bits = np.unpackbits(np.frombuffer(data, dtype=np.uint8))
    where = rng.choice(len(bits), size=int(rng.integers(1, 4)), replace=False)
    bits[where] ^= 1
    return np.packbits(bits).tobytes()
