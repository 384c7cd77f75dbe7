"""Process mode's wire protocol: every topic on the broker and the bytes each carries.

A robot process hears its senses and the world's events and answers with motor
commands and status reports; in lock-step its radio is also cued by the world's
simulated air and answers what it sent. The world tells the monitor what the air
carried and how each season went. Every binary message is a big-endian `struct`, packed
and unpacked here and nowhere else; a message that does not unpack whole is a
ValueError, for its receiver to drop and count. (The radio frames themselves are
`radio.frames`; the birth record a robot process starts from is `radio.birth`.)
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from enum import IntEnum

ROOT = "embevo"
RADIO = f"{ROOT}/radio"
"""The shared channel of real-time mode: every robot's radio publishes and subscribes here."""
EVENTS = f"{ROOT}/world/events"
"""The world's announcements to every process: the run's end (JSON)."""
SEASON = f"{ROOT}/world/season"
"""World to monitor, after each working season: what the bodies did (JSON)."""
MATING = f"{ROOT}/world/mating"
"""World to monitor, after each lock-step mating season: the air's counts (JSON)."""
HEARD_TOPIC = f"{ROOT}/air/heard"
"""World to monitor, each transmission on the lock-step air as it ends (`Heard`)."""
MONITOR_STATUS = f"{ROOT}/monitor/status"
"""The monitor's retained `ready` (JSON); emptied when it stops."""
ANY_STATUS = f"{ROOT}/robot/+/status"
"""Every robot's status reports (JSON: `ready`, then `mated` after each mating season)."""


def robot_topic(robot_id: int, kind: str) -> str:
    """A robot's own topic: `senses`, `motors`, `status`, `air` (cues) or `air-answer`."""
    return f"{ROOT}/robot/{robot_id}/{kind}"


def senses_topic(robot_id: int) -> str:
    return robot_topic(robot_id, "senses")


def motors_topic(robot_id: int) -> str:
    return robot_topic(robot_id, "motors")


def status_topic(robot_id: int) -> str:
    return robot_topic(robot_id, "status")


def cue_topic(robot_id: int) -> str:
    return robot_topic(robot_id, "air")


def answer_topic(robot_id: int) -> str:
    return robot_topic(robot_id, "air-answer")


def robot_of(topic: str, kind: str) -> int | None:
    """The robot whose `kind` topic this is; None for any other topic."""
    parts = topic.split("/")
    if len(parts) != 4 or parts[0] != ROOT or parts[1] != "robot" or parts[3] != kind:
        return None
    return int(parts[2]) if parts[2].isdecimal() else None


NONE = 0xFF
"""The executed command before the first control period."""
_SENSES = struct.Struct(">IHBBBd")
_MOTORS = struct.Struct(">IB")


@dataclass(frozen=True)
class Senses:
    """World to robot, each control period: the step, the 16-line sensor code, the command
    the motors executed in the last period (NONE before the first), whether the bumper hit
    something then, whether the working season is over and (then) the wall-clock time its
    mating season begins."""

    step: int
    code: int
    executed: int
    collided: bool
    last: bool
    mating_at: float

    def pack(self) -> bytes:
        return _SENSES.pack(self.step, self.code, self.executed, self.collided, self.last,
                            self.mating_at)

    @classmethod
    def unpack(cls, data: bytes) -> Senses:
        step, code, executed, collided, last, at = _unpack(_SENSES, data, "senses")
        if collided > 1 or last > 1 or not math.isfinite(at):
            raise ValueError("not a senses message")
        return cls(step, code, executed, bool(collided), bool(last), at)


@dataclass(frozen=True)
class Motors:
    """Robot to world: the step it answers and its navigation command."""

    step: int
    command: int

    def pack(self) -> bytes:
        return _MOTORS.pack(self.step, self.command)

    @classmethod
    def unpack(cls, data: bytes) -> Motors:
        return cls(*_unpack(_MOTORS, data, "motors"))


_HEARD = struct.Struct(">dB")


