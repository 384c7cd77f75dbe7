"""One client of process mode on the MQTT broker (paho-mqtt): where the broker is, and the
link every process opens to it.

Every process of a process run (each robot's radio and body, the world, the monitor)
talks to the broker through a `Link`: it subscribes to its topics again on every
connect (the broker may restart mid-run and forget them), counts as open only once the
broker has taken those subscriptions, sends without Nagle's delay, and hands each message
to one callback on paho's network thread.
"""

from __future__ import annotations

import contextlib
import os
import queue
import socket
import threading
import urllib.parse
from collections.abc import Callable, Sequence
from dataclasses import dataclass

KEEPALIVE = 10
"""Seconds of silence after which client and broker ping each other."""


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


class Link:
    """A process's MQTT 5 client: subscribed to `topics` (at `qos`; `no_local`: never
    hearing its own messages) on every connect, each message handed to
    `on_message(topic, payload)`."""

    def __init__(self, name: str, broker: Broker, topics: Sequence[str],
                 on_message: Callable[[str, bytes], None], qos: int = 1,
                 no_local: bool = False) -> None:
        import paho.mqtt.client as mqtt

        self.broker, self.topics, self.qos, self.no_local = broker, tuple(topics), qos, no_local
        self.reconnects = 0
        self.connected = threading.Event()
        """Set while the broker holds this link's subscriptions."""
        self._on_message = on_message
        self._ever_connected = False
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2,
                                  client_id=f"embevo-{name}-{os.getpid()}-{id(self):x}",
                                  protocol=mqtt.MQTTv5)
        self.client.reconnect_delay_set(min_delay=1, max_delay=2)
        self.client.on_connect = self._connected
        self.client.on_subscribe = self._subscribed
        self.client.on_disconnect = lambda *args: self.connected.clear()
        self.client.on_message = lambda client, userdata, m: self._on_message(
            m.topic, bytes(m.payload))

    def open(self, timeout: float = 10.0) -> Link:
        """Connect and subscribe; returns once the broker has taken the subscriptions, a
        BrokerError naming the broker if it does not within `timeout` s."""
        try:
            self.client.connect(self.broker.host, self.broker.port, keepalive=KEEPALIVE)
        except OSError as error:
            raise BrokerError(f"no broker at {self.broker.url}: "
                              f"{error.strerror or error}") from None
        nodelay(self.client)
        self.client.loop_start()
        if not self.topics:
            self.connected.set()
        if not self.connected.wait(timeout):
            self.close()
            raise BrokerError(f"the broker at {self.broker.url} did not answer in {timeout:g} s")
        return self

    def publish(self, topic: str, payload: bytes | str, qos: int = 1, retain: bool = False):
        """Send a message (paho's MQTTMessageInfo, to wait for it if need be)."""
        return self.client.publish(topic, payload, qos=qos, retain=retain)

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()

    def _connected(self, client, userdata, flags, reason, properties) -> None:
        from paho.mqtt.subscribeoptions import SubscribeOptions

        if reason.is_failure:
            return
        nodelay(client)
        if self._ever_connected:
            self.reconnects += 1
        self._ever_connected = True
        if self.topics:
            options = SubscribeOptions(qos=self.qos, noLocal=self.no_local)
            client.subscribe([(topic, options) for topic in self.topics])

    def _subscribed(self, client, userdata, mid, reasons, properties) -> None:
        if not any(reason.is_failure for reason in reasons):
            self.connected.set()


class Inbox:
    """Messages of a link's topics as (topic, payload), in order; the topics `apart` (a
    robot's answers on the air) each in a queue of their own."""

    def __init__(self, topics: Sequence[str], apart: Sequence[str] = ()) -> None:
        self.topics = (*topics, *apart)
        self.queue: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self.apart: dict[str, queue.Queue[bytes]] = {t: queue.Queue() for t in apart}

    def put(self, topic: str, payload: bytes) -> None:
        """A link's `on_message`."""
        apart = self.apart.get(topic)
        if apart is not None:
            apart.put(payload)
        else:
            self.queue.put((topic, payload))

    def get(self, timeout: float) -> tuple[str, bytes] | None:
        try:
            return self.queue.get(timeout=max(0.0, timeout))
        except queue.Empty:
            return None

    def get_apart(self, topic: str, timeout: float) -> bytes | None:
        """The next message of a topic kept apart."""
        try:
            return self.apart[topic].get(timeout=max(0.0, timeout))
        except queue.Empty:
            return None


def nodelay(client) -> None:
    """No Nagle on the client's socket: a frame is a few bytes, and waiting to batch them
    would delay each by tens of milliseconds, more than a slot's margin."""
    sock = client.socket()
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


def probe(broker: Broker, timeout: float = 5.0) -> None:
    """A BrokerError, one line, unless an MQTT broker at `broker` accepts a connection
    within `timeout` seconds (a listener that never speaks MQTT included)."""
    import paho.mqtt.client as mqtt

    answered = threading.Event()
    client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
    client.on_connect = lambda c, u, f, reason, p: (not reason.is_failure) and answered.set()
    try:
        client.connect_async(broker.host, broker.port, keepalive=KEEPALIVE)
        client.loop_start()
        if not answered.wait(timeout):
            raise BrokerError(f"no MQTT broker answered at {broker.url} within {timeout:g} s")
    finally:
        client.disconnect()
        client.loop_stop()
