"""The world process: the bodies of replicate 0 in its arena, and nothing else.

Each control period it reads every robot's sensors, sends each robot its own code (with
what its motors did and whether its bumper hit something in the last period), waits for
each robot's command (lock-step: as long as it takes; real time: until the period's
end, a late robot keeping its last command), and moves the bodies one period. A robot
that stays silent for `silence` seconds is dead: its body stops where it is. In
lock-step it also simulates the radio's air (`radio.lockstep`), so that the mating
season ignores the wall clock as the working season does. After each season it tells
the monitor what the bodies did and what the air carried.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from embevo.commands import COMMAND_COUNT
from embevo.experiment.builders import mating_rules, network_spec, new_medium, new_world
from embevo.experiment.config import Config
from embevo.experiment.processes import ProcessError
from embevo.genome import MAX_SPEED_LEVEL, ChromosomeLayout
from embevo.monitor.records import finite_or_none
from embevo.radio.link import Broker, Inbox, Link
from embevo.radio.lockstep import RemoteNode
from embevo.radio.medium import SimMedium
from embevo.radio.wire import (
    EVENTS,
    HEARD_TOPIC,
    MATING,
    MONITOR_STATUS,
    NONE,
    SEASON,
    Heard,
    Motors,
    Senses,
    answer_topic,
    motors_topic,
    report_of,
    robot_of,
    senses_topic,
    status_topic,
)
from embevo.ramnet import CODE_COUNT
from embevo.seeding import replicate_seed
from embevo.world.arena import load_arena
from embevo.world.exploration import joint_coverage
from embevo.world.recording import Recording, buffers
from embevo.world.season import COLLISIONS

ASK_AGAIN = 0.5
"""Wall seconds after which the world sends a step's readings again to the robots that
have not answered (a reading lost while the broker was away)."""
MATING_DELAY = 0.5
"""Wall seconds between the end of a working season and the first STOP: every robot is
waiting for STOP by then."""


@dataclass
class WorldProcess:
    """The bodies of replicate 0 in its arena, served to the robot processes."""

    config: Config
    broker: Broker
    lockstep: bool = True
    time_scale: float = 1.0
    silence: float = 10.0
    first_silence: float = 180.0
    alive: set[int] = field(default_factory=set)

    def run(self) -> int:
        """Every generation of the config, until no robot is left alive; the number of
        working seasons run."""
        config = self.config
        robots = config.population.robots
        world = new_world(config, load_arena(config.world.arena, robots), [0])
        topics = [topic(i) for i in range(1, robots + 1) for topic in (motors_topic,
                                                                        status_topic)]
        inbox = Inbox([*topics, MONITOR_STATUS],
                      [answer_topic(i) for i in range(1, robots + 1)] if self.lockstep else [])
        c = Link("world", self.broker, inbox.topics, inbox.put).open()
        self.alive = set(range(1, robots + 1))
        air = self._air(c, inbox) if self.lockstep else None
        try:
            self._await_monitor(inbox)
            done = 0
            for g in range(config.experiment.generations):
                levels = self._await_ready(inbox, g)
                if not self.alive:
                    break
                self._working_season(c, inbox, world, levels)
                if air is not None:
                    self._mating_season(c, g, *air, world.pose[0, :, :2])
                done += 1
            return done
        finally:
            c.publish(EVENTS, json.dumps({"event": "end"})).wait_for_publish(5)
            c.close()

    def _air(self, c: Link, inbox: Inbox) -> tuple[SimMedium, list[RemoteNode]]:
        """The replicate's radio medium, as in a one-process run, with every robot's radio
        a remote node on it and the monitor's receiver listening."""
        medium = new_medium(self.config, 0)
        medium.listen(lambda data, when, collided: c.publish(
            HEARD_TOPIC, Heard(when, collided, data).pack()))
        nodes = [RemoteNode(i, medium, c.publish,
                            lambda i, wait: inbox.get_apart(answer_topic(i), wait),
                            self.silence, self.alive.discard)
                 for i in range(1, self.config.population.robots + 1)]
        for node in nodes:
            medium.attach(node)
        return medium, nodes

    def _mating_season(self, c: Link, g: int, medium: SimMedium, nodes: list[RemoteNode],
                       places: np.ndarray) -> None:
        """Generation g's mating season on the simulated air (lock-step), as the runner's
        `run_mating_season` drives it, every radio where its body ended the working season
        (`places`, robot by robot: who hears whom, with a range); its radio counts go to
        the monitor."""
        medium.advance(self.config.season.seconds)
        medium.place({node.node_id: places[node.node_id - 1] for node in nodes})
        start = medium.clock
        live = [node for node in nodes if node.node_id in self.alive]
        for node in live:
            node.begin()
            medium.wake(node.node_id)

        def over() -> bool:
            return all(n.finished or not medium.alive(n.node_id) for n in live)

        medium.run(over, start + 2 * self._longest_mating_season)
        stats = medium.stats
        c.publish(MATING, json.dumps({
            "generation": g, "alive": sorted(self.alive), "over": over(),
            "seconds": medium.clock - start, "sent": stats.sent, "collided": stats.collided,
            "lost": stats.lost, "damaged": stats.damaged,
            "dropped": sum(node.dropped for node in nodes)}))
        medium.settle()

    @cached_property
    def _longest_mating_season(self) -> float:
        """The population's bound on a mating season (s), worked out once per run."""
        layout = ChromosomeLayout(network_spec(self.config).total_bits)
        rules = mating_rules(self.config, replicate_seed(self.config.experiment.seed, 0), layout)
        return rules.longest_season()

    def _await_monitor(self, inbox: Inbox) -> None:
        deadline = time.monotonic() + self.first_silence
        while time.monotonic() < deadline:
            got = inbox.get(deadline - time.monotonic())
            if got and got[0] == MONITOR_STATUS:
                return
        raise ProcessError("no monitor reported on the broker")

    def _await_ready(self, inbox: Inbox, g: int) -> dict[int, tuple[int, int, int]]:
        """Each live robot's speed levels for generation g; the silent ones die."""
        ready: dict[int, tuple[int, int, int]] = {}
        wait = self.first_silence if g == 0 else self.silence + self._mating_bound()
        deadline = time.monotonic() + wait
        while set(ready) < self.alive and time.monotonic() < deadline:
            got = inbox.get(deadline - time.monotonic())
            found = got and report_of(*got)
            if found and found[1].get("event") == "ready" and found[1].get("generation") == g:
                levels = found[1].get("levels")
                if isinstance(levels, list) and len(levels) == 3 and all(
                        isinstance(v, int) and 0 <= v <= MAX_SPEED_LEVEL for v in levels):
                    ready[found[0]] = tuple(levels)
        self.alive &= set(ready)
        return ready

    def _mating_bound(self) -> float:
        if self.lockstep:
            return 0.0  # the mating season is over before the world waits
        return 2 * self._longest_mating_season * self.time_scale + MATING_DELAY

    def _working_season(self, c: Link, inbox: Inbox, world, ready: dict) -> None:
        robots = self.config.population.robots
        levels = np.array([[ready.get(i, (0, 0, 0)) for i in range(1, robots + 1)]])
        world.configure(tables=np.zeros((1, robots, CODE_COUNT), dtype=np.uint8),
                        enabled=np.ones((1, robots, 8), dtype=bool), levels=levels)
        score, distance = world.begin_season(self.config.season_steps)
        rec = buffers(Recording(1, (0,)), 1, robots, 1)
        executed, collided = [NONE] * robots, [False] * robots
        commands = [0] * robots
        steps = self.config.season_steps
        period = self.config.season.step * self.time_scale
        start = time.monotonic()
        for t in range(steps):
            codes = world.read_sensors()[0]
            ask = {i: Senses(t, int(codes[i - 1]), executed[i - 1], collided[i - 1], False,
                             0.0).pack() for i in range(1, robots + 1)}
            until = start + (t + 1) * period if not self.lockstep else None
            for i, command in self._commands(c, inbox, t, ask, until).items():
                commands[i - 1] = command
            for r in range(robots):
                if r + 1 not in self.alive:
                    world.levels[0, r] = 0  # a dead robot's body stops where it is
            for r in range(robots):
                world.tables[0, r, codes[r]] = commands[r]
            before = world.status[0, :, COLLISIONS].copy()
            world.step(1, score, distance, rec)
            executed = [int(v) for v in rec[3][0, 0]]
            collided = [bool(v) for v in world.status[0, :, COLLISIONS] > before]
            if until is not None:
                time.sleep(max(0.0, until - time.monotonic()))
        mating_at = time.time() + MATING_DELAY
        for i in sorted(self.alive):
            c.publish(senses_topic(i), Senses(steps, 0, executed[i - 1], collided[i - 1],
                                              True, mating_at).pack())
        seen = world.exploration()
        live = [i in self.alive for i in range(1, robots + 1)]
        c.publish(SEASON, json.dumps({
            "alive": sorted(self.alive),
            "collisions": world.status[0, :, COLLISIONS].tolist(),
            "distance": distance[0].tolist(),
            "command_steps": score[0, :, -(COMMAND_COUNT + 1):].tolist(),
            "lockstep": self.lockstep,
            "coverage": seen.coverage[0].tolist(),
            "loop_share": [finite_or_none(v) for v in seen.loop_share[0]],
            "joint_coverage": joint_coverage(seen.visited[0], world.reachable, live)}))

    def _commands(self, c: Link, inbox: Inbox, t: int, ask: dict[int, bytes],
                  until: float | None) -> dict[int, int]:
        """Send step t's readings and gather the commands that come back (lock-step: from
        every live robot, asking again every ASK_AGAIN s, a robot silent for `silence` s
        being dead; real time: what arrives by `until`)."""
        answered: dict[int, int] = {}
        deadline = until if until is not None else time.monotonic() + self.silence
        asked = 0.0
        while set(answered) < self.alive:
            now = time.monotonic()
            if now - asked >= ASK_AGAIN and (until is None or asked == 0.0):
                for i in sorted(self.alive - set(answered)):
                    c.publish(senses_topic(i), ask[i], qos=0)
                asked = now
            got = inbox.get(min(deadline, asked + ASK_AGAIN) - now)
            if got is None:
                if time.monotonic() < deadline:
                    continue
                if until is None:
                    self.alive &= set(answered)
                break
            robot = robot_of(got[0], "motors")
            try:
                motors = Motors.unpack(got[1])
            except ValueError:
                continue
            if robot is not None and motors.step == t and motors.command < COMMAND_COUNT:
                answered[robot] = motors.command
        return answered