@dataclass(frozen=True)
class Heard:
    """A transmission on the lock-step air as it ended: its time, whether it collided,
    and its bytes (the monitor's receiver)."""

    time: float
    collided: bool
    frame: bytes

    def pack(self) -> bytes:
        return _HEARD.pack(self.time, self.collided) + self.frame

    @classmethod
    def unpack(cls, data: bytes) -> Heard:
        if len(data) <= _HEARD.size:
            raise ValueError("too short for a heard frame")
        when, collided = _HEARD.unpack_from(data)
        if collided > 1 or not math.isfinite(when):
            raise ValueError("not a heard frame")
        return cls(when, bool(collided), data[_HEARD.size:])


class Cue(IntEnum):
    """What the world's air tells a robot's radio: its mating season begins, a frame was
    heard, its timer came."""

    BEGIN = 1
    FRAME = 2
    TIMER = 3


_CUE = struct.Struct(">IBd")
_ANSWER = struct.Struct(">IdB")
_LENGTH = struct.Struct(">H")


@dataclass(frozen=True)
class CueMessage:
    """World to robot on the air: the cue's sequence number (one more each cue), its kind,
    the air's clock, and for a FRAME cue the frame's bytes."""

    seq: int
    kind: Cue
    clock: float
    frame: bytes = b""

    def pack(self) -> bytes:
        return _CUE.pack(self.seq, self.kind, self.clock) + self.frame

    @classmethod
    def unpack(cls, data: bytes) -> CueMessage:
        if len(data) < _CUE.size:
            raise ValueError("too short for a cue")
        seq, kind, clock = _CUE.unpack_from(data)
        frame = data[_CUE.size:]
        if kind not in set(Cue) or not math.isfinite(clock) or (
                bool(frame) != (kind == Cue.FRAME)):
            raise ValueError("not a cue")
        return cls(seq, Cue(kind), clock, frame)

    @staticmethod
    def seq_of(data: bytes) -> int | None:
        """The sequence number a message on a cue topic starts with; None if too short."""
        return _CUE.unpack_from(data)[0] if len(data) >= _CUE.size else None


@dataclass(frozen=True)
class Answer:
    """Robot to world on the air: what its radio did between two cues (the cue's sequence
    number, when it next wants waking, whether its season is over, each frame it sent)."""

    seq: int
    wake_at: float | None
    finished: bool
    sent: tuple[bytes, ...]

    def pack(self) -> bytes:
        wake = math.nan if self.wake_at is None else self.wake_at
        parts = [_ANSWER.pack(self.seq, wake, self.finished)]
        parts += [_LENGTH.pack(len(frame)) + frame for frame in self.sent]
        return b"".join(parts)

    @classmethod
    def unpack(cls, data: bytes) -> Answer:
        """The answer in `data`; a ValueError for anything that is not one, whole."""
        if len(data) < _ANSWER.size:
            raise ValueError("too short for an answer")
        seq, wake, finished = _ANSWER.unpack_from(data)
        if finished > 1 or math.isinf(wake):
            raise ValueError("not an answer")
        sent, at = [], _ANSWER.size
        while at < len(data):
            if at + _LENGTH.size > len(data):
                raise ValueError("a frame's length is cut")
            (n,) = _LENGTH.unpack_from(data, at)
            at += _LENGTH.size
            if n == 0 or at + n > len(data):
                raise ValueError("a frame is cut")
            sent.append(data[at:at + n])
            at += n
        return cls(seq, None if math.isnan(wake) else wake, bool(finished), tuple(sent))


def _unpack(layout: struct.Struct, data: bytes, name: str) -> tuple:
    if len(data) != layout.size:
        raise ValueError(f"a {name} message is {layout.size} bytes, got {len(data)}")
    return layout.unpack(data)


def report_of(topic: str, payload: bytes) -> tuple[int, dict] | None:
    """(robot id, report) of a message on a robot's status topic; None for anything else
    (another topic, or a payload that is not a JSON object)."""
    robot = robot_of(topic, "status")
    if robot is None:
        return None
    try:
        report = json.loads(payload)
    except (ValueError, TypeError):
        return None
    return (robot, report) if isinstance(report, dict) else None
