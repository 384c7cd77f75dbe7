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

import json
import queue
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

import paho.mqtt.client as mqtt

from embevo.commands import TRAVEL_COMMANDS
from embevo.fitness import FitnessRules
from embevo.radio.mqtt import Broker, BrokerError, MqttRadio, drive, nodelay
from embevo.robot.robot import Robot
from embevo.robot.supervisor import Supervisor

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
        try:
            self.client.connect(self.broker.host, self.broker.port, keepalive=10)
            nodelay(self.client)
        except OSError as error:
            raise BrokerError(f"no broker at {self.broker.url}: {error.strerror or error}") \
                from None
        self.client.loop_start()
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
    last_step, last_command = -1, 0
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
            supervisor.step(senses.executed, moving(robot, senses.executed), senses.collided)
        if senses.last:
            return senses
        last_command = robot.command(senses.code)
        body.command(senses.step, last_command)


def run_robot(robot: Robot, radio: MqttRadio, body: BodyLink, rules: FitnessRules,
              step_seconds: float, idle: float = 60.0) -> int:
    """The robot's life until the world ends the run: generations lived."""
    supervisor = Supervisor(rules, step_seconds)
    control = robot.evolution
    generation = 0
    while True:
        def hello(g: int = generation) -> None:
            body.report(event="ready", generation=g, levels=list(robot.motor_drive.levels))

        end = working_season(robot, body, supervisor, idle, hello)
        if end is None:
            return generation
        evaluated = "".join(map(str, robot.chromosome.tolist()))
        time.sleep(max(0.0, end.mating_at - time.time()))
        control.end_working_season(generation, supervisor.fitness)
        bound = 2 * control.rules.longest_season()
        drive(control, radio, lambda: control.finished, radio.now() + bound)
        outcome = control.outcomes[-1]
        body.report(event="mated", generation=generation, fitness=outcome.fitness,
                    score=outcome.score, role=outcome.role, partner=outcome.partner,
                    chromosome=evaluated,
                    mask="" if control.marked is None else
                    "".join(map(str, control.marked.astype(int).tolist())),
                    damaged=control.counters.damaged)
        control.outcomes.clear()
        robot.reconfigure()
        generation += 1
