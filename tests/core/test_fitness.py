import numpy as np
import pytest

from embevo.commands import Command
from embevo.fitness import (
    FITNESS,
    FITNESS_PRESETS,
    P_STEPS_PER_SECOND,
    RESCUE,
    new_state,
    rules_named,
    supervise,
)

STEPS_PER_SECOND = 100


def run(name, commands, moving=None, collided=None):
    """Score one robot over a sequence of per-step commands."""
    params = rules_named(name).params(1 / STEPS_PER_SECOND)
    state = new_state(1, params)
    n = len(commands)
    moving = np.zeros(n, bool) if moving is None else moving
    collided = np.zeros(n, bool) if collided is None else collided
    for t in range(n):
        supervise(params, state, np.array([commands[t]]), moving[t : t + 1], collided[t : t + 1],
                  np.zeros(1, dtype=np.int64), np.ones(1))
    return int(state[0, FITNESS])


def test_exp1_clear_ff_for_60_seconds_scores_4696():
    assert run("chapter-exp1", [Command.FF] * 6000) == 4696
    assert rules_named("chapter-exp1").maximum(60) == 4696


def test_exp1_spinning_without_collision_scores_4576():
    assert run("chapter-exp1", [Command.TLS1] * 6000) == 4576


def test_exp1_rule3_fifteen_seconds_of_non_ff_costs_30_and_restarts():
    commands = [Command.TRS1] * 1499 + [Command.FF] + [Command.TRS1] * 1500
    # 30 s clear: +300; the first streak breaks at 14.99 s, the second completes once
    assert run("chapter-exp1", commands) == 4096 + 300 - 30


def test_exp1_rule4_collisions_punished_only_under_ff_tll_trl():
    for command, penalty in [(Command.FF, 10), (Command.TLL, 10), (Command.TRL, 10),
                             (Command.TLS1, 0), (Command.TRS2, 0), (RESCUE, 0)]:
        collided = np.zeros(100, bool)
        collided[50] = True
        # a collision at 0.5 s restarts the clear count: no whole clear second in 1 s
        assert run("chapter-exp1", [command] * 100, collided=collided) == 4096 - penalty


def test_exp1_collision_restarts_the_clear_second():
    collided = np.zeros(300, bool)
    collided[[99, 150]] = True
    # clear seconds complete at 2.5 s only: step 151..250 is the only clear whole second
    assert run("chapter-exp1", [Command.FF] * 300, collided=collided) == 4096 + 10 - 20


def test_figure6_rewards_moving_seconds_and_punishes_long_turns():
    moving = np.array([True] * 1000 + [False] * 600)
    commands = [Command.FF] * 1000 + [Command.TLS1] * 600
    collided = np.zeros(1600, bool)
    collided[10] = True
    assert run("chapter-figure6", commands, moving, collided) == 10 - 10 - 100


@pytest.mark.parametrize("name", sorted(FITNESS_PRESETS))
def test_every_preset_is_well_formed(name):
    """`maximum` is what a clear 60 s of FF in open space scores, and nothing the robot
    can do scores more: the spinner, the arcs and every single command held."""
    rules = rules_named(name)
    assert rules.params(0.01)[P_STEPS_PER_SECOND] == STEPS_PER_SECOND
    steps = 60 * STEPS_PER_SECOND
    moving = np.ones(steps, bool)
    best = run(name, [Command.FF] * steps, moving)
    assert rules.maximum(60) == best
    for command in Command:
        travels = command in (Command.FF, Command.TLL, Command.TRL)
        assert run(name, [command] * steps, moving if travels else None) <= best


def test_unknown_rules_are_rejected_with_the_allowed_names():
    with pytest.raises(ValueError, match="chapter-exp1"):
        rules_named("exp9")


def test_exp1_moving_variant_pays_only_for_moving_clear_seconds():
    moving = np.ones(6000, bool)
    assert run("chapter-exp1-moving", [Command.FF] * 6000, moving) == 4696
    assert run("chapter-exp1-moving", [Command.TLS1] * 6000) == 4096 - 4 * 30
    half = np.array([True, False] * 3000)
    # 3000 moving steps: 30 moving seconds; a still step neither counts nor restarts
    assert run("chapter-exp1-moving", [Command.FF] * 6000, half) == 4096 + 300


def test_exp1_strict_variant_punishes_every_collision():
    collided = np.zeros(100, bool)
    collided[50] = True
    for command in (Command.FF, Command.TLS1, RESCUE):
        assert run("chapter-exp1-strict", [command] * 100, np.ones(100, bool), collided) == 4086
