import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from embevo.radio.frames import (
    Done,
    ExperimentStart,
    ExperimentStop,
    Frame,
    FrameError,
    MatingCall,
    Start,
    Stop,
    airtime,
    crc16,
    decode,
    encode,
)

CHROMOSOME = np.random.default_rng(0).integers(0, 2, 222).astype(np.uint8)
BODIES = [Stop(7), MatingCall(3, 7, 4651, 4533.333333333333, CHROMOSOME), Done(7, "mate", 2),
          Done(7, "keep"), Start(7), ExperimentStart(0), ExperimentStop()]


@pytest.mark.parametrize("body", BODIES, ids=lambda b: type(b).__name__)
def test_every_frame_round_trips(body):
    frame = Frame(3, 65535, body)
    assert decode(encode(frame)) == frame


def test_mating_call_size_and_airtime_at_1200_bits():
    data = encode(Frame(1, 1, BODIES[1]))
    # header 6 + id 1 + generation 4 + fitness 4 + score 8 + bit count 2 + 28 bytes + CRC 2
    assert len(data) == 55
    assert airtime(data) == pytest.approx(55 * 10 / 1200)


def test_crc_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1


def test_truncated_and_padded_frames_are_rejected():
    data = encode(Frame(1, 1, BODIES[1]))
    for bad in (data[:-1], data + b"\0", data[:5], b""):
        with pytest.raises(FrameError):
            decode(bad)


@settings(max_examples=2000, deadline=None)
@given(st.binary(max_size=80))
def test_random_bytes_raise_only_frame_error_and_crc_is_always_checked(data):
    try:
        frame = decode(data)
    except FrameError:
        return
    assert crc16(data[:-2]) == int.from_bytes(data[-2:], "big")
    assert encode(frame) == data


@settings(max_examples=1000, deadline=None)
@given(body=st.sampled_from(BODIES), flips=st.lists(st.integers(0, 10_000), min_size=1,
                                                    max_size=3, unique=True))
def test_bit_flipped_frames_are_never_accepted(body, flips):
    data = bytearray(encode(Frame(2, 9, body)))
    positions = {f % (8 * len(data)) for f in flips}
    for p in positions:
        data[p // 8] ^= 0x80 >> (p % 8)
    with pytest.raises(FrameError):
        decode(bytes(data))


@settings(max_examples=1000, deadline=None)
@given(kind=st.integers(0, 255), payload=st.binary(max_size=64))
def test_garbage_payload_with_a_good_crc_raises_only_frame_error(kind, payload):
    head = bytes([kind, 1, 0, 1]) + len(payload).to_bytes(2, "big") + payload
    data = head + crc16(head).to_bytes(2, "big")
    try:
        frame = decode(data)
    except FrameError:
        return
    assert frame.seq == 1 and encode(frame) == data


WIDE_BODIES = [Stop(7), MatingCall(700, 7, 4651, 4533.5, CHROMOSOME), Done(7, "mate", 900),
               Done(7, "copy", 3), Start(7)]


@pytest.mark.parametrize("body", WIDE_BODIES, ids=lambda b: type(b).__name__)
def test_a_frame_naming_a_robot_above_255_is_wide_and_round_trips(body):
    from embevo.radio.frames import FrameType, frame_size

    frame = Frame(1000, 65535, body)
    data = encode(frame)
    assert data[0] & 0x80 and decode(data) == frame
    assert len(data) == frame_size(frame.kind, len(CHROMOSOME), wide=True)
    narrow = encode(Frame(3, 65535, body)) if getattr(body, "robot", 0) <= 255 and \
        getattr(body, "partner", 0) <= 255 else None
    if narrow is not None:  # the source, and the calling robot or partner, take 2 bytes
        ids = 1 + int(frame.kind in (FrameType.MATING_CALL, FrameType.DONE))
        assert len(data) == len(narrow) + ids and not narrow[0] & 0x80
    if frame.kind == FrameType.MATING_CALL:
        assert len(data) == 55 + 2  # a 2-byte source and a 2-byte calling robot


def test_a_wide_flag_on_a_frame_of_small_ids_is_refused():
    import struct

    from embevo.radio.frames import CRC, WIDE_HEADER

    head = WIDE_HEADER.pack(0x80 | 1, 3, 1, 4) + struct.pack(">I", 7)
    with pytest.raises(FrameError, match="wide frame must name a robot above 255"):
        decode(head + CRC.pack(crc16(head)))
