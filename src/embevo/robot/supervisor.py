"""The supervisor algorithm (section 2.4) of one robot: its fitness over a working season.

The world's compiled loop applies the same accounting (`fitness.account_step`) to
thousands of robots at once; this is the per-robot form an embedded controller runs.
"""

from __future__ import annotations

from embevo.fitness import FITNESS, FitnessRules, account_step, new_state


class Supervisor:
    """Scores one robot, one control period at a time."""

    def __init__(self, rules: FitnessRules, step_seconds: float) -> None:
        self._params = rules.params(step_seconds)
        self._state = new_state(1, self._params)

    def new_season(self) -> None:
        self._state = new_state(1, self._params)

    def prepare(self) -> None:
        """Have the accounting compiled now, on a scratch state (numba compiles it at its
        first call, seconds on a cold cache). A robot process does this before it says it
        is ready: compiled at its first scored period instead, under load, every robot of
        a run went silent at once for longer than the world waits, and all were taken
        for dead."""
        scratch = new_state(1, self._params)
        account_step(self._params, scratch[0], 0, True, False, 0, 1.0)

    def step(self, command: int, moving: bool, collided: bool, code: int = 0,
             fast_share: float = 1.0) -> None:
        """Score one control period: the command the motors executed, whether the centre
        moved, whether the bumper hit something, the sensor lines the robot read for it
        and its Fast level as a share of full speed."""
        account_step(self._params, self._state[0], command, moving, collided, code,
                     fast_share)

    @property
    def fitness(self) -> int:
        return int(self._state[0, FITNESS])
