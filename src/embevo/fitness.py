"""The supervisor's fitness rules (sections 2.4 and 4.1) as per-step accounting.

A rule set is declarative (`FitnessRules`); `params()` turns it into the flat vector that
the compiled accounting reads, so that the world can score thousands of robots inside
its stepping loop. The accounting state of each robot is one row of `STATE_FIELDS`.

Rules, read literally:
- every working season starts at `initial`;
- `clear_second_reward` for each whole second without a collision (a collision restarts
  the count); with `clear_needs_moving`, only seconds in which the robot's centre moved
  count (the chapter's gloss of rule 2: "every second it is moving without colliding");
- `moving_second_reward` for each whole second, counted over the season, in which the
  robot's centre moved under the network's control;
- `streak_penalty` when the command has been one of `streak_commands` for
  `streak_seconds` in a row: with `streak_mode` "block", once per full block (the streak
  then restarts); with "per-second", for every second beyond `streak_seconds`. A command
  outside `streak_commands` ends the streak only when held `streak_break_seconds` (0: any
  single step); until then its steps count towards the streak;
- `collision_penalty` for each collision while the command is one of `punished_commands`;
- `turn_penalty` when the command has been one of `turn_commands` for `turn_seconds` in
  a row (Figure 6's "-100 for turning more than 5 s" added to a rule set; any other
  command ends the turn, which then restarts after each penalty);
- `cruise_reward` for each whole second's worth of Floreano and Mondada's (1994)
  navigation fitness V (1 - sqrt(dv)) (1 - i) earned under the network's control: V the
  mean wheel speed and dv the wheels' speed difference, both as shares of full speed
  (0..1), i the strongest sensor reading (0 clear, 1/2 far, 1 near). FF in open space at
  full speed earns a whole second's worth each second, an arc (TRL, TLL) 0.15 of it, a
  spin nothing. Everything in it is known to the robot: its command, its speed level and
  its sensor lines.
The rescue routine's steps count as the command RESCUE. The supervisor also counts the
steps spent under each command (FF .. TLL, RESCUE), so the records show what a robot did.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numba
import numpy as np

from embevo.commands import SPIN_COMMANDS, TRAVEL_COMMANDS, Command

RESCUE = len(Command)
"""Pseudo-command for steps in which the rescue routine drives the motors."""
ALL_COMMANDS = frozenset(range(RESCUE + 1))

COMMAND_NAMES = (*(c.name for c in Command), "RESCUE")
"""The commands whose steps the supervisor counts, RESCUE last."""
STATE_FIELDS = ("fitness", "clear_steps", "moving_steps", "streak_steps", "break_steps",
                "turn_steps", "cruise", *(f"steps_{name}" for name in COMMAND_NAMES))
(FITNESS, CLEAR_STEPS, MOVING_STEPS, STREAK_STEPS, BREAK_STEPS, TURN_STEPS, CRUISE,
 COMMAND_STEPS) = range(8)
STREAK_MODES = ("block", "per-second")
CRUISE_SCALE = 1000
"""The cruise fitness of a control period is kept in thousandths (whole numbers, so that
every robot and process adds up the same)."""
GOAL_SHARE = (4500 - 4096) / (4696 - 4096)
"""The chapter's "near the maximum" (4500, on the way from 4096 to 4696) as a share of the
way from a rule set's starting score to its maximum: the goal of any rule set."""

(P_INITIAL, P_CLEAR_REWARD, P_MOVING_REWARD, P_COLLISION_PENALTY, P_PUNISHED,
 P_STREAK_COMMANDS, P_STREAK_STEPS, P_STREAK_PENALTY, P_STEPS_PER_SECOND,
 P_CLEAR_NEEDS_MOVING, P_PER_SECOND_STREAK, P_BREAK_STEPS, P_TURN_COMMANDS, P_TURN_STEPS,
 P_TURN_PENALTY, P_CRUISE_REWARD) = range(16)


