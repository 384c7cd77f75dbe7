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
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import paho.mqtt.client as mqtt

from embevo.commands import TRAVEL_COMMANDS
from embevo.fitness import COMMAND_SET_FIELDS, FitnessRules
from embevo.genome import PER_FULL_SPEED
from embevo.radio.frames import Channel
from embevo.radio.lockstep import LockstepRadio
from embevo.radio.mqtt import (
    Broker,
    BrokerError,
    LinkFaults,
    MqttRadio,
    connect,
    drive,
    nodelay,
)
from embevo.radio.transport import Transport
from embevo.ramnet import NetworkSpec
from embevo.robot.evolution import MatingRules
from embevo.robot.robot import Robot
from embevo.robot.supervisor import Supervisor
from embevo.seeding import generator
from embevo.selection import make_strategy

SENSES = struct.Struct(">IHBBBd")
"""World to robot, each control period: step, sensor code, the command the motors
executed in the last period (NONE before the first), whether the bumper hit something
then, whether the working season is over, and (then) the wall-clock time its mating
season begins."""
MOTORS = struct.Struct(">IB")
"""Robot to world: step, navigation command."""
NONE = 0xFF
ROOT = "embevo"
HELLO_EVERY = 1.0
"""Seconds between a waiting robot's `ready` reports."""


def senses_topic(robot_id: int) -> str:
    return f"{ROOT}/robot/{robot_id}/senses"


def motors_topic(robot_id: int) -> str:
    return f"{ROOT}/robot/{robot_id}/motors"


def status_topic(robot_id: int) -> str:
    return f"{ROOT}/robot/{robot_id}/status"


EVENTS = f"{ROOT}/world/events"
"""The world's announcements to every process: the run's end."""


@dataclass(frozen=True)
class Senses:
    step: int
    code: int
    executed: int
    collided: bool
    last: bool
    mating_at: float

    @classmethod
    def unpack(cls, data: bytes) -> Senses:
        step, code, executed, collided, last, at = SENSES.unpack(data)
        return cls(step, code, executed, bool(collided), bool(last), at)

    def pack(self) -> bytes:
        return SENSES.pack(self.step, self.code, self.executed, self.collided, self.last,
                           self.mating_at)


class BodyLink:
    """The robot's sensors, bumper and motors as topics on the broker."""

    def __init__(self, robot_id: int, broker: Broker) -> None:
        self.robot_id, self.broker = robot_id, broker
        self.inbox: queue.Queue[bytes | None] = queue.Queue()
        self.ready = queue.Queue()
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2,
                                  client_id=f"embevo-body-{robot_id}-{id(self):x}",
                                  protocol=mqtt.MQTTv5)
        self.client.on_connect = self._on_connect
        self.client.on_subscribe = lambda *args: self.ready.put(True)
        self.client.on_message = self._on_message
        self.client.reconnect_delay_set(min_delay=1, max_delay=2)

    def open(self, timeout: float = 10.0) -> BodyLink:
        connect(self.client, self.broker)
        try:
            self.ready.get(timeout=timeout)
        except queue.Empty:
            raise BrokerError(f"the broker at {self.broker.url} did not answer") from None
        return self

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()

    def _on_connect(self, client, userdata, flags, reason, properties) -> None:
        if not reason.is_failure:
            nodelay(client)
            client.subscribe([(senses_topic(self.robot_id), 1), (EVENTS, 1)])

    def _on_message(self, client, userdata, message) -> None:
        self.inbox.put(None if message.topic == EVENTS else bytes(message.payload))

    def command(self, step: int, command: int) -> None:
        self.client.publish(motors_topic(self.robot_id), MOTORS.pack(step, command), qos=1)

    def report(self, **status: object) -> None:
        self.client.publish(status_topic(self.robot_id), json.dumps(status), qos=1)


def moving(robot: Robot, executed: int) -> bool:
    """Whether an executed command moves the robot's centre (the supervisor's rule 2)."""
    return executed in TRAVEL_COMMANDS and robot.motor_drive.levels[0] > 0


def fast_share(robot: Robot) -> float:
    """The robot's Fast level as a share of full speed (the cruise fitness reads it)."""
    return robot.motor_drive.velocities[0] * PER_FULL_SPEED


def working_season(robot: Robot, body: BodyLink, supervisor: Supervisor, idle: float,
                   hello: Callable[[], None]) -> Senses | None:
    """One working season: read the sensors, command the motors, score each period.
    Until the first reading comes, `hello` is said every HELLO_EVERY s (the world may
    have come later than the robot). The last message of the season, or None: the run
    is over, or the world went silent for `idle` s."""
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
        except struct.error:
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
        last_command = robot.command(senses.code)
        body.command(senses.step, last_command)


