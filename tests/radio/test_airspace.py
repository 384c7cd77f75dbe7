"""The frames on air found by place (`radio.airspace`): with a range, a frame looks only
at the frames whose senders are within two ranges of its own, and the medium's outcomes
are those of looking at every frame on air."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.radio.airspace import Airspace
from embevo.radio.medium import MediumConfig, SimMedium
from tests.kits.radio import Recorder


def crowded_air(look_at_all: bool, seed: int, carrier_sense: bool):
    """Sixty nodes over 8 m x 8 m with a 1 m range, each sending three frames at random
    moments of a second; with `look_at_all` the medium looks at every frame on air."""
    rng = np.random.default_rng(seed)
    config = MediumConfig(range=1.0, carrier_sense=carrier_sense)
    medium = SimMedium(config, np.random.default_rng(seed + 1))
    if look_at_all:
        medium._air = Airspace(None, medium._position)
    nodes = [Recorder(i) for i in range(1, 61)]
    for node in nodes:
        medium.attach(node)
    medium.place({n.node_id: tuple(rng.uniform(0, 8, 2)) for n in nodes})
    for node in nodes:
        for at in np.sort(rng.uniform(0, 1, 3)):
            medium.schedule(float(at), lambda n=node.node_id: medium.transmit(n, bytes(12)))
    medium.run(lambda: False, 1e9)
    return ([(n.node_id, tuple(n.got)) for n in nodes],
            (medium.stats.sent, medium.stats.collided, medium.stats.lost,
             medium.stats.deferred))


@pytest.mark.parametrize("carrier_sense", [False, True])
def test_looking_only_near_gives_what_looking_at_every_frame_gives(carrier_sense):
    for seed in range(3):
        near, stats = crowded_air(False, seed, carrier_sense)
        everywhere, reference = crowded_air(True, seed, carrier_sense)
        assert near == everywhere and stats == reference
        assert stats[1] > 0  # frames did collide: the test can tell
        assert sum(len(h) for _, h in near) > 0


def test_a_frame_meets_only_frames_still_on_air_within_two_ranges():
    places = {1: (0.5, 0.5), 2: (2.4, 0.5), 3: (4.5, 0.5), 4: (0.5, 0.5)}

    class Frame:
        def __init__(self, sender, end):
            self.sender, self.end = sender, end

    air = Airspace(1.0, places.__getitem__)
    near, far, ended = Frame(2, 5.0), Frame(3, 5.0), Frame(4, 1.0)
    for frame in (near, far, ended):
        air.add(frame)
    assert air.meeting(Frame(1, 6.0), start=2.0) == [near]  # 1.9 m: may share a receiver;
    # 4 m: cannot; the ended frame is dropped
    everywhere = Airspace(None, places.__getitem__)
    for frame in (near, far, ended):
        everywhere.add(frame)
    assert everywhere.meeting(Frame(1, 6.0), start=2.0) == [near, far]