def _bitmask(commands: frozenset[int]) -> int:
    return sum(1 << int(c) for c in commands)


@dataclass(frozen=True)
class FitnessRules:
    """A supervisor rule set; see the module docstring for what each field means."""

    initial: int = 0
    clear_second_reward: int = 0
    moving_second_reward: int = 0
    collision_penalty: int = 0
    punished_commands: frozenset[int] = ALL_COMMANDS
    streak_commands: frozenset[int] = frozenset()
    streak_seconds: float = 0.0
    streak_penalty: int = 0
    clear_needs_moving: bool = False
    streak_mode: str = "block"
    streak_break_seconds: float = 0.0
    turn_commands: frozenset[int] = frozenset()
    turn_seconds: float = 0.0
    turn_penalty: int = 0
    cruise_reward: int = 0

    def __post_init__(self) -> None:
        if self.streak_mode not in STREAK_MODES:
            raise ValueError(f"unknown streak_mode {self.streak_mode!r}; allowed: "
                             f"{', '.join(STREAK_MODES)}")

    def params(self, step_seconds: float) -> np.ndarray:
        """The rule set as the compiled accounting reads it, for a control period in s."""
        steps_per_second = int(round(1.0 / step_seconds))
        return np.array(
            [self.initial, self.clear_second_reward, self.moving_second_reward,
             self.collision_penalty, _bitmask(self.punished_commands),
             _bitmask(self.streak_commands), int(round(self.streak_seconds * steps_per_second)),
             self.streak_penalty, steps_per_second, int(self.clear_needs_moving),
             int(self.streak_mode == "per-second"),
             int(round(self.streak_break_seconds * steps_per_second)),
             _bitmask(self.turn_commands), int(round(self.turn_seconds * steps_per_second)),
             self.turn_penalty, self.cruise_reward],
            dtype=np.int64,
        )

    def maximum(self, season_seconds: float) -> int:
        """The best score a season of `season_seconds` allows (no collision, no streak,
        FF at full speed in open space)."""
        whole = int(season_seconds)
        return self.initial + whole * (self.clear_second_reward + self.moving_second_reward
                                       + self.cruise_reward)

    def goal(self, season_seconds: float) -> float:
        """The population average that counts as near the maximum: the chapter's 4500 for
        its rules, the same share of the way for any other rule set."""
        return self.initial + GOAL_SHARE * (self.maximum(season_seconds) - self.initial)


NON_FF = ALL_COMMANDS - {int(Command.FF)}
TURN_COMMANDS = frozenset({*SPIN_COMMANDS, Command.TRL, Command.TLL})
"""What Figure 6's -100 rule counts as turning: the spins and the arcs, since the rule is
there to stop "the robot spinning in a small circle", which TRL or TLL held does."""

