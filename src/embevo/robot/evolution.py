"""The evolutionary control of one robot: its share of the decentralised GA (section 2.3).

A mating season, as this robot lives it:
1. At the end of its working season the robot waits for STOP. Robot 1's timer sends it;
   robot k's own timer sends it (k - 1) backup delays later if nothing was heard, so the
   lowest live id takes over a dead robot 1's timer.
2. Mating calls go out in id order. The robot expects caller j after hearing caller
   j - 1 (or its own call), and gives up on j when the slot times out. It sends its own
   call when its turn comes.
3. When the last slot has passed it decides its role from the calls it heard, using the
   population's selection strategy (`selection.shared_plan`) with a generator every robot
   derives alike from the shared seed and the generation. If it missed the call of a
   robot it believes alive (one it heard from last season), it cannot know its partner
   and keeps its chromosome (role "keep").
4. It mates, mutates and reconfigures, then sends DONE in id order, the same way.
5. The robot that sent STOP sends START; the others start anyway when START is late.
Every wait has a deadline, so a season always ends. Damaged frames are dropped and
counted; duplicates are dropped by (source, sequence number).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from embevo.operators import crossover, mutate
from embevo.radio.frames import (
    NO_PARTNER,
    Body,
    Done,
    Frame,
    FrameError,
    MatingCall,
    Start,
    Stop,
    decode,
    encode,
)
from embevo.radio.transport import Transport
from embevo.robot.mating_rules import MatingRules
from embevo.selection import Role, RoleKind, shared_plan


class Phase(StrEnum):
    WORKING = "working"
    WAIT_STOP = "wait-stop"
    CALLS = "calls"
    DONES = "dones"
    WAIT_START = "wait-start"


@dataclass
class RadioCounters:
    """Frames this robot dropped."""

    damaged: int = 0
    duplicates: int = 0


@dataclass(frozen=True)
class SeasonOutcome:
    """What one robot did in one mating season, for the monitor and the tests."""

    generation: int
    fitness: int
    score: float
    role: str
    partner: int | None
    heard: tuple[int, ...]
    missed: tuple[int, ...]
    partner_chromosome: np.ndarray | None = field(default=None, compare=False)


@functools.cache
def everyone(robots: int) -> frozenset[int]:
    """Robots 1..robots, as every robot believes them alive before its first season: one
    set shared by all (ten thousand robots each holding their own would take 5 GB)."""
    return frozenset(range(1, robots + 1))


class EvolutionaryControl:
    """One robot's mating-season state machine; see the module docstring."""

    def __init__(self, robot_id: int, rules: MatingRules, chromosome: np.ndarray,
                 transport: Transport, rng: np.random.Generator) -> None:
        if not 1 <= robot_id <= rules.robots:
            raise ValueError(f"robot id must be 1..{rules.robots}, got {robot_id}")
        self.node_id = robot_id
        self.rules, self.transport, self.rng = rules, transport, rng
        self.chromosome = np.array(chromosome, dtype=np.uint8)
        self.marked = np.zeros(len(chromosome), dtype=bool) if rules.back_mutation else None
        self.history: list[int] = []
        self.counters = RadioCounters()
        self.phase = Phase.WORKING
        self.generation = -1
        self.known_alive: set[int] | frozenset[int] = everyone(rules.robots)
        self.outcomes: list[SeasonOutcome] = []
        self.fitness, self.score = 0, 0.0
        self._new_season()
        self._seq = 0

    # -- checkpoints -----------------------------------------------------------------

    def state(self) -> dict:
        """What this robot carries from one generation to the next, as plain data (its
        mating-season bookkeeping is empty between seasons)."""
        if self.phase != Phase.WORKING:
            raise RuntimeError(f"robot {self.node_id}: state asked for during a mating season")
        return {"chromosome": self.chromosome.copy(),
                "marked": None if self.marked is None else self.marked.copy(),
                "history": list(self.history), "generation": self.generation,
                "fitness": self.fitness, "score": self.score, "seq": self._seq,
                "known_alive": sorted(self.known_alive),
                "counters": [self.counters.damaged, self.counters.duplicates],
                "rng": self.rng.bit_generator.state}

    def restore(self, state: dict) -> None:
        """Take back what `state()` gave; a chromosome or mask of another length is refused."""
        chromosome = np.array(state["chromosome"], dtype=np.uint8)
        marked = None if state["marked"] is None else np.array(state["marked"], dtype=bool)
        if chromosome.shape != self.chromosome.shape or not np.all(chromosome <= 1):
            raise ValueError(f"robot {self.node_id}: a saved chromosome of shape "
                             f"{chromosome.shape}, expected {self.chromosome.shape} bits")
        if (marked is None) != (self.marked is None) or (
                marked is not None and marked.shape != chromosome.shape):
            raise ValueError(f"robot {self.node_id}: the saved back-mutation mask does not fit")
        self.chromosome, self.marked = chromosome, marked
        self.history = [int(f) for f in state["history"]]
        self.generation, self.fitness = int(state["generation"]), int(state["fitness"])
        self.score, self._seq = float(state["score"]), int(state["seq"])
        self.known_alive = {int(i) for i in state["known_alive"]}
        self.counters = RadioCounters(*(int(c) for c in state["counters"]))
        self.rng.bit_generator.state = state["rng"]

    # -- the working season ends -----------------------------------------------------

    def end_working_season(self, generation: int, fitness: int) -> None:
        """The supervisor's score for this season; the robot now waits for STOP."""
        now = self.transport.now()
        self._scored(generation, fitness)
        self.phase = Phase.WAIT_STOP
        self._deadline = now + (self.node_id - 1) * self.rules.backup_delay

    def _scored(self, generation: int, fitness: int) -> None:
        """Take the season's fitness and selection score, and forget the last season."""
        self.generation = generation
        self.fitness = int(fitness)
        self.history.append(self.fitness)
        self.score = self.rules.strategy.score(self.history)
        self._new_season()

    def _new_season(self) -> None:
        self.keeper = False
        self.calls: dict[int, MatingCall] = {}
        self.heard_from: set[int] = set()
        self.seen: set[tuple[int, int]] = set()
        self.role: Role | None = None
        self.partner_chromosome: np.ndarray | None = None
        self.pointer = 0
        self._send_at = self._deadline = None
        self._outbox: Body | None = None

    @property
    def finished(self) -> bool:
        return self.phase == Phase.WORKING

    @property
    def wake_at(self) -> float | None:
        send_at, deadline = self._send_at, self._deadline
        if send_at is None:
            return deadline
        if deadline is None:
            return send_at
        return min(send_at, deadline)

    # -- radio in --------------------------------------------------------------------

    def _heard(self, data: bytes) -> Frame | None:
        """The frame in `data` if this season should act on it: damaged frames and
        duplicates are dropped and counted, anything heard at work or of another
        generation dropped; every sender heard is noted as alive."""
        try:
            frame = decode(data)
        except FrameError:
            self.counters.damaged += 1
            return None
        if (frame.source, frame.seq) in self.seen:
            self.counters.duplicates += 1
            return None
        if self.phase == Phase.WORKING:
            return None
        self.seen.add((frame.source, frame.seq))
        self.heard_from.add(frame.source)
        if getattr(frame.body, "generation", None) != self.generation:
            return None
        return frame

    def on_frame(self, data: bytes, now: float) -> None:
        frame = self._heard(data)
        if frame is None:
            return
        body = frame.body
        match body:
            case Stop() if self.phase == Phase.WAIT_STOP:
                self._begin_calls(now, first_heard=0)
            case MatingCall() if self.phase in (Phase.WAIT_STOP, Phase.CALLS):
                if body.robot != frame.source or len(body.chromosome) != len(self.chromosome):
                    self.counters.damaged += 1
                    return
                self.calls[body.robot] = body
                if self.phase == Phase.WAIT_STOP:
                    self._begin_calls(now, first_heard=body.robot)
                else:
                    self._advance(now, heard=body.robot)
            case Done():
                if self.phase in (Phase.WAIT_STOP, Phase.CALLS):
                    self._end_calls(now)
                if self.phase == Phase.DONES:
                    self._advance(now, heard=frame.source)
            case Start():
                if self.phase in (Phase.WAIT_STOP, Phase.CALLS):
                    self._end_calls(now)
                self._finish()

    # -- time ------------------------------------------------------------------------

    def on_timer(self, now: float) -> None:
        if self._send_at is not None and now >= self._send_at:
            self._send_at = None
            self._transmit(now)
            return
        if self._deadline is None or now < self._deadline:
            return
        if self.phase == Phase.WAIT_STOP:
            self.keeper = True
            airtime = self._send(Stop(self.generation))
            self._begin_calls(now, first_heard=0, after=airtime)
        elif self.phase in (Phase.CALLS, Phase.DONES):
            self._advance(now, heard=None)
        elif self.phase == Phase.WAIT_START:
            self._finish()

    # -- the rounds ------------------------------------------------------------------

    def _timeout(self) -> float:
        return self.rules.call_timeout if self.phase == Phase.CALLS else self.rules.done_timeout

    def _begin_calls(self, now: float, first_heard: int, after: float = 0.0) -> None:
        self.phase = Phase.CALLS
        self.pointer = 1
        self._deadline = now + after + self.rules.call_timeout
        if first_heard:
            self._advance(now, heard=first_heard)
        else:
            self._my_turn(now + after)

    def _advance(self, now: float, heard: int | None) -> None:
        """Slot `pointer` was heard (or jumped past by hearing a later robot) or timed out."""
        if heard is None:
            self.pointer += 1
        elif heard < self.pointer:
            return
        else:
            self.pointer = heard + 1
        self._deadline = now + self._timeout()
        self._my_turn(now)

    def _my_turn(self, now: float) -> None:
        if self.pointer == self.node_id and self._outbox is None:
            self._send_at = now + self.rules.turnaround
            self._outbox = self._own_frame()
            self._deadline = None
        elif self.pointer > self.rules.robots:
            if self.phase == Phase.CALLS:
                self._end_calls(now)
            else:
                self._end_dones(now)

    def _own_frame(self) -> Body:
        if self.phase == Phase.CALLS:
            return MatingCall(self.node_id, self.generation, self.fitness, self.score,
                              self.chromosome)
        role = self.role or Role(RoleKind.KEEP)
        partner = NO_PARTNER if role.partner is None else role.partner
        return Done(self.generation, role.kind, partner)

    def _transmit(self, now: float) -> None:
        body, self._outbox = self._outbox, None
        if body is None:
            return
        end = now + self._send(body)
        if isinstance(body, Start):
            self._finish()
            return
        self.pointer = self.node_id + 1
        self._deadline = end + self._timeout()
        self._my_turn(end)

    def _end_calls(self, now: float) -> None:
        self._outbox, self._send_at = None, None
        self._decide()
        self.phase = Phase.DONES
        self.pointer = 1
        self._deadline = now + self.rules.done_timeout
        self._my_turn(now)

    def _end_dones(self, now: float) -> None:
        self.phase = Phase.WAIT_START
        self._deadline = now + self.rules.start_timeout
        if self.keeper:
            self._outbox = Start(self.generation)
            self._send_at = now + self.rules.turnaround

    def _finish(self) -> None:
        if self.role is None:
            self._decide()
        self.phase = Phase.WORKING
        self._send_at = self._deadline = None
        self._outbox = None
        self.known_alive = self.heard_from | {self.node_id}

    # -- selection and reproduction --------------------------------------------------

    def _decide(self) -> None:
        if self.role is not None:
            return
        missed = everyone(self.rules.robots) - set(self.calls) - {self.node_id}
        self._choose(keep=bool(missed & self.known_alive), missed=missed)

    def _choose(self, keep: bool, missed: set[int] | frozenset[int]) -> None:
        """Keep the chromosome, or take this robot's role in the plan over what it heard
        and reproduce; either way, record the season's outcome."""
        if keep:
            self.role = Role(RoleKind.KEEP)
        else:
            self.role = self._planned_role()
            self._reproduce()
        self.outcomes.append(SeasonOutcome(
            self.generation, self.fitness, self.score, self.role.kind, self.role.partner,
            tuple(sorted(self.calls)), tuple(sorted(missed)), self.partner_chromosome))

    def _planned_role(self) -> Role:
        """This robot's role in the plan over itself and the calls it heard."""
        ids = tuple(sorted({*self.calls, self.node_id}))
        fitness = tuple(self.fitness if i == self.node_id else self.calls[i].fitness
                        for i in ids)
        scores = tuple(self.score if i == self.node_id else self.calls[i].score for i in ids)
        return shared_plan(self.rules.strategy, ids, fitness, scores, self.rules.shared_seed,
                           self.generation)[self.node_id]

    def _reproduce(self) -> None:
        role, rules = self.role, self.rules
        if role is None or role.kind == RoleKind.SURVIVE or role.partner is None:
            return
        partner = self.calls[role.partner].chromosome
        self.partner_chromosome = partner
        parent = crossover(partner, self.chromosome, rules.evolvable, self.rng) \
            if role.kind == RoleKind.MATE else partner
        self.chromosome, marked = mutate(parent, rules.evolvable, rules.mutation_rate,
                                         self.rng, self.marked, rules.back_mutation_keeps_rate)
        if self.marked is not None:
            self.marked = marked

    # -- radio out -------------------------------------------------------------------

    def _send(self, body: Body) -> float:
        """Put `body` on air; the seconds it takes there."""
        self._seq = (self._seq + 1) & 0xFFFF
        data = encode(Frame(self.node_id, self._seq, body))
        self.transport.send(data)
        return self.rules.channel.airtime(data)
