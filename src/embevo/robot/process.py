"""One robot as its own process: the chapter's loop, with nothing but its own body and
its radio.

The body link is the robot's wiring to its sensors, bumper and motors, carried by MQTT
topics of its own (the world process is what drives them): each control period the robot
is given its 16-line sensor code, with what its motors executed in the last period and
whether its bumper hit something then; it answers with its navigation command. Its
supervisor scores every period from those. When the world says the working season is
over, the robot's evolutionary control runs the mating season on the radio, and the
robot reconfigures from its new chromosome. It reports its state on its status topic,
where the monitor hears it. It imports nothing from the world, the experiment or the
monitor.
"""

from __future__ import annotations

import argparse
import json
import queue
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from embevo.commands import TRAVEL_COMMANDS
from embevo.firmware.toolchain import ToolchainError
from embevo.fitness import FitnessRules
from embevo.genome import PER_FULL_SPEED
from embevo.radio.birth import Birth, bit_string, bits_of
from embevo.radio.link import Broker, Link
from embevo.radio.lockstep import LockstepRadio
from embevo.radio.mqtt import LinkFaults, MqttRadio, drive
from embevo.radio.transport import Transport
from embevo.radio.wire import EVENTS, NONE, Motors, Senses, motors_topic, senses_topic, status_topic
from embevo.robot.compiled_navigation import CompiledNavigation
from embevo.robot.evolution import MatingRules
from embevo.robot.robot import Robot
from embevo.robot.supervisor import Supervisor
from embevo.seeding import generator
from embevo.selection import make_strategy
from embevo.stopping import stop_on

HELLO_EVERY = 1.0
"""Seconds between a waiting robot's `ready` reports."""


class BodyLink:
    """The robot's sensors, bumper and motors as topics on the broker: its senses in
    `inbox` (None when the world ends the run)."""

    def __init__(self, robot_id: int, broker: Broker) -> None:
        self.robot_id = robot_id
        self.inbox: queue.Queue[bytes | None] = queue.Queue()
        self.link = Link(f"body-{robot_id}", broker, [senses_topic(robot_id), EVENTS],
                         lambda topic, data: self.inbox.put(None if topic == EVENTS else data))

    def open(self, timeout: float = 10.0) -> BodyLink:
        self.link.open(timeout)
        return self

    def close(self) -> None:
        self.link.close()

    def command(self, step: int, command: int) -> None:
        self.link.publish(motors_topic(self.robot_id), Motors(step, command).pack())

    def report(self, **status: object) -> None:
        self.link.publish(status_topic(self.robot_id), json.dumps(status))


def moving(robot: Robot, executed: int) -> bool:
    """Whether an executed command moves the robot's centre (the supervisor's rule 2)."""
    return executed in TRAVEL_COMMANDS and robot.motor_drive.levels[0] > 0


def fast_share(robot: Robot) -> float:
    """The robot's Fast level as a share of full speed (the cruise fitness reads it)."""
    return robot.motor_drive.velocities[0] * PER_FULL_SPEED


def working_season(robot: Robot, body: BodyLink, supervisor: Supervisor, idle: float,
                   hello: Callable[[], None],
                   decide: Callable[[int], int] | None = None) -> Senses | None:
    """One working season: read the sensors, command the motors (`decide`'s command for
    each reading, the robot's own navigation control's if None), score each period.
    Until the first reading comes, `hello` is said every HELLO_EVERY s (the world may
    have come later than the robot). The last message of the season, or None: the run
    is over, or the world went silent for `idle` s."""
    decide = decide or robot.command
    supervisor.new_season()
    hello()
    silent_since = time.monotonic()
    started = False
    last_step, last_command, last_lines = -1, 0, 0
    while True:
        try:
            data = body.inbox.get(timeout=HELLO_EVERY)
        except queue.Empty:
            if time.monotonic() - silent_since > idle:
                return None
            if not started:
                hello()
            continue
        silent_since, started = time.monotonic(), True
        if data is None:
            return None
        try:
            senses = Senses.unpack(data)
        except ValueError:
            continue
        if senses.step <= last_step:
            if senses.step == last_step and not senses.last:
                body.command(last_step, last_command)  # the world asks again: say it again
            continue
        last_step = senses.step
        if senses.executed != NONE:
            supervisor.step(senses.executed, moving(robot, senses.executed), senses.collided,
                            last_lines, fast_share(robot))
        if senses.last:
            return senses
        last_lines = robot.sensor_module.lines(senses.code)
        last_command = decide(senses.code)
        body.command(senses.step, last_command)


def robot_from_birth(birth: Birth, transport: Transport) -> Robot:
    """The robot a birth record describes, on the radio `transport`."""
    m = birth.mating
    rules = MatingRules(
        robots=m.robots, strategy=make_strategy(m.selection, **m.selection_params),
        mutation_rate=m.mutation_rate, evolvable=bits_of(m.evolvable).astype(bool),
        back_mutation=m.back_mutation, back_mutation_keeps_rate=m.keeps_rate,
        shared_seed=m.shared_seed, channel=m.channel, protocol=m.protocol, window=m.window,
        hops=m.hops)
    return Robot(birth.robot, birth.network, np.array(birth.connectivity, dtype=np.int64),
                 rules, bits_of(birth.chromosome), transport, generator(*birth.rng_path),
                 speeds_evolved=birth.speeds_evolved)


