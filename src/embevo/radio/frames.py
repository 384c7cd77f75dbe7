"""Radio frames and their codec.

On air a frame is: type (1 byte), source (1), sequence number (2), payload length (2),
payload, CRC-16/CCITT-FALSE over everything before it (2); integers big-endian.
Chromosomes travel packed eight bits to a byte after a 2-byte bit count. A frame that
names a robot above 255 (as source, calling robot or partner) is *wide*: its type byte
has bit 7 set and every robot id in it takes 2 bytes, so populations of up to 65,535
robots can be addressed while a team of the chapter's size sends the chapter's bytes.
Decoding bad bytes raises `FrameError` and nothing else.
"""

from __future__ import annotations

import binascii
import functools
import struct
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from embevo.selection import RoleKind

HEADER = struct.Struct(">BBHH")
WIDE_HEADER = struct.Struct(">BHHH")
CRC = struct.Struct(">H")
OVERHEAD = HEADER.size + CRC.size
WIDE = 0x80
"""The type byte's flag of a wide frame (2-byte robot ids)."""


class FrameError(ValueError):
    """Bytes that are not a valid frame (bad CRC, bad length, unknown type, bad payload)."""


class FrameType(IntEnum):
    STOP = 1
    MATING_CALL = 2
    DONE = 3
    START = 4
    EXPERIMENT_START = 5
    EXPERIMENT_STOP = 6


ROLES = tuple(RoleKind)
"""The roles a DONE frame can carry, by their index on air."""
NO_PARTNER = 0
NARROW_ROBOT_ID = 0xFF
"""Largest robot id a frame names in one byte; a frame naming a larger one is wide."""
MAX_ROBOT_ID = 0xFFFF
"""Largest robot id a wide frame's 2-byte fields can give: robots are 1..65,535, 0
meaning no partner. The most robots one population's radio can address."""
MAX_PAYLOAD = 0xFFFF
"""Largest payload a frame's 2-byte length field can give (bytes)."""
MAX_CHROMOSOME_BITS = 0xFFFF
"""Largest chromosome a mating call's 2-byte bit count can give."""


@dataclass(frozen=True)
class Stop:
    """Robot 1's timer has ended the working season of `generation`: stop, start mating."""

    generation: int


@dataclass(frozen=True)
class MatingCall:
    """A robot shouts its identification, fitness, selection score and chromosome."""

    robot: int
    generation: int
    fitness: int
    score: float
    chromosome: np.ndarray = field(compare=False)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, MatingCall)
                and (self.robot, self.generation, self.fitness, self.score)
                == (other.robot, other.generation, other.fitness, other.score)
                and np.array_equal(self.chromosome, other.chromosome))

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class Done:
    """A robot has chosen (role, partner id or 0), mated and reconfigured."""

    generation: int
    role: str
    partner: int = NO_PARTNER


@dataclass(frozen=True)
class Start:
    """The mating season of `generation` is over: start the next working season."""

    generation: int


@dataclass(frozen=True)
class ExperimentStart:
    """The monitor starts an experiment (or resumes it at `generation`)."""

    generation: int = 0


@dataclass(frozen=True)
class ExperimentStop:
    """The monitor stops the experiment."""


Body = Stop | MatingCall | Done | Start | ExperimentStart | ExperimentStop


@dataclass(frozen=True)
class Frame:
    """A frame on air: who sent it, its sequence number, and what it says."""

    source: int
    seq: int
    body: Body

    @property
    def kind(self) -> FrameType:
        return _TYPE_OF[type(self.body)]