FITNESS_PRESETS: dict[str, FitnessRules] = {
    "chapter-exp1": FitnessRules(
        initial=4096, clear_second_reward=10, collision_penalty=10,
        punished_commands=frozenset(int(c) for c in TRAVEL_COMMANDS),
        streak_commands=NON_FF, streak_seconds=15.0, streak_penalty=30,
    ),
    "chapter-exp1-moving": FitnessRules(
        initial=4096, clear_second_reward=10, collision_penalty=10,
        punished_commands=frozenset(int(c) for c in TRAVEL_COMMANDS),
        streak_commands=NON_FF, streak_seconds=15.0, streak_penalty=30,
        clear_needs_moving=True,
    ),
    "chapter-exp1-strict": FitnessRules(
        initial=4096, clear_second_reward=10, collision_penalty=10,
        punished_commands=ALL_COMMANDS,
        streak_commands=NON_FF, streak_seconds=15.0, streak_penalty=30,
        clear_needs_moving=True,
    ),
    "chapter-figure6": FitnessRules(
        initial=0, moving_second_reward=1, collision_penalty=10,
        punished_commands=ALL_COMMANDS,
        streak_commands=frozenset(int(c) for c in TURN_COMMANDS),
        streak_seconds=5.0, streak_penalty=100,
    ),
    "chapter-exp1-embevo": FitnessRules(
        initial=4096, clear_second_reward=10, collision_penalty=50,
        punished_commands=frozenset(int(c) for c in TRAVEL_COMMANDS),
        streak_commands=NON_FF, streak_seconds=15.0, streak_penalty=30,
        clear_needs_moving=True, streak_break_seconds=1.0,
        turn_commands=frozenset(int(c) for c in TURN_COMMANDS), turn_seconds=5.0,
        turn_penalty=100,
    ),
    "floreano-mondada": FitnessRules(cruise_reward=10),
}
"""Every named rule set, by the name a config gives it. `chapter-exp1-moving` is the
named variant of `chapter-exp1` that closes the spinning loophole (a robot that turns on
the spot and never collides scores 4576 under the literal rules, above the 4500 that
the chapter calls near-maximum): only seconds of movement without collision earn.
`chapter-figure6` counts the arcs (TRL, TLL) as turning: a robot circling on TRL forever
scores below zero, not the maximum.
`chapter-exp1-strict` also closes the rule-4 loophole that the moving variant opens
(collisions under spins and during the rescue are free, so the rescue routine becomes a
bump-and-turn navigator): every collision costs 10. `chapter-exp1-embevo` is the reading
the reproduction study found to navigate best (docs/reproduction.md): rule 2 pays moving
seconds, rule 3's streak ends only when FF is held 1 s, Figure 6's -100 for turning
(spins and arcs) more than 5 s is added, and rule 4 costs 50. `floreano-mondada` is embevo's own,
from the navigation literature: 10 points a second of cruising fast and straight with
nothing in sensor range, less for arcs, turns and sensing something (maximum 600 in
60 s)."""


def new_state(robots: int, params: np.ndarray) -> np.ndarray:
    """Accounting state of `robots` robots at the start of a working season."""
    state = np.zeros((robots, len(STATE_FIELDS)), dtype=np.int64)
    state[:, FITNESS] = params[P_INITIAL]
    return state


FF, TRL, TLL = int(Command.FF), int(Command.TRL), int(Command.TLL)
FAR_LINES, NEAR_LINES = 0x5555, 0xAAAA
"""The sensor lines a (something within range) and b (within half the range) of every
sensor in a 16-line code."""


@numba.njit(cache=True, error_model="numpy", inline="always")
def cruise_value(command: int, fast_share: float, code: int) -> int:
    """Thousandths of Floreano and Mondada's V (1 - sqrt(dv)) (1 - i) for one control
    period under `command`, at a Fast level of `fast_share` of full speed, with the
    sensor lines `code` (the rescue's steps and the spins earn nothing)."""
    if command == FF:
        value = fast_share
    elif command == TRL or command == TLL:
        half = 0.5 * fast_share
        value = half * (1.0 - math.sqrt(half))
    else:
        return 0
    if code & NEAR_LINES:
        return 0
    if code & FAR_LINES:
        value *= 0.5
    return np.int64(value * CRUISE_SCALE + 0.5)


