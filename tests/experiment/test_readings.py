"""The readings of the chapter's rules that it leaves open, as fields of a rule set: each
scores, on hand-made command sequences, what a hand computation gives."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.commands import Command
from embevo.experiment.config import ConfigError, load_config
from embevo.fitness import COMMAND_STEPS, FITNESS, new_state, resolve_rules, supervise
from embevo.operators import mutation_flips
from tests.kits.commands import assert_refused, embevo

PER_SECOND = 100
SECONDS = 60
STEPS = SECONDS * PER_SECOND
FF, TLS1, TRL, RESCUE = int(Command.FF), int(Command.TLS1), int(Command.TRL), len(Command)
TRAVEL = {FF, TRL, int(Command.TLL)}


def score(rules, commands, collisions=(), codes=None):
    """One robot's score over per-step commands; it moves exactly under FF, TRL and TLL,
    at full speed, reading the sensor lines `codes` (nothing in range by default)."""
    params = rules.params(1 / PER_SECOND)
    state = new_state(1, params)
    hit = set(collisions)
    for t, command in enumerate(commands):
        code = 0 if codes is None else codes[t]
        supervise(params, state, np.array([command]), np.array([command in TRAVEL]),
                  np.array([t in hit]), np.array([code]), np.ones(1))
    return int(state[0, FITNESS])


def sequence(name):
    if name == "spinner":
        return [TLS1] * STEPS
    if name == "ff-forever":
        return [FF] * STEPS
    if name == "trl-forever":
        return [TRL] * STEPS
    if name == "spinner-blipping":         # one FF step every 14.99 s
        return ([TLS1] * 1499 + [FF]) * 4
    if name == "alternating":
        return [FF, TLS1] * (STEPS // 2)
    raise ValueError(name)


LITERAL = {"rules": "chapter-exp1"}
MOVING = {"rules": "chapter-exp1-moving"}
PER_SECOND_STREAK = {"rules": "chapter-exp1", "streak_mode": "per-second"}
HELD_FF = {"rules": "chapter-exp1", "streak_break_seconds": 1.0}
MOVING_HELD_FF = {"rules": "chapter-exp1-moving", "streak_break_seconds": 1.0}
TURNING = ["TLS1", "TRS1", "TRS2", "TLS2", "TRL", "TLL"]
TURN_RULE = {**MOVING_HELD_FF, "turn_commands": TURNING, "turn_seconds": 5.0,
             "turn_penalty": 100}
CRUISE = {"rules": "floreano-mondada"}

# (reading, sequence, hand computation)
CASES = [
    # rule 1 gives 4096; rule 2 +10 a clear second (60); rule 3 -30 a 15 s non-FF block
    (LITERAL, "spinner", 4096 + 600 - 4 * 30),
    (LITERAL, "ff-forever", 4096 + 600),
    (LITERAL, "trl-forever", 4096 + 600 - 4 * 30),
    (LITERAL, "spinner-blipping", 4096 + 600),          # the exploit: the maximum
    (LITERAL, "alternating", 4096 + 600),
    # rule 2 only for seconds of movement: the spinner earns nothing
    (MOVING, "spinner", 4096 - 4 * 30),
    (MOVING, "ff-forever", 4096 + 600),
    (MOVING, "trl-forever", 4096 + 600 - 4 * 30),
    (MOVING, "spinner-blipping", 4096),                 # 4 moving steps: no whole second
    (MOVING, "alternating", 4096 + 300),                # 3,000 moving steps
    # rule 3 as -30 at 15 s and every second after it: 46 penalties in 60 s
    (PER_SECOND_STREAK, "spinner", 4096 + 600 - 46 * 30),
    (PER_SECOND_STREAK, "ff-forever", 4096 + 600),
    (PER_SECOND_STREAK, "spinner-blipping", 4096 + 600),
    # rule 3's streak ends only when FF is held 1 s: blips no longer reset it
    (HELD_FF, "spinner", 4096 + 600 - 4 * 30),
    (HELD_FF, "spinner-blipping", 4096 + 600 - 4 * 30),
    (HELD_FF, "alternating", 4096 + 600 - 4 * 30),
    (HELD_FF, "ff-forever", 4096 + 600),
    (MOVING_HELD_FF, "spinner-blipping", 4096 - 4 * 30),
    (MOVING_HELD_FF, "alternating", 4096 + 300 - 4 * 30),
    # Figure 6: +1 a moving second, -100 per 5 s of turning, arcs included
    ({"rules": "chapter-figure6"}, "ff-forever", 60),
    ({"rules": "chapter-figure6"}, "spinner", -12 * 100),
    ({"rules": "chapter-figure6"}, "trl-forever", 60 - 12 * 100),
    ({"rules": "chapter-figure6", "streak_commands": ["TLS1", "TRS1", "TRS2", "TLS2"]},
     "trl-forever", 60),                                 # spins only: circling pays fully
    # Figure 6's -100 per 5 s of turning added to the chapter's four: circling costs 1200
    (TURN_RULE, "trl-forever", 4096 + 600 - 4 * 30 - 12 * 100),
    (TURN_RULE, "spinner", 4096 - 4 * 30 - 12 * 100),
    (TURN_RULE, "ff-forever", 4096 + 600),
    (TURN_RULE, "alternating", 4096 + 300 - 4 * 30),    # each FF step ends a turn
    # Floreano and Mondada: 10 a second of full speed, straight, nothing in range; an arc
    # earns 0.5 (1 - sqrt(0.5)) = 0.146 a step (146 thousandths): 8 whole seconds' worth
    (CRUISE, "ff-forever", 600),
    (CRUISE, "trl-forever", 10 * (6000 * 146 // 100_000)),
    (CRUISE, "spinner", 0),
    (CRUISE, "alternating", 300),
]


@pytest.mark.parametrize(("reading", "name", "expected"), CASES,
                         ids=[f"{r.get('rules')}-{'-'.join(k for k in r if k != 'rules')}-{n}"
                              for r, n, _ in CASES])
def test_every_reading_scores_the_hand_computation(reading, name, expected):
    assert score(resolve_rules(**reading), sequence(name)) == expected


def test_the_cruise_reward_halves_for_something_far_and_stops_for_something_near():
    rules = resolve_rules("floreano-mondada")
    far_s4, near_s1 = 0b01 << 6, 0b11
    assert score(rules, [FF] * STEPS, codes=[far_s4] * STEPS) == 300
    assert score(rules, [FF] * STEPS, codes=[near_s1] * STEPS) == 0
    assert score(rules, [FF] * STEPS, codes=[0] * (STEPS // 2) + [near_s1] * (STEPS // 2)) == 300
    assert rules.maximum(60) == 600 and rules.goal(60) == pytest.approx(404)
    assert resolve_rules("chapter-exp1").goal(60) == pytest.approx(4500)


def test_figure6_circling_on_trl_in_open_space_scores_below_zero():
    assert score(resolve_rules("chapter-figure6"), [TRL] * STEPS) < 0


@pytest.mark.parametrize("command", [*range(len(Command)), RESCUE])
def test_a_collision_under_each_command_and_during_a_rescue(command):
    """One collision at 0.5 s: rule 2's clear count restarts there (59 whole clear seconds
    are left), and rule 4 costs 10 only under the commands it punishes."""
    held = [command] * STEPS
    spins = command not in TRAVEL
    streak = 4 * 30 if command != FF else 0
    literal = resolve_rules("chapter-exp1")
    punished = 10 if command in TRAVEL else 0
    assert score(literal, held, [50]) == 4096 + 590 - streak - punished
    strict = resolve_rules("chapter-exp1-strict")
    clear = 0 if spins else 590
    assert score(strict, held, [50]) == 4096 + clear - streak - 10
    rescue_free = resolve_rules("chapter-exp1-strict",
                                punished_commands=["FF", "TLS1", "TRS1", "TRS2", "TLS2",
                                                   "TRL", "TLL"])
    assert score(rescue_free, held, [50]) == (4096 + clear - streak
                                               - (0 if command == RESCUE else 10))


def test_the_supervisor_counts_the_steps_under_each_command():
    rules = resolve_rules("chapter-exp1")
    params = rules.params(1 / PER_SECOND)
    state = new_state(1, params)
    commands = [FF] * 30 + [TLS1] * 20 + [RESCUE] * 5
    for command in commands:
        supervise(params, state, np.array([command]), np.array([False]), np.array([False]),
                  np.zeros(1, dtype=np.int64), np.ones(1))
    counts = state[0, COMMAND_STEPS:]
    assert list(counts) == [30, 20, 0, 0, 0, 0, 0, 5]


def test_keep_rate_back_mutation_keeps_the_flips_at_m_times_the_evolvable_bits():
    """With 90 % of 2,000 bits marked, the literal mask flips M x 200 bits a generation
    on average and the keep-rate reading M x 2,000 (3 % here: 6 against 60)."""
    rng = np.random.default_rng(21)
    evolvable = np.ones(2000, dtype=bool)
    marked = np.zeros(2000, dtype=bool)
    marked[:1800] = True
    literal = [mutation_flips(evolvable, 0.03, rng, marked).sum() for _ in range(400)]
    kept = [mutation_flips(evolvable, 0.03, rng, marked, keep_rate=True).sum()
            for _ in range(400)]
    assert abs(np.mean(literal) - 6.0) < 0.6           # about 5 standard errors
    assert abs(np.mean(kept) - 60.0) < 1.5
    assert not any(mutation_flips(evolvable, 0.03, rng, marked, keep_rate=True)[:1800].any()
                   for _ in range(50))


def test_config_fields_override_a_named_rule_set(tmp_path):
    path = tmp_path / "readings.toml"
    path.write_text('[fitness]\nrules = "chapter-exp1"\nstreak_mode = "per-second"\n'
                    'streak_break_seconds = 1.0\npunished_commands = ["FF", "RESCUE"]\n')
    rules = load_config(path).fitness.resolved()
    assert rules.streak_mode == "per-second" and rules.streak_break_seconds == 1.0
    assert rules.punished_commands == frozenset({FF, RESCUE})
    assert rules.clear_second_reward == 10
    path.write_text('[fitness]\nstreak_mode = "sometimes"\n')
    with pytest.raises(ConfigError, match="fitness.streak_mode"):
        load_config(path)
    path.write_text('[fitness]\npunished_commands = ["JUMP"]\n')
    with pytest.raises(ConfigError, match="allowed: FF, TLS1"):
        load_config(path)


def test_a_preset_that_extends_another_equals_the_full_file(tmp_path):
    full = load_config("exp3").model_dump(mode="json")
    full["experiment"]["name"] = "mine"
    full["fitness"]["rules"] = "chapter-exp1-moving"
    (tmp_path / "mine.toml").write_text('extends = "exp3"\n[experiment]\nname = "mine"\n'
                                        '[fitness]\nrules = "chapter-exp1-moving"\n')
    assert load_config(tmp_path / "mine.toml").model_dump(mode="json") == full
    (tmp_path / "child.toml").write_text('extends = "mine.toml"\n[evolution]\nwindow = 5\n')
    full["evolution"]["window"] = 5
    assert load_config(tmp_path / "child.toml").model_dump(mode="json") == full


def test_an_extends_cycle_or_unknown_base_is_refused(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    assert_refused(embevo("run", tmp_path / "a.toml", "--out", tmp_path / "out"),
                   contains="cycle")
    (tmp_path / "c.toml").write_text('extends = "exp99"\n')
    assert_refused(embevo("run", tmp_path / "c.toml", "--out", tmp_path / "out"),
                   contains="exp99")
    (tmp_path / "d.toml").write_text('extends = 3\n')
    assert_refused(embevo("run", tmp_path / "d.toml", "--out", tmp_path / "out"),
                   contains="extends")
    assert not (tmp_path / "out").exists()