_TYPE_OF = {Stop: FrameType.STOP, MatingCall: FrameType.MATING_CALL, Done: FrameType.DONE,
            Start: FrameType.START, ExperimentStart: FrameType.EXPERIMENT_START,
            ExperimentStop: FrameType.EXPERIMENT_STOP}


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF)."""
    return binascii.crc_hqx(data, 0xFFFF)


def pack_chromosome(bits: np.ndarray) -> bytes:
    bits = np.asarray(bits, dtype=np.uint8)
    return struct.pack(">H", len(bits)) + np.packbits(bits).tobytes()


def unpack_chromosome(data: bytes) -> np.ndarray:
    if len(data) < 2:
        raise FrameError("chromosome field too short")
    (count,) = struct.unpack(">H", data[:2])
    packed = data[2:]
    if len(packed) != (count + 7) // 8:
        raise FrameError(f"chromosome of {count} bits cannot be {len(packed)} bytes")
    bits = np.unpackbits(np.frombuffer(packed, dtype=np.uint8))[:count].copy()
    bits.flags.writeable = False
    return bits


_GEN = struct.Struct(">I")
_CALL = (struct.Struct(">BIid"), struct.Struct(">HIid"))
_DONE = (struct.Struct(">IBB"), struct.Struct(">IBH"))
"""Mating call and DONE payloads, narrow and wide."""


def _payload(body: Body, wide: bool) -> bytes:
    match body:
        case Stop(generation=g) | Start(generation=g) | ExperimentStart(generation=g):
            return _GEN.pack(g)
        case MatingCall():
            return (_CALL[wide].pack(body.robot, body.generation, body.fitness, body.score)
                    + pack_chromosome(body.chromosome))
        case Done():
            return _DONE[wide].pack(body.generation, ROLES.index(body.role), body.partner)
        case ExperimentStop():
            return b""
    raise TypeError(f"not a frame body: {body!r}")


def is_wide(frame: Frame) -> bool:
    """Whether `frame` names a robot that one byte cannot."""
    named = (frame.source, getattr(frame.body, "robot", 0), getattr(frame.body, "partner", 0))
    return max(named) > NARROW_ROBOT_ID


def encode(frame: Frame) -> bytes:
    """The bytes of `frame` on air, CRC last."""
    wide = is_wide(frame)
    payload = _payload(frame.body, wide)
    header = WIDE_HEADER if wide else HEADER
    head = header.pack(frame.kind | (WIDE if wide else 0), frame.source, frame.seq & 0xFFFF,
                       len(payload)) + payload
    return head + CRC.pack(crc16(head))


_GENERATION_BODIES = {FrameType.STOP: Stop, FrameType.START: Start,
                      FrameType.EXPERIMENT_START: ExperimentStart}
"""The bodies that carry only a generation number, by frame type."""


def _body(kind: int, payload: bytes, wide: bool) -> Body:
    try:
        kind = FrameType(kind)
    except ValueError:
        raise FrameError(f"unknown frame type {kind}") from None
    try:
        if kind in _GENERATION_BODIES:
            (g,) = _GEN.unpack(payload)
            return _GENERATION_BODIES[kind](g)
        if kind == FrameType.MATING_CALL:
            call = _CALL[wide]
            robot, generation, fitness, score = call.unpack(payload[: call.size])
            return MatingCall(robot, generation, fitness, score,
                              unpack_chromosome(payload[call.size :]))
        if kind == FrameType.DONE:
            generation, role, partner = _DONE[wide].unpack(payload)
            if role >= len(ROLES):
                raise FrameError(f"unknown role {role}")
            return Done(generation, ROLES[role], partner)
        if payload:
            raise FrameError("EXPERIMENT_STOP carries no payload")
        return ExperimentStop()
    except struct.error as error:
        raise FrameError(f"bad {kind.name} payload: {error}") from None


def decode(data: bytes) -> Frame:
    """The frame in `data`; `FrameError` if the bytes are not exactly one valid frame.

    Every robot in range hears each frame, and decoding is a function of the bytes alone,
    so the same bytes are decoded once (the few last frames are kept; a chromosome a frame
    carries is read-only, so that no receiver can change another's copy)."""
    return _decoded(bytes(data))


@functools.lru_cache(maxsize=64)
def _decoded(data: bytes) -> Frame:
    if len(data) < OVERHEAD:
        raise FrameError(f"{len(data)} bytes is shorter than any frame")
    (crc,) = CRC.unpack(data[-CRC.size :])
    if crc16(data[: -CRC.size]) != crc:
        raise FrameError("CRC mismatch")
    wide = bool(data[0] & WIDE)
    header = WIDE_HEADER if wide else HEADER
    if len(data) < header.size + CRC.size:
        raise FrameError(f"{len(data)} bytes is shorter than a wide frame")
    kind, source, seq, length = header.unpack(data[: header.size])
    payload = data[header.size : -CRC.size]
    if len(payload) != length:
        raise FrameError(f"payload is {len(payload)} bytes, header says {length}")
    frame = Frame(source, seq, _body(kind & ~WIDE, payload, wide))
    if is_wide(frame) != wide:
        raise FrameError("a wide frame must name a robot above 255, a narrow one none")
    return frame


def airtime(data: bytes | int, bit_rate: float = 1200.0, bits_per_byte: int = 10) -> float:
    """Seconds a frame of `data` (or of that many bytes) takes on air."""
    size = data if isinstance(data, int) else len(data)
    return size * bits_per_byte / bit_rate


_FIXED_PAYLOAD = {FrameType.STOP: _GEN.size, FrameType.START: _GEN.size,
                  FrameType.EXPERIMENT_START: _GEN.size, FrameType.EXPERIMENT_STOP: 0,
                  FrameType.DONE: _DONE[0].size}


def frame_size(kind: FrameType, chromosome_bits: int = 0, wide: bool = False) -> int:
    """Bytes on air of a frame of `kind` (a mating call carrying `chromosome_bits`), wide
    (2-byte robot ids) or not."""
    extra = (WIDE_HEADER.size - HEADER.size) if wide else 0
    if kind == FrameType.MATING_CALL:
        return OVERHEAD + extra + _CALL[wide].size + 2 + (chromosome_bits + 7) // 8
    done = (_DONE[1].size - _DONE[0].size) if wide and kind == FrameType.DONE else 0
    return OVERHEAD + extra + _FIXED_PAYLOAD[kind] + done


@dataclass(frozen=True)
class Channel:
    """The radio link's speed, the one place it is set: bits a second, and bits on air
    per byte (8 data bits plus start and stop bits). Section 3: 1.2 kbit/s."""

    bit_rate: float = 1200.0
    bits_per_byte: int = 10

    def __post_init__(self) -> None:
        if not (self.bit_rate > 0 and self.bit_rate < float("inf")) or self.bits_per_byte < 1:
            raise ValueError("radio bit_rate must be positive and finite, bits_per_byte >= 1")

    def airtime(self, data: bytes | int) -> float:
        """Seconds a frame of `data` (or of that many bytes) takes on this link."""
        return airtime(data, self.bit_rate, self.bits_per_byte)