def robot_from_birth(birth: dict, transport: Transport) -> Robot:
    """The robot a birth record (`experiment.processes.robot_birth`) describes, on the
    radio `transport`: its id, network and connectivity, its first chromosome, the
    mating rules its population agreed on, and the path of its own random stream."""
    spec = NetworkSpec(**birth["network"])
    m = birth["mating"]
    rules = MatingRules(
        robots=m["robots"], strategy=make_strategy(m["selection"], **m["selection_params"]),
        mutation_rate=m["mutation_rate"], evolvable=bits_of(m["evolvable"]).astype(bool),
        back_mutation=m["back_mutation"], back_mutation_keeps_rate=m["keeps_rate"],
        shared_seed=m["shared_seed"],
        channel=Channel(bit_rate=m["bit_rate"], bits_per_byte=m["bits_per_byte"]))
    return Robot(birth["robot"], spec, np.array(birth["connectivity"], dtype=np.int64), rules,
                 bits_of(birth["chromosome"]), transport, generator(*birth["rng_path"]),
                 speeds_evolved=birth["speeds_evolved"])


def fitness_rules_of(birth: dict) -> FitnessRules:
    data = dict(birth["fitness"])
    for name in COMMAND_SET_FIELDS:
        data[name] = frozenset(data[name])
    return FitnessRules(**data)


def bits_of(text: str) -> np.ndarray:
    """A bit string ("0110...") as a uint8 array; a ValueError for anything else."""
    if not set(text) <= {"0", "1"}:
        raise ValueError("a bit string holds only 0 and 1")
    return np.frombuffer(text.encode(), dtype=np.uint8) - ord("0")


def live(birth: dict, broker: Broker, epoch: float | None, time_scale: float,
         faults: LinkFaults | None = None, lockstep: bool = True) -> int:
    """Be born from `birth`, open the radio and the body link on `broker`, and live until
    the world ends the run; the generations lived. In lock-step the radio is a node of
    the air the world simulates; in real time it is the broker's shared topic, on the
    wall clock (with `faults` on what it receives)."""
    radio: MqttRadio | LockstepRadio
    if lockstep:
        radio = LockstepRadio(birth["robot"], broker).open()
    else:
        radio_faults = faults or LinkFaults(birth["radio"]["loss"],
                                            birth["radio"]["corruption"])
        radio = MqttRadio(birth["robot"], broker,
                          Channel(bit_rate=birth["mating"]["bit_rate"]), time_scale,
                          radio_faults, generator(*birth["link_rng_path"]),
                          epoch=epoch).open()
    body = BodyLink(birth["robot"], broker).open()
    try:
        return run_robot(robot_from_birth(birth, radio), radio, body, fitness_rules_of(birth),
                         birth["step_seconds"])
    finally:
        body.close()
        radio.close()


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
    try:
        with open(args.birth, encoding="utf-8") as file:
            birth = json.load(file)
        if args.time_scale <= 0:
            raise ValueError(f"--time-scale must be positive, got {args.time_scale}")
        live(birth, Broker.parse(args.broker), args.epoch, args.time_scale,
             lockstep=not args.real_time)
    except (OSError, ValueError, KeyError, TypeError) as error:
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
              rules: FitnessRules, step_seconds: float, idle: float = 60.0) -> int:
    """The robot's life until the world ends the run: generations lived."""
    supervisor = Supervisor(rules, step_seconds)
    supervisor.prepare()  # compiled before the first `ready`, not at the first period
    control = robot.evolution
    generation = 0
    while True:
        def hello(g: int = generation) -> None:
            body.report(event="ready", generation=g, levels=list(robot.motor_drive.levels))

        end = working_season(robot, body, supervisor, idle, hello)
        if end is None:
            return generation
        evaluated = "".join(map(str, robot.chromosome.tolist()))
        if not mating_season(robot, radio, end, generation, supervisor.fitness, idle) \
                or not control.outcomes:
            return generation
        outcome = control.outcomes[-1]
        body.report(event="mated", generation=generation, fitness=outcome.fitness,
                    score=outcome.score, role=outcome.role, partner=outcome.partner,
                    chromosome=evaluated,
                    mask="" if control.marked is None else
                    "".join(map(str, control.marked.astype(int).tolist())),
                    damaged=control.counters.damaged,
                    dropped=getattr(radio, "dropped", 0))
        control.outcomes.clear()
        robot.reconfigure()
        generation += 1


if __name__ == "__main__":
    main()
