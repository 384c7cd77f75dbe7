import numpy as np
import pytest

from embevo.radio.frames import Frame, Stop, decode, encode
from embevo.radio.medium import MediumConfig, SimMedium
from tests.kits.radio import Recorder


def medium_with(nodes, seed=0, **config):
    medium = SimMedium(MediumConfig(**config), np.random.default_rng(seed))
    recorders = [Recorder(i) for i in range(1, nodes + 1)]
    for r in recorders:
        medium.attach(r)
    return medium, recorders


FRAME = encode(Frame(1, 1, Stop(0)))


def drain(medium):
    medium.run(lambda: False, 1e9)


def test_a_frame_arrives_after_its_airtime_at_everyone_else():
    medium, (a, b, c) = medium_with(3)
    medium.port(1).send(FRAME)
    drain(medium)
    assert a.got == []
    assert [t for t, _ in b.got] == [pytest.approx(len(FRAME) * 10 / 1200)]
    assert c.got[0][1] == FRAME


def test_back_to_back_frames_of_one_radio_queue_without_colliding():
    medium, (_, b) = medium_with(2)
    medium.port(1).send(FRAME)
    medium.port(1).send(FRAME)
    drain(medium)
    assert [t for t, _ in b.got] == pytest.approx([0.1, 0.2])
    assert medium.stats.collided == 0


def test_overlapping_transmissions_collide_and_are_lost():
    medium, (a, b, c) = medium_with(3)
    medium.port(1).send(FRAME)
    medium.schedule(0.05, lambda: medium.port(2).send(FRAME))
    drain(medium)
    assert c.got == [] and medium.stats.collided == 2


def test_half_duplex_a_transmitting_radio_hears_nothing():
    medium, (a, b) = medium_with(2)
    medium.port(1).send(FRAME * 3)                              # on air 0.0 .. 0.3 s
    medium.schedule(0.1, lambda: medium.port(2).send(FRAME))  # 0.1 .. 0.2 s
    medium.schedule(0.5, lambda: medium.port(2).send(FRAME))  # after: heard
    drain(medium)
    assert [t for t, _ in a.got] == [pytest.approx(0.6)]
    assert b.got == []


def test_loss_rate_and_duplicates():
    medium, recorders = medium_with(2, seed=3, loss=0.2, duplication=0.1)
    for k in range(2000):
        medium.schedule(k * 0.2, lambda: medium.port(1).send(FRAME))
    drain(medium)
    received = len(recorders[1].got)
    assert 0.2 * 2000 * 0.85 < medium.stats.lost < 0.2 * 2000 * 1.15
    assert 0.08 * 1600 < medium.stats.duplicated < 0.12 * 1600
    assert received == 2000 - medium.stats.lost + medium.stats.duplicated


def test_corrupted_frames_fail_their_crc():
    medium, recorders = medium_with(2, seed=4, corruption=0.5)
    for k in range(400):
        medium.schedule(k * 0.2, lambda: medium.port(1).send(FRAME))
    drain(medium)
    bad = 0
    for _, data in recorders[1].got:
        try:
            decode(data)
        except ValueError:
            bad += 1
    assert bad == medium.stats.damaged and 150 < bad < 250


def test_dead_nodes_neither_send_nor_hear():
    medium, (a, b, c) = medium_with(3)
    medium.kill(3)
    medium.port(3).send(FRAME)
    medium.port(1).send(FRAME)
    drain(medium)
    assert c.got == [] and len(b.got) == 1 and medium.stats.sent == 1


def test_bad_rates_are_rejected():
    with pytest.raises(ValueError, match="loss must be within 0..1"):
        MediumConfig(loss=1.5)
