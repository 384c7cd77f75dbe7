"""Local mating seasons: a robot mates with what it hears within radio range, instead of
the chapter's global round of calls in id order, so that the season's length does not
grow with the population.

`neighbourhood`: when its working season ends, a robot sends its mating call once, at a
random moment of the call window (`MatingRules.window`), and listens until the window
ends. It then applies the population's selection strategy to itself and the calls it
heard (`selection.shared_plan` over those robots), mates, mutates and goes back to work;
a robot that heard no call keeps its chromosome. `gossip`: `hops` windows; in each window
after the first a robot forwards, at a random moment, the best call (by selection score)
it learned in the window before and has not sent yet: a mating call whose robot is not
the frame's sender. A call therefore travels at most `hops` radio hops. Neither protocol
sends STOP, DONE or START: every robot's season ends `hops x window + margin` after the
working season, whatever the population.
"""

from __future__ import annotations

import numpy as np

from embevo.radio.frames import NARROW_ROBOT_ID, FrameType, MatingCall, frame_size
from embevo.robot.evolution import EvolutionaryControl, Phase

LOCAL_PROTOCOLS = ("neighbourhood", "gossip")
"""The mating protocols of this module (the chapter's is `robot.evolution`)."""


class LocalMating(EvolutionaryControl):
    """One robot's local mating season (see the module docstring); the records, the
    checkpoint and the reproduction are `EvolutionaryControl`'s."""

    def end_working_season(self, generation: int, fitness: int) -> None:
        now = self.transport.now()
        self._scored(generation, fitness)
        self.phase = Phase.CALLS
        self._start = now
        self._round, self._learned, self._sent = -1, {}, {self.node_id}
        self._deadline = now + self.rules.longest_season()
        self._plan_round(now)

    @property
    def wake_at(self) -> float | None:
        times = [t for t in (self._send_at, self._deadline, self._next_round)
                 if t is not None]
        return min(times) if times else None

    def _new_season(self) -> None:
        super()._new_season()
        self._next_round: float | None = None
        self._outgoing: MatingCall | None = None

    def _plan_round(self, now: float) -> None:
        """Round r begins: choose what to send in it and when."""
        rules = self.rules
        self._round += 1
        begins = self._start + self._round * rules.window
        if self._round == 0:
            self._outgoing = MatingCall(self.node_id, self.generation, self.fitness,
                                        self.score, self.chromosome.copy())
        else:
            fresh = [c for r, c in self._learned.items() if r not in self._sent]
            self._outgoing = max(fresh, key=lambda c: (c.score, -c.robot), default=None)
        if self._outgoing is not None:
            airtime = rules.channel.airtime(frame_size(
                FrameType.MATING_CALL, len(self.chromosome), rules.robots > NARROW_ROBOT_ID))
            spread = max(0.0, rules.window - airtime - rules.margin)
            self._send_at = begins + spread * float(self.rng.random())
        self._learned = {}
        last = self._round + 1 >= rules.hops
        self._next_round = None if last else begins + rules.window

    def on_frame(self, data: bytes, now: float) -> None:
        frame = self._heard(data)
        body = None if frame is None else frame.body
        if not isinstance(body, MatingCall):
            return
        if len(body.chromosome) != len(self.chromosome) or body.robot == self.node_id:
            self.counters.damaged += int(len(body.chromosome) != len(self.chromosome))
            return
        if body.robot not in self.calls:
            self.calls[body.robot] = body
            self._learned[body.robot] = body

    def on_timer(self, now: float) -> None:
        if self._send_at is not None and now >= self._send_at:
            self._send_at = None
            if self._outgoing is not None:
                self._sent.add(self._outgoing.robot)
                self._send(self._outgoing)
            return
        if self._next_round is not None and now >= self._next_round:
            self._plan_round(now)
            return
        if self._deadline is not None and now >= self._deadline:
            self._decide_locally()

    def _decide_locally(self) -> None:
        """Choose from what was heard, reproduce, and go back to work."""
        self._choose(keep=not self.calls, missed=set())
        self.phase = Phase.WORKING
        self._send_at = self._deadline = self._next_round = None
        self.known_alive = self.heard_from | {self.node_id}


def mating_control(rules, robot_id: int, chromosome: np.ndarray, transport,
                   rng: np.random.Generator) -> EvolutionaryControl:
    """The evolutionary control of `rules.protocol`."""
    kind = LocalMating if rules.protocol in LOCAL_PROTOCOLS else EvolutionaryControl
    return kind(robot_id, rules, chromosome, transport, rng)