@numba.njit(cache=True, error_model="numpy", inline="always")
def account_step(
    params: np.ndarray, row: np.ndarray, command: int, moving: bool, collided: bool,
    code: int, fast_share: float
) -> None:
    """Apply one control period of the rules to one robot's state row, in place. `code`
    is the sensor lines the robot last read and `fast_share` its Fast level as a share
    of full speed (the cruise reward reads them)."""
    per_second = params[P_STEPS_PER_SECOND]
    if params[P_CRUISE_REWARD] != 0:
        row[CRUISE] += cruise_value(command, fast_share, code)
        if row[CRUISE] >= CRUISE_SCALE * per_second:
            row[CRUISE] -= CRUISE_SCALE * per_second
            row[FITNESS] += params[P_CRUISE_REWARD]
    if params[P_TURN_STEPS] > 0:
        if (params[P_TURN_COMMANDS] >> command) & 1:
            row[TURN_STEPS] += 1
            if row[TURN_STEPS] >= params[P_TURN_STEPS]:
                row[TURN_STEPS] = 0
                row[FITNESS] -= params[P_TURN_PENALTY]
        else:
            row[TURN_STEPS] = 0
    if collided:
        row[CLEAR_STEPS] = 0
        if (params[P_PUNISHED] >> command) & 1:
            row[FITNESS] -= params[P_COLLISION_PENALTY]
    elif moving or not params[P_CLEAR_NEEDS_MOVING]:
        row[CLEAR_STEPS] += 1
        if row[CLEAR_STEPS] >= per_second:
            row[CLEAR_STEPS] = 0
            row[FITNESS] += params[P_CLEAR_REWARD]
    if moving:
        row[MOVING_STEPS] += 1
        if row[MOVING_STEPS] % per_second == 0:
            row[FITNESS] += params[P_MOVING_REWARD]
    row[COMMAND_STEPS + command] += 1
    if (params[P_STREAK_COMMANDS] >> command) & 1:
        row[BREAK_STEPS] = 0
    else:
        row[BREAK_STEPS] += 1
        if row[BREAK_STEPS] >= params[P_BREAK_STEPS]:
            row[STREAK_STEPS] = 0
            return
    row[STREAK_STEPS] += 1
    limit = params[P_STREAK_STEPS]
    if limit <= 0:
        return
    if params[P_PER_SECOND_STREAK]:
        beyond = row[STREAK_STEPS] - limit
        if beyond >= 0 and beyond % per_second == 0:
            row[FITNESS] -= params[P_STREAK_PENALTY]
    elif row[STREAK_STEPS] >= limit:
        row[STREAK_STEPS] = 0
        row[FITNESS] -= params[P_STREAK_PENALTY]


@numba.njit(cache=True, error_model="numpy")
def supervise(
    params: np.ndarray,
    state: np.ndarray,
    commands: np.ndarray,
    moving: np.ndarray,
    collided: np.ndarray,
    codes: np.ndarray,
    fast_shares: np.ndarray,
) -> None:
    """Apply one control period of the rules to every robot's state row, in place."""
    for r in range(state.shape[0]):
        account_step(params, state[r], commands[r], moving[r], collided[r], codes[r],
                     fast_shares[r])


def rules_named(name: str) -> FitnessRules:
    """The preset rule set `name`."""
    if name not in FITNESS_PRESETS:
        raise ValueError(f"unknown fitness rules {name!r}; allowed: {', '.join(FITNESS_PRESETS)}")
    return FITNESS_PRESETS[name]


COMMAND_SET_FIELDS = ("punished_commands", "streak_commands", "turn_commands")
"""Rule fields that are sets of commands; a config names them (FF .. TLL, RESCUE)."""


def command_numbers(names: list[str] | tuple[str, ...]) -> frozenset[int]:
    """The command numbers of command names (RESCUE included)."""
    unknown = [n for n in names if n not in COMMAND_NAMES]
    if unknown:
        raise ValueError(f"unknown command {unknown[0]!r}; allowed: {', '.join(COMMAND_NAMES)}")
    return frozenset(COMMAND_NAMES.index(n) for n in names)


def resolve_rules(rules: str, **overrides: object) -> FitnessRules:
    """The named base rule set with every override that is not None applied (command sets
    given by name): how a config's `[fitness]` section becomes a rule set."""
    changes = {k: v for k, v in overrides.items() if v is not None}
    unknown = set(changes) - {f.name for f in dataclasses.fields(FitnessRules)}
    if unknown:
        raise ValueError(f"unknown fitness field {sorted(unknown)[0]!r}")
    for key in COMMAND_SET_FIELDS:
        if key in changes:
            changes[key] = command_numbers(changes[key])
    return dataclasses.replace(rules_named(rules), **changes)