def live(birth: Birth, broker: Broker, epoch: float | None, time_scale: float,
         faults: LinkFaults | None = None, lockstep: bool = True) -> int:
    """Be born from `birth`, open the radio and the body link on `broker`, and live until
    the world ends the run; the generations lived. In lock-step the radio is a node of
    the air the world simulates; in real time it is the broker's shared topic, on the
    wall clock (with `faults` on what it receives)."""
    radio: MqttRadio | LockstepRadio
    if lockstep:
        radio = LockstepRadio(birth.robot, broker).open()
    else:
        radio = MqttRadio(birth.robot, broker, birth.mating.channel, time_scale,
                          faults or birth.radio, generator(*birth.link_rng_path),
                          epoch=epoch).open()
    body = BodyLink(birth.robot, broker).open()
    try:
        robot = robot_from_birth(birth, radio)
        if birth.controller != "c":
            return run_robot(robot, radio, body, birth.fitness, birth.step_seconds)
        with tempfile.TemporaryDirectory(prefix=f"embevo-robot-{birth.robot}-",
                                         ignore_cleanup_errors=True) as builds:
            compiled = CompiledNavigation(birth.network, robot.navigation.connectivity,
                                          birth.speeds_evolved, Path(builds))
            return run_robot(robot, radio, body, birth.fitness, birth.step_seconds,
                             compiled=compiled)
    finally:
        body.close()
        radio.close()


def _exit_on_terminate(signum: int) -> SystemExit:
    """SIGTERM (the driver stopping its children) as an exit, so that the robot's radio
    links close and its C builds' folder is removed."""
    return SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> None:
    """`python -m embevo.robot.process --birth FILE --broker URL`: one robot, with nothing
    loaded but the robot's own code, its radio and the pure core."""
    parser = argparse.ArgumentParser(prog="python -m embevo.robot.process",
                                     description=main.__doc__)
    parser.add_argument("--birth", required=True, help="the robot's birth record (JSON)")
    parser.add_argument("--broker", required=True, help="mqtt://HOST:PORT")
    parser.add_argument("--epoch", type=float, default=None, help="the run's clock origin")
    parser.add_argument("--time-scale", type=float, default=1.0)
    parser.add_argument("--real-time", action="store_true",
                        help="the radio on the broker's shared topic and the wall clock, "
                             "not on the world's air in lock-step")
    args = parser.parse_args(argv)
    stop_on(signal.SIGTERM, _exit_on_terminate)
    try:
        with open(args.birth, "rb") as file:
            birth = Birth.from_json(file.read())
        if args.time_scale <= 0:
            raise ValueError(f"--time-scale must be positive, got {args.time_scale}")
        live(birth, Broker.parse(args.broker), args.epoch, args.time_scale,
             lockstep=not args.real_time)
    except (OSError, ValueError, ToolchainError) as error:
        sys.stderr.write(f"error: {args.birth}: {error}\n")
        raise SystemExit(2) from None


def mating_season(robot: Robot, radio: MqttRadio | LockstepRadio, end: Senses,
                  generation: int, fitness: int, idle: float) -> bool:
    """The robot's part of one mating season, on its radio; False if the world went
    silent (the run is over for this robot)."""
    control = robot.evolution
    if isinstance(radio, LockstepRadio):
        return radio.serve(control, lambda: control.end_working_season(generation, fitness),
                           lambda: control.finished, idle)
    time.sleep(max(0.0, end.mating_at - time.time()))
    control.end_working_season(generation, fitness)
    drive(control, radio, lambda: control.finished,
          radio.now() + 2 * control.rules.longest_season())
    return True


def run_robot(robot: Robot, radio: MqttRadio | LockstepRadio, body: BodyLink,
              rules: FitnessRules, step_seconds: float, idle: float = 60.0,
              compiled: CompiledNavigation | None = None) -> int:
    """The robot's life until the world ends the run: generations lived. With
    `compiled`, the robot decides with its exported C, rebuilt from each chromosome."""
    supervisor = Supervisor(rules, step_seconds)
    if compiled is not None:
        compiled.configure(robot.chromosome)
    supervisor.prepare()  # compiled before the first `ready`, not at the first period
    control = robot.evolution
    generation = 0
    while True:
        def hello(g: int = generation) -> None:
            body.report(event="ready", generation=g, levels=list(robot.motor_drive.levels))

        end = working_season(robot, body, supervisor, idle, hello,
                             None if compiled is None else compiled.command)
        if end is None:
            return generation
        evaluated = bit_string(robot.chromosome)
        if not mating_season(robot, radio, end, generation, supervisor.fitness, idle) \
                or not control.outcomes:
            return generation
        outcome = control.outcomes[-1]
        body.report(event="mated", generation=generation, fitness=outcome.fitness,
                    score=outcome.score, role=outcome.role, partner=outcome.partner,
                    chromosome=evaluated,
                    mask="" if control.marked is None else bit_string(control.marked),
                    damaged=control.counters.damaged,
                    dropped=getattr(radio, "dropped", 0))
        control.outcomes.clear()
        robot.reconfigure()
        if compiled is not None:
            compiled.configure(robot.chromosome)
        generation += 1


if __name__ == "__main__":
    main()
