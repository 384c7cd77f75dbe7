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

import queue
import threading
import time
from collections.abc import Callable

from embevo.radio.link import Broker, Link
from embevo.radio.medium import SimMedium
from embevo.radio.transport import Node
from embevo.radio.wire import Answer, Cue, CueMessage, answer_topic, cue_topic

ASK_AGAIN = 0.5
"""Wall seconds after which an unanswered cue is sent again."""


class LockstepRadio:
    """A robot's radio on the simulated air: its clock is the air's, what it sends goes
    back with its answer to the cue being served."""

    def __init__(self, node_id: int, broker: Broker) -> None:
        self.node_id = node_id
        self.clock = 0.0
        self.dropped = 0
        self.inbox: queue.Queue[bytes] = queue.Queue()
        self._sent: list[bytes] = []
        self._seq = 0
        self._last: bytes | None = None
        self._lock = threading.Lock()
        self.link = Link(f"air-{node_id}", broker, [cue_topic(node_id)], self._on_message)

    def open(self, timeout: float = 10.0) -> LockstepRadio:
        self.link.open(timeout)
        return self

    def close(self) -> None:
        self.link.close()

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

    def _on_message(self, topic: str, data: bytes) -> None:
        with self._lock:
            again = self._last is not None and CueMessage.seq_of(data) == self._seq
            if again:
                self.link.publish(answer_topic(self.node_id), self._last)
        if not again:
            self.inbox.put(data)

    def _serve(self, data: bytes, node: Node, begin: Callable[[], None]) -> Cue | None:
        """Act on one cue and answer it; the cue's kind, None if it was dropped."""
        seq = CueMessage.seq_of(data)
        try:
            cue = CueMessage.unpack(data)
        except ValueError:
            cue = None
        if cue is None or seq != self._seq + 1:
            if seq != self._seq:
                self.dropped += 1
            return None
        self.clock = cue.clock
        if cue.kind == Cue.BEGIN:
            begin()
        elif cue.kind == Cue.FRAME:
            node.on_frame(cue.frame, cue.clock)
        else:
            node.on_timer(cue.clock)
        sent, self._sent = self._sent, []
        answer = Answer(seq, node.wake_at, finished_of(node), tuple(sent)).pack()
        with self._lock:
            self._seq, self._last = seq, answer
            self.link.publish(answer_topic(self.node_id), answer)
        return cue.kind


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
        cue = CueMessage(self._seq, kind, self.medium.clock, data).pack()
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
