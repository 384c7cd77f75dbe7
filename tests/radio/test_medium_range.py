"""The simulated medium with a radio range and carrier sense (radio/medium.py): spatial
reuse, the hidden terminal, deferring to a busy channel, and, with every robot in range,
the chapter's medium exactly."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.experiment.config import ConfigError, load_config, parse_config
from embevo.radio.frames import Frame, Stop, encode
from embevo.radio.medium import MediumConfig, SimMedium
from tests.kits.radio import Recorder
from tests.kits.runs import killed_and_resumed, records, run_to_end

FRAME = encode(Frame(1, 1, Stop(0)))
AIRTIME = len(FRAME) * 10 / 1200


def placed(positions: list[tuple[float, float]], **config):
    medium = SimMedium(MediumConfig(**config), np.random.default_rng(0))
    nodes = [Recorder(i) for i in range(1, len(positions) + 1)]
    for node in nodes:
        medium.attach(node)
    medium.place({i: p for i, p in enumerate(positions, start=1)})
    return medium, nodes


def at_once(medium, *senders, gap: float = 0.0):
    for k, sender in enumerate(senders):
        medium.schedule(k * gap, lambda s=sender: medium.port(s).send(FRAME))
    medium.run(lambda: False, 1e9)


def test_a_frame_reaches_only_the_radios_within_range():
    medium, (a, b, c) = placed([(0, 0), (1.5, 0), (3.5, 0)], range=2.0)
    at_once(medium, 1)
    assert [d for _, d in b.got] == [FRAME] and c.got == [] and a.got == []


def test_two_senders_out_of_each_others_range_both_get_through():
    medium, nodes = placed([(0, 0), (1, 0), (10, 0), (11, 0)], range=2.0)
    at_once(medium, 1, 3)
    assert [len(n.got) for n in nodes] == [0, 1, 0, 1]
    assert medium.stats.collided == 0 and medium.stats.lost == 0


def test_a_hidden_terminal_collides_at_the_receiver_between_the_senders():
    """A and C cannot hear each other, so carrier sense cannot help: B, between them,
    hears both at once and gets neither."""
    for sense in (False, True):
        medium, (a, b, c) = placed([(0, 0), (1.5, 0), (3.0, 0)], range=2.0,
                                   carrier_sense=sense)
        at_once(medium, 1, 3, gap=AIRTIME / 3)
        assert b.got == [] and a.got == [] and c.got == []
        assert medium.stats.collided == 2 and medium.stats.lost == 2
        assert medium.stats.deferred == 0


def test_carrier_sense_defers_a_frame_until_the_channel_is_free():
    without, (_, _, c) = placed([(0, 0), (1, 0), (0.5, 1)], range=2.0)
    at_once(without, 1, 2, gap=AIRTIME / 3)
    assert c.got == [] and without.stats.collided == 2
    medium, (a, b, c) = placed([(0, 0), (1, 0), (0.5, 1)], range=2.0, carrier_sense=True,
                               backoff=0.02)
    at_once(medium, 1, 2, gap=AIRTIME / 3)
    times = [t for t, _ in c.got]
    assert len(times) == 2 and medium.stats.collided == 0 and medium.stats.deferred == 1
    assert AIRTIME <= times[1] - times[0] <= AIRTIME + 0.02 + 1e-9
    assert [t for t, _ in b.got] == [pytest.approx(AIRTIME)]
    assert [t for t, _ in a.got] == [times[1]]


def test_a_range_without_places_says_which_radio_was_never_placed():
    medium = SimMedium(MediumConfig(range=2.0), np.random.default_rng(0))
    for i in (1, 2):
        medium.attach(Recorder(i))
    medium.place({1: (0.0, 0.0)})
    medium.port(1).send(FRAME)
    with pytest.raises(RuntimeError, match="node 2 was never placed"):
        medium.run(lambda: False, 1e9)


@pytest.mark.parametrize("bad", [{"range": 0.0}, {"range": -1.0}, {"backoff": -0.1},
                                 {"carrier_sense": 1}])
def test_a_bad_radio_setting_names_its_field(bad):
    data = load_config("exp3").model_dump(mode="json")
    data["radio"].update(bad)
    with pytest.raises(ConfigError, match=f"radio.{next(iter(bad))}"):
        parse_config(data)


def test_with_every_robot_in_range_the_records_are_the_chapters_medium(tmp_path):
    """Experiment 3 with faults on the air, once as the chapter's medium and once with a
    10 m range (every robot of the 2.5 m arena in range of every other): the same records,
    frame for frame."""
    data = load_config("faults").model_dump(mode="json")
    data["experiment"]["generations"] = 4
    data["season"]["seconds"] = 10.0
    run_to_end(parse_config(data), tmp_path / "chapter")
    data["radio"]["range"] = 10.0
    run_to_end(parse_config(data), tmp_path / "range")
    assert records(tmp_path / "range") == records(tmp_path / "chapter")


def test_a_short_range_changes_who_hears_whom_in_a_run(tmp_path):
    """With a 0.5 m range in the 2.5 m arena robots miss calls: in the first season every
    robot missed one of the team it believed alive and kept its chromosome, and slots
    that time out make the season longer than the chapter's 3.91 s."""
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = 3
    data["season"]["seconds"] = 10.0
    data["radio"]["range"] = 0.5
    run_to_end(parse_config(data), tmp_path / "short")
    robots, _, seasons, _ = records(tmp_path / "short")
    assert [r[5] for r in robots if r[1] == 0] == ["keep"] * 6
    assert all(s[2] > 3.91 + 1.0 for s in seasons)


def test_robot_processes_in_real_time_refuse_a_radio_with_range(tmp_path):
    """In real time the radio is the broker's one topic: a range or a local protocol is
    refused there, and taken in lock-step."""
    from embevo.experiment.processes import ProcessError
    from embevo.experiment.processes.launcher import check_can_run

    data = load_config("exp3").model_dump(mode="json")
    data["radio"]["range"] = 1.0
    with pytest.raises(ProcessError, match="radio.range: a radio with range"):
        check_can_run(parse_config(data), tmp_path / "out", None, False, "refused",
                      lockstep=False)
    data["radio"]["range"] = None
    data["mating"]["protocol"] = "gossip"
    with pytest.raises(ProcessError, match="mating.protocol: a radio with range"):
        check_can_run(parse_config(data), tmp_path / "out", None, False, "refused",
                      lockstep=False)
    assert not (tmp_path / "out").exists()
    data["radio"]["range"] = 1.0
    check_can_run(parse_config(data), tmp_path / "out", None, False, "refused")


def test_a_gossip_run_with_range_resumes_to_the_records_of_one_that_ran_through(tmp_path):
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = 4
    data["season"]["seconds"] = 5.0
    data["radio"].update(range=1.0, carrier_sense=True)
    data["mating"].update(protocol="gossip", hops=2, window=3.0)
    config = parse_config(data)
    run_to_end(config, tmp_path / "through")
    killed_and_resumed(config, tmp_path / "killed", 2)
    through = records(tmp_path / "through")
    assert records(tmp_path / "killed") == through
    assert {r[5] for r in through[0]} >= {"survive", "keep"}
    assert all(s[2] == pytest.approx(6.1, abs=1.0) for s in through[2])
