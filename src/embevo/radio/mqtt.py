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

import contextlib
import queue
import socket
import threading
import time
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from embevo.radio.frames import Channel
from embevo.radio.medium import flip_bits
from embevo.radio.transport import Node

TOPIC = "embevo/radio"
"""The shared channel: every robot publishes and subscribes here."""
IDLE_POLL = 0.05
"""Longest wall-clock wait of the radio loop when a node asks for no wake-up."""


class BrokerError(ValueError):
    """A broker address that cannot be used; the message is one line."""


@dataclass(frozen=True)
class Broker:
    """Where the broker listens."""

    host: str = "127.0.0.1"
    port: int = 1883

    @classmethod
    def parse(cls, url: str) -> Broker:
        """`mqtt://HOST:PORT` (or `HOST:PORT`) as a Broker; anything else is a BrokerError."""
        expected = f"broker {url!r}: expected mqtt://HOST:PORT (port 1..65535)"
        try:
            parsed = urllib.parse.urlsplit(url if "://" in url else f"mqtt://{url}")
            port = 1883 if parsed.port is None else parsed.port
        except ValueError:
            raise BrokerError(expected) from None
        if parsed.username is not None or parsed.password is not None:
            raise BrokerError(f"broker {url!r}: a user name or password in the address is not "
                              "supported (embevo talks to a broker without credentials)")
        if parsed.scheme != "mqtt" or not parsed.hostname or not 0 < port < 65536 \
                or parsed.path not in ("", "/") or parsed.query or parsed.fragment:
            raise BrokerError(expected)
        return cls(parsed.hostname, port)

    @property
    def url(self) -> str:
        return f"mqtt://{self.host}:{self.port}"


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
    faults lost or damaged; `reconnects` counts the broker coming back."""

    sent: int = 0
    received: int = 0
    lost: int = 0
    damaged: int = 0
    reconnects: int = 0


class MqttRadio:
    """One robot's radio on the broker's shared topic: a `Transport` (send, now) with an
    inbox that `drive` empties."""

    def __init__(self, node_id: int, broker: Broker, channel: Channel = Channel(),
                 time_scale: float = 1.0, faults: LinkFaults = LinkFaults(),
                 rng: np.random.Generator | None = None, topic: str = TOPIC,
                 epoch: float | None = None) -> None:
        if time_scale <= 0:
            raise ValueError(f"time scale must be positive, got {time_scale}")
        import paho.mqtt.client as mqtt

        self.node_id, self.broker, self.channel = node_id, broker, channel
        self.time_scale, self.faults, self.topic = time_scale, faults, topic
        self.rng = rng if rng is not None else np.random.default_rng(node_id)
        self.counters = LinkCounters()
        self.inbox: queue.Queue[tuple[bytes, float]] = queue.Queue()
        self.epoch = time.time() if epoch is None else epoch
        self._busy_until = 0.0
        self._outbox: list[tuple[float, bytes]] = []
        self._lock = threading.Lock()
        self.connected = threading.Event()
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2,
                                  client_id=f"embevo-radio-{node_id}-{id(self):x}",
                                  protocol=mqtt.MQTTv5)
        self.client.on_connect = self._on_connect
        self.client.on_disconnect = self._on_disconnect
        self.client.on_message = self._on_message
        self.client.on_subscribe = self._on_subscribe
        self.client.reconnect_delay_set(min_delay=1, max_delay=2)
        self._ever_connected = False

    # -- the link --------------------------------------------------------------------

    def open(self, timeout: float = 10.0) -> MqttRadio:
        """Connect and subscribe; returns once the channel is heard (or raises)."""
        connect(self.client, self.broker)
        if not self.connected.wait(timeout):
            self.close()
            raise BrokerError(f"the broker at {self.broker.url} did not answer in {timeout} s")
        return self

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()

    def _on_connect(self, client, userdata, flags, reason, properties) -> None:
        from paho.mqtt.subscribeoptions import SubscribeOptions

        if reason.is_failure:
            return
        nodelay(client)
        client.subscribe(self.topic, options=SubscribeOptions(qos=0, noLocal=True))
        if self._ever_connected:
            self.counters.reconnects += 1
        self._ever_connected = True

    def _on_subscribe(self, client, userdata, mid, reasons, properties) -> None:
        if not any(reason.is_failure for reason in reasons):
            self.connected.set()  # the channel is heard from now on

    def _on_disconnect(self, client, userdata, flags, reason, properties) -> None:
        self.connected.clear()

    def _on_message(self, client, userdata, message) -> None:
        self.inbox.put((bytes(message.payload), self.now()))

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
            if self.connected.is_set():
                self.client.publish(self.topic, data, qos=0)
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


def nodelay(client) -> None:
    """No Nagle on the client's socket: a frame is a few bytes, and waiting to batch them
    would delay each by tens of milliseconds, more than a slot's margin."""
    sock = client.socket()
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


def connect(client, broker: Broker) -> None:
    """Connect `client` to `broker` (no Nagle) and start its network loop; a BrokerError
    naming the broker when nothing answers there."""
    try:
        client.connect(broker.host, broker.port, keepalive=10)
        nodelay(client)
    except OSError as error:
        raise BrokerError(f"no broker at {broker.url}: {error.strerror or error}") from None
    client.loop_start()


def probe(broker: Broker, timeout: float = 5.0) -> None:
    """A BrokerError, one line, unless an MQTT broker at `broker` accepts a connection
    within `timeout` seconds (a listener that never speaks MQTT included)."""
    import paho.mqtt.client as mqtt

    answered = threading.Event()
    client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
    client.on_connect = lambda c, u, f, reason, p: (not reason.is_failure) and answered.set()
    try:
        client.connect_async(broker.host, broker.port, keepalive=10)
        client.loop_start()
        if not answered.wait(timeout):
            raise BrokerError(f"no MQTT broker answered at {broker.url} within {timeout:g} s")
    finally:
        client.disconnect()
        client.loop_stop()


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
