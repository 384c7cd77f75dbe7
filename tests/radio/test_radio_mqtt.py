"""The radio over a real MQTT broker (mosquitto): frames cross it byte for byte, the
sender keeps the airtime, no radio hears itself, and a mating season run by robots that
talk only through the broker ends as it does on the simulated medium, garbage or not."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from embevo.radio.frames import Frame, Stop, decode, encode
from embevo.radio.link import Broker, BrokerError
from embevo.radio.mqtt import LinkFaults, MqttRadio, drive
from embevo.radio.wire import RADIO
from embevo.robot.evolution import EvolutionaryControl
from embevo.selection import RoleKind
from tests.kits.broker import garbage, hostile_publisher, running_broker
from tests.kits.mating import Population

POPULATION_SEED = 11
SCALE = 0.5
"""Twice as fast as real time: every airtime and timeout shrinks alike (a slot's margin
is then 50 ms of wall time, far more than the broker's latency on loopback)."""


@pytest.fixture(scope="module")
def shared_broker(tmp_path_factory):
    """One mosquitto for this module's tests (none of them stops it)."""
    with running_broker(tmp_path_factory.mktemp("broker")) as running:
        yield running.broker


def radios(broker: Broker, count: int, scale: float = SCALE, **options) -> list[MqttRadio]:
    epoch = None
    out = []
    for i in range(1, count + 1):
        radio = MqttRadio(i, broker, time_scale=scale, epoch=epoch, **options).open()
        epoch = radio.epoch
        out.append(radio)
    return out


def drain(radio: MqttRadio) -> None:
    """Publish what `radio` has queued, each frame when its airtime is over."""
    while radio.next_publish is not None:
        radio.publish_due()
        time.sleep(0.001)


def test_frames_cross_the_broker_unchanged_and_nobody_hears_itself(shared_broker):
    """Five frames sent at once go out one airtime after another: none is heard before
    its transmission would have ended on a 1200 bit/s link."""
    a, b = radios(shared_broker, 2)
    try:
        frames = [encode(Frame(1, k, Stop(k))) for k in range(5)]
        sent_at = a.now()
        for data in frames:
            a.send(data)
        sender = threading.Thread(target=drain, args=(a,))
        sender.start()
        heard = []
        deadline = b.now() + 30
        while len(heard) < 5 and b.now() < deadline:
            got = b.receive(0.5)
            if got is not None:
                heard.append(got)
        sender.join()
        assert [data for data, _ in heard] == frames
        assert [decode(data).body for data, _ in heard] == [Stop(k) for k in range(5)]
        times = [when for _, when in heard]
        airtime = a.channel.airtime(frames[0])
        assert all(when - sent_at >= (k + 1) * airtime - 1e-6 for k, when in enumerate(times))
        assert a.receive(0.3) is None and a.counters.sent == 5
    finally:
        a.close()
        b.close()


def test_injected_loss_drops_about_that_share(shared_broker):
    a, b = radios(shared_broker, 2, faults=LinkFaults(loss=0.3), rng=np.random.default_rng(8))
    try:
        for k in range(400):
            a.link.publish(RADIO, encode(Frame(1, k, Stop(k))))
        deadline = b.now() + 30
        while b.counters.received < 400 and b.now() < deadline:
            b.receive(1.0)
        assert b.counters.received == 400
        assert 0.22 < b.counters.lost / 400 < 0.38
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("url", ["http://x:1", "mqtt://:1883", "mqtt://h:0", "mqtt://h:99999",
                                 "mqtt://h:12/x", "mqtt://h:port"])
def test_a_bad_broker_address_is_one_line(url):
    with pytest.raises(BrokerError, match="expected mqtt://HOST:PORT"):
        Broker.parse(url)


def test_a_broker_that_is_not_there_is_one_line(tmp_path):
    from tests.kits.broker import free_port

    with pytest.raises(BrokerError, match="no broker at mqtt://127.0.0.1"):
        MqttRadio(1, Broker("127.0.0.1", free_port())).open(timeout=2)


def controls_like(population: Population, transports) -> list[EvolutionaryControl]:
    """Robots with the population's rules, chromosomes and generators, on `transports`."""
    return [EvolutionaryControl(c.node_id, population.rules, c.chromosome.copy(), t,
                                np.random.default_rng([POPULATION_SEED, 2, c.node_id]))
            for c, t in zip(population.controls, transports, strict=True)]


def mating_over_broker(controls, radios_, generation: int, fitness: dict[int, int],
                       scale: float = SCALE) -> None:
    """Each robot runs its mating season on its own thread, talking only through its radio.
    Their working seasons end together (as the world ends them), so that each is waiting
    for STOP before the first STOP is sent."""
    bound = 2 * controls[0].rules.longest_season()
    for control in controls:
        control.end_working_season(generation, fitness[control.node_id])

    def robot(control: EvolutionaryControl, radio: MqttRadio) -> None:
        drive(control, radio, lambda: control.finished, radio.now() + bound)

    threads = [threading.Thread(target=robot, args=pair) for pair in zip(controls, radios_,
                                                                          strict=True)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(bound * scale + 30)
    assert all(c.finished for c in controls)


def follows_the_rules(simulated, over_broker, before) -> bool:
    """What holds in real time whatever the machine's load: a robot that heard every call
    mated as on the simulated medium (same role, partner and chromosome); a robot that
    missed one (a call the loaded machine delayed past its slot) kept its chromosome, as the
    protocol says. No robot heard a call that nobody sent. True if every robot heard all."""
    everyone = True
    for sim, real, kept in zip(simulated, over_broker, before, strict=True):
        a, b = sim.outcomes[-1], real.outcomes[-1]
        assert set(b.heard) | set(b.missed) | {real.node_id} == set(range(1, 7))
        assert not set(b.heard) & set(b.missed)
        if b.missed:
            everyone = False
            assert (b.role, b.partner) == (RoleKind.KEEP, None)
            assert np.array_equal(real.chromosome, kept)
        else:
            assert (a.role, a.partner, a.heard) == (b.role, b.partner, b.heard)
            assert np.array_equal(sim.chromosome, real.chromosome)
    return everyone


def test_mating_seasons_over_the_broker_follow_the_simulated_medium(shared_broker):
    """Three seasons in real time (twice real speed). Equality with the simulated medium is
    claimed for every robot that heard every call; once one missed a call (and kept its
    chromosome) the populations differ, and the seasons after are not compared."""
    simulated = Population("elitist", seed=POPULATION_SEED)
    links = radios(shared_broker, 6)
    try:
        over_broker = controls_like(simulated, links)
        for _ in range(3):
            fitness, _ = simulated.season()
            before = [c.chromosome.copy() for c in over_broker]
            mating_over_broker(over_broker, links, simulated.generation - 1, fitness)
            if not follows_the_rules(simulated.controls, over_broker, before):
                break
        assert sum(r.counters.sent for r in links) >= 6 * 2
    finally:
        for radio in links:
            radio.close()


def test_a_garbage_publisher_changes_nothing_and_the_season_ends_on_time(shared_broker):
    """At half real speed, with a flood of garbage on the channel: none of it is taken for
    a call (every robot that heard all calls mates as on the clean simulated medium), each
    robot drops and counts it, and the season ends within its bound. The flood's callbacks
    share this process with all six robots, so on a loaded machine a genuine call can come
    past its slot: that robot keeps its chromosome (`follows_the_rules`)."""
    clean = Population("elitist", seed=POPULATION_SEED)
    links = radios(shared_broker, 6, scale=2.0)
    try:
        over_broker = controls_like(clean, links)
        fitness, _ = clean.season()
        before = [c.chromosome.copy() for c in over_broker]
        start = links[0].now()
        junk = garbage(np.random.default_rng(5), 0)
        with hostile_publisher(shared_broker, junk, flood_first=True):
            mating_over_broker(over_broker, links, 0, fitness, scale=2.0)
        length = max(r.now() for r in links) - start
        follows_the_rules(clean.controls, over_broker, before)
        assert all(real.counters.damaged > 40 for real in over_broker)
        assert length < over_broker[0].rules.longest_season()
    finally:
        for radio in links:
            radio.close()


def test_an_answer_on_the_air_is_read_back_whole_or_refused():
    from embevo.radio.wire import Answer

    answer = Answer(7, 12.25, False, (b"\x01\x02\x03", b"\xff" * 40))
    assert Answer.unpack(answer.pack()) == answer
    assert Answer.unpack(Answer(8, None, True, ()).pack()) == Answer(8, None, True, ())
    packed = answer.pack()
    for bad in (packed[:5], packed[:-1], packed + b"\x00", packed + b"\x00\x00",
                packed[:12] + b"\x02" + packed[13:]):
        with pytest.raises(ValueError):
            Answer.unpack(bad)
