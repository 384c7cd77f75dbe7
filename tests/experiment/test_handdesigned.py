import numpy as np
import pytest

from embevo.commands import Command
from embevo.experiment.builders import network_spec, new_replicate
from embevo.experiment.config import load_config
from embevo.experiment.handdesigned import (
    CLEAR,
    FAR,
    NEAR,
    agreement,
    designer_command,
    hand_designed_network,
    rule_table,
)
from embevo.fitness import rules_named
from embevo.ramnet import compile_tables
from embevo.world import BatchWorld, SensorModel, load_arena


def test_the_rule_table_covers_every_situation_the_sensors_tell_apart():
    codes, commands = rule_table()
    assert len(codes) == 3 ** 8 == len(set(codes.tolist()))
    assert commands[codes.tolist().index(0)] == Command.FF


@pytest.mark.parametrize("readings,command", [
    ((CLEAR,) * 8, Command.FF),
    ((NEAR,) + (CLEAR,) * 7, Command.TLS2),
    ((CLEAR, FAR, CLEAR, CLEAR, CLEAR, CLEAR, CLEAR, CLEAR), Command.TRS2),
    ((CLEAR,) * 7 + (NEAR,), Command.TLS2),
    ((CLEAR, CLEAR, NEAR, CLEAR, CLEAR, CLEAR, CLEAR, CLEAR), Command.TRS1),
    ((CLEAR, CLEAR, CLEAR, NEAR, NEAR, NEAR, CLEAR, CLEAR), Command.FF),
])
def test_the_designers_rule(readings, command):
    assert designer_command(readings) == command


def test_alone_in_the_complex_arena_at_most_one_collision_a_minute():
    config = load_config("exp1-hand")
    replicate = new_replicate(config, 0)
    spec = network_spec(config)
    bits = hand_designed_network(spec, replicate.connectivity)
    np.testing.assert_array_equal(bits, replicate.robots[0].chromosome[26:])
    table = compile_tables(spec, replicate.connectivity, bits)
    world = BatchWorld(load_arena("complex"), rules_named("chapter-exp1"), arenas=20, robots=1,
                       seed=2024, sensors=SensorModel(noise_sd=0.005, false_rate=0.001))
    world.configure(np.broadcast_to(table, (20, 1, table.size)))
    season = world.working_season(60.0)
    per_minute = season.collisions.sum() / 20
    assert per_minute <= 1.0
    assert season.distance.mean() > 3.0  # it explores: not a spinner
    assert agreement(spec, replicate.connectivity, bits) > 0.25
