"""The radio in lock-step: the air simulated by the world process, every robot's radio a
node on it that answers over the broker.

In lock-step a working season ignores the wall clock, and so must the mating season: a
frame that reaches a busy robot late must not change who mates. So the world process
runs the same simulated medium as a one-process run (`radio.medium`, seeded alike: same
airtime, collisions, loss, corruption and duplication), and each robot's radio is a
`RemoteNode` on it. The medium's clock stops while it waits for a robot: it *cues* the
robot (the season begins, a frame was heard, its timer came) and the robot answers with
what its radio sent meanwhile, when it next wants waking, and whether its season is
over. The robot still knows only its radio: a `LockstepRadio` is a `Transport` whose
clock is the air's.

Cues and answers carry a sequence number per robot that grows by one each cue; a cue
that comes again (the world asking again) is answered again without being acted on,
and anything else on these topics (a stale or garbage message) is dropped and counted.
A robot that answers nothing for `silence` wall seconds dies on the air, as a robot
whose battery fails does on the medium.
"""

from __future__ import annotations

import math
import queue
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

from embevo.radio.medium import SimMedium
from embevo.radio.mqtt import Broker, BrokerError, connect, nodelay
from embevo.radio.transport import Node

CUE = struct.Struct(">IBd")
"""World to robot: sequence number, kind, the air's clock; a FRAME cue is followed by the
frame's bytes."""
ANSWER = struct.Struct(">IdB")
"""Robot to world: the cue's sequence number, when the robot next wants waking (NaN for
never), whether its season is over; followed by each frame it sent as length and bytes."""
LENGTH = struct.Struct(">H")
HEARD = struct.Struct(">dB")
"""World to monitor, per transmission as it ends: its time and whether it collided;
followed by the frame's bytes (the monitor's receiver on the air)."""
HEARD_TOPIC = "embevo/air/heard"
ASK_AGAIN = 0.5
"""Wall seconds after which an unanswered cue is sent again."""


class Cue(IntEnum):
    BEGIN = 1
    FRAME = 2
    TIMER = 3


def cue_topic(robot_id: int) -> str:
    return f"embevo/robot/{robot_id}/air"


def answer_topic(robot_id: int) -> str:
    return f"embevo/robot/{robot_id}/air-answer"


@dataclass(frozen=True)
class Answer:
    """What a robot's radio did between two cues."""

    seq: int
    wake_at: float | None
    finished: bool
    sent: tuple[bytes, ...]

    def pack(self) -> bytes:
        wake = math.nan if self.wake_at is None else self.wake_at
        parts = [ANSWER.pack(self.seq, wake, self.finished)]
        parts += [LENGTH.pack(len(frame)) + frame for frame in self.sent]
        return b"".join(parts)

    @classmethod
    def unpack(cls, data: bytes) -> Answer:
        """The answer in `data`; a ValueError for anything that is not one, whole."""
        if len(data) < ANSWER.size:
            raise ValueError("too short for an answer")
        seq, wake, finished = ANSWER.unpack_from(data)
        if finished > 1 or math.isinf(wake):
            raise ValueError("not an answer")
        sent, at = [], ANSWER.size
        while at < len(data):
            if at + LENGTH.size > len(data):
                raise ValueError("a frame's length is cut")
            (n,) = LENGTH.unpack_from(data, at)
            at += LENGTH.size
            if n == 0 or at + n > len(data):
                raise ValueError("a frame is cut")
            sent.append(data[at:at + n])
            at += n
        return cls(seq, None if math.isnan(wake) else wake, bool(finished), tuple(sent))


def new_client(name: str):
    """An MQTT 5 paho client of this module's links."""
    import paho.mqtt.client as mqtt

    c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=name, protocol=mqtt.MQTTv5)
    c.reconnect_delay_set(min_delay=1, max_delay=2)
    return c


class LockstepRadio:
    """A robot's radio on the simulated air: its clock is the air's, what it sends goes
    back with its answer to the cue being served."""

    def __init__(self, node_id: int, broker: Broker) -> None:
        self.node_id, self.broker = node_id, broker
        self.clock = 0.0
        self.dropped = 0
        self.inbox: queue.Queue[bytes] = queue.Queue()
        self._sent: list[bytes] = []
        self._seq = 0
        self._last: bytes | None = None
        self._subscribed: queue.Queue[bool] = queue.Queue()
        self.client = new_client(f"embevo-air-{node_id}-{id(self):x}")
        self.client.on_connect = self._on_connect
        self.client.on_subscribe = lambda *args: self._subscribed.put(True)
        self.client.on_message = self._on_message
        self._lock = threading.Lock()

    def open(self, timeout: float = 10.0) -> LockstepRadio:
        connect(self.client, self.broker)
        try:
            self._subscribed.get(timeout=timeout)
        except queue.Empty:
            self.close()
            raise BrokerError(f"the broker at {self.broker.url} did not answer") from None
        return self

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()

    def _on_connect(self, client, userdata, flags, reason, properties) -> None:
        if not reason.is_failure:
            nodelay(client)
            client.subscribe(cue_topic(self.node_id), qos=1)

    # -- Transport -------------------------------------------------------------------

    def now(self) -> float:
        return self.clock

    def send(self, data: bytes) -> None:
        self._sent.append(bytes(data))

    # -- serving the air -------------------------------------------------------------

    def serve(self, node: Node, begin: Callable[[], None], finished: Callable[[], bool],
              idle: float) -> bool:
        """Answer the world's cues for one mating season: `begin` at its BEGIN, the node's
        own handlers for its frames and timer; True once the season is over for this
        robot, False when the world says nothing for `idle` s. A cue that comes again
        later is answered again by the network thread."""
        begun = False
        while not (begun and finished()):
            try:
                data = self.inbox.get(timeout=idle)
            except queue.Empty:
                return False
            begun |= self._serve(data, node, begin) == Cue.BEGIN
        return True

    def _on_message(self, client, userdata, message) -> None:
        data = bytes(message.payload)
        with self._lock:
            again = (self._last is not None and len(data) >= CUE.size
                     and CUE.unpack_from(data)[0] == self._seq)
            if again:
                client.publish(answer_topic(self.node_id), self._last, qos=1)
        if not again:
            self.inbox.put(data)

    def _serve(self, data: bytes, node: Node, begin: Callable[[], None]) -> Cue | None:
        """Act on one cue and answer it; the cue's kind, None if it was dropped."""
        if len(data) < CUE.size:
            self.dropped += 1
            return None
        seq, kind, clock = CUE.unpack_from(data)
        valid = kind in set(Cue) and math.isfinite(clock) and (
            len(data) > CUE.size if kind == Cue.FRAME else len(data) == CUE.size)
        if seq != self._seq + 1 or not valid:
            if seq != self._seq:
                self.dropped += 1
            return None
        self.clock = clock
        if kind == Cue.BEGIN:
            begin()
        elif kind == Cue.FRAME:
            node.on_frame(data[CUE.size:], clock)
        else:
            node.on_timer(clock)
        sent, self._sent = self._sent, []
        answer = Answer(seq, node.wake_at, finished_of(node), tuple(sent)).pack()
        with self._lock:
            self._seq, self._last = seq, answer
            self.client.publish(answer_topic(self.node_id), answer, qos=1)
        return Cue(kind)


def finished_of(node: Node) -> bool:
    """Whether a node's mating season is over (a node that cannot say is never done)."""
    return bool(getattr(node, "finished", False))


class RemoteNode:
    """A robot's radio as a node of the world's medium: every handler the medium calls is
    a cue the robot answers before the air's clock moves on."""

    def __init__(self, node_id: int, medium: SimMedium, publish: Callable[[str, bytes], None],
                 answers: Callable[[int, float], bytes | None], silence: float,
                 on_death: Callable[[int], None]) -> None:
        self.node_id, self.medium = node_id, medium
        self._publish, self._answers = publish, answers
        self.silence, self.on_death = silence, on_death
        self.dropped = 0
        self._seq = 0
        self._wake: float | None = None
        self._finished = True

    @property
    def wake_at(self) -> float | None:
        return self._wake

    @property
    def finished(self) -> bool:
        return self._finished

    def begin(self) -> None:
        """The mating season begins for this robot."""
        self._finished = False
        self._cue(Cue.BEGIN, b"")

    def on_frame(self, data: bytes, now: float) -> None:
        if not self._finished:  # a robot back at work only counts what it hears
            self._cue(Cue.FRAME, data)

    def on_timer(self, now: float) -> None:
        if not self._finished:
            self._cue(Cue.TIMER, b"")

    def _cue(self, kind: Cue, data: bytes) -> None:
        self._seq += 1
        cue = CUE.pack(self._seq, kind, self.medium.clock) + data
        deadline = time.monotonic() + self.silence
        while time.monotonic() < deadline:
            self._publish(cue_topic(self.node_id), cue)
            asked = time.monotonic()
            while (wait := min(asked + ASK_AGAIN, deadline) - time.monotonic()) > 0:
                raw = self._answers(self.node_id, wait)
                if raw is None:
                    continue
                try:
                    answer = Answer.unpack(raw)
                except ValueError:
                    self.dropped += 1
                    continue
                if answer.seq != self._seq:
                    self.dropped += 1
                    continue
                self._wake, self._finished = answer.wake_at, answer.finished
                for frame in answer.sent:
                    self.medium.transmit(self.node_id, frame)
                return
        self._wake, self._finished = None, True
        self.medium.kill(self.node_id)
        self.on_death(self.node_id)
