"""The robots as separate processes: the world process, the monitor process, and the
driver that starts them all (and mosquitto), waits, and stops them by PID.

The world process simulates the bodies and nothing else. Each control period it reads
every robot's sensors, sends each robot its own code (with what its motors did and whether
its bumper hit something in the last period), waits for each robot's command (lock-step:
as long as it takes; real time: until the period's end, a late robot keeping its last
command), and moves the bodies one period. A robot that stays silent for `silence`
seconds is dead: its body stops where it is. The robots score themselves and breed over
the radio topic; the monitor process hears the radio and every robot's reports and writes
the records, as the chapter's monitor PC did.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import getpass
import json
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import paho.mqtt.client as mqtt

from embevo import __version__
from embevo.commands import COMMAND_COUNT
from embevo.experiment import runfolder
from embevo.experiment.config import Config
from embevo.experiment.runner import (
    mating_rules,
    network_spec,
    new_medium,
    new_robot,
    new_world,
    replicate_connectivity,
    strategy_params,
)
from embevo.fitness import COMMAND_SET_FIELDS
from embevo.genome import MAX_SPEED_LEVEL, ChromosomeLayout
from embevo.monitor.store import (
    STORE_NAME,
    FrameRecord,
    RobotRecord,
    SeasonRecord,
    Store,
    StoreError,
    finite_or_none,
)
from embevo.radio.frames import Channel, FrameError, decode
from embevo.radio.lockstep import HEARD, HEARD_TOPIC, RemoteNode, answer_topic
from embevo.radio.medium import SimMedium
from embevo.radio.mqtt import TOPIC, Broker, BrokerError, connect, nodelay, probe
from embevo.ramnet import CODE_COUNT
from embevo.robot.process import (
    EVENTS,
    MOTORS,
    NONE,
    ROOT,
    Senses,
    senses_topic,
)
from embevo.seeding import child
from embevo.world.arena import load_arena
from embevo.world.exploration import joint_coverage
from embevo.world.recording import Recording, buffers
from embevo.world.season import COLLISIONS

MONITOR_STATUS = f"{ROOT}/monitor/status"
MATING_TOPIC = f"{ROOT}/world/mating"
"""The world's radio counts of a lock-step mating season, for the monitor."""
PROCESSES_NAME = "processes.json"
"""In a process run's folder: the broker and the PID of each process it started."""
ASK_AGAIN = 0.5
"""Wall seconds after which the world sends a step's readings again to the robots that
have not answered (a reading lost while the broker was away)."""
MATING_DELAY = 0.5
"""Wall seconds between the end of a working season and the first STOP: every robot is
waiting for STOP by then."""


class ProcessError(RuntimeError):
    """A process run that cannot go on; the message is one line."""


def client(name: str, broker: Broker) -> mqtt.Client:
    """A connected paho client (its loop running), or a BrokerError."""
    c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2,
                    client_id=f"embevo-{name}-{os.getpid()}", protocol=mqtt.MQTTv5)
    c.reconnect_delay_set(min_delay=1, max_delay=2)
    connect(c, broker)
    return c


class Inbox:
    """Messages of the topics a client subscribed to, as (topic, payload), in order."""

    def __init__(self, c: mqtt.Client, topics: list[str], apart: tuple[str, ...] = ()) -> None:
        self.queue: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self.apart: dict[str, queue.Queue[bytes]] = {t: queue.Queue() for t in apart}
        topics = [*topics, *apart]
        subscribed = queue.Queue()

        def on_connect(cl, userdata, flags, reason, properties) -> None:
            if not reason.is_failure:
                nodelay(cl)
                cl.subscribe([(t, 1) for t in topics])

        c.on_connect = on_connect
        c.on_subscribe = lambda *args: subscribed.put(True)
        c.on_message = self._on_message
        c.subscribe([(t, 1) for t in topics])
        try:
            subscribed.get(timeout=10)
        except queue.Empty:
            raise BrokerError("the broker did not take the subscriptions") from None

    def _on_message(self, cl, userdata, m) -> None:
        apart = self.apart.get(m.topic)
        if apart is not None:
            apart.put(bytes(m.payload))
        else:
            self.queue.put((m.topic, bytes(m.payload)))

    def get(self, timeout: float) -> tuple[str, bytes] | None:
        try:
            return self.queue.get(timeout=max(0.0, timeout))
        except queue.Empty:
            return None

    def get_apart(self, topic: str, timeout: float) -> bytes | None:
        """The next message of a topic kept apart (a robot's answers on the air)."""
        try:
            return self.apart[topic].get(timeout=max(0.0, timeout))
        except queue.Empty:
            return None


def status_of(topic: str, payload: bytes) -> tuple[int, dict] | None:
    """(robot id, report) of a robot's status message; None for anything else."""
    parts = topic.split("/")
    if len(parts) != 4 or parts[1] != "robot" or parts[3] != "status":
        return None
    try:
        robot, report = int(parts[2]), json.loads(payload)
    except (ValueError, TypeError):
        return None
    return (robot, report) if isinstance(report, dict) else None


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
        c = client("world", self.broker)
        topics = [f"{ROOT}/robot/{i}/{kind}" for i in range(1, robots + 1)
                  for kind in ("motors", "status")]
        inbox = Inbox(c, [*topics, MONITOR_STATUS],
                      tuple(answer_topic(i) for i in range(1, robots + 1)) if self.lockstep
                      else ())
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
                    self._mating_season(c, g, *air)
                done += 1
            return done
        finally:
            c.publish(EVENTS, json.dumps({"event": "end"}), qos=1).wait_for_publish(5)
            c.disconnect()
            c.loop_stop()

    def _air(self, c: mqtt.Client, inbox: Inbox) -> tuple[SimMedium, list[RemoteNode]]:
        """The replicate's radio medium, as in a one-process run, with every robot's radio
        a remote node on it and the monitor's receiver listening."""
        medium = new_medium(self.config, 0)
        medium.listen(lambda data, when, collided: c.publish(
            HEARD_TOPIC, HEARD.pack(when, collided) + data, qos=1))
        nodes = [RemoteNode(i, medium, lambda topic, cue: c.publish(topic, cue, qos=1),
                            lambda i, wait: inbox.get_apart(answer_topic(i), wait),
                            self.silence, self.alive.discard)
                 for i in range(1, self.config.population.robots + 1)]
        for node in nodes:
            medium.attach(node)
        return medium, nodes

    def _mating_season(self, c: mqtt.Client, g: int, medium: SimMedium,
                       nodes: list[RemoteNode]) -> None:
        """Generation g's mating season on the simulated air (lock-step), as the runner's
        `run_mating_season` drives it; its radio counts go to the monitor."""
        medium.advance(self.config.season.seconds)
        start = medium.clock
        live = [node for node in nodes if node.node_id in self.alive]
        for node in live:
            node.begin()
            medium.wake(node.node_id)

        def over() -> bool:
            return all(n.finished or not medium.alive(n.node_id) for n in live)

        medium.run(over, start + 2 * self._rules().longest_season())
        stats = medium.stats
        c.publish(MATING_TOPIC, json.dumps({
            "generation": g, "alive": sorted(self.alive), "over": over(),
            "seconds": medium.clock - start, "sent": stats.sent, "collided": stats.collided,
            "lost": stats.lost, "damaged": stats.damaged,
            "dropped": sum(node.dropped for node in nodes)}), qos=1)
        medium.settle()

    def _rules(self):
        layout = ChromosomeLayout(network_spec(self.config).total_bits)
        return mating_rules(self.config, child(self.config.experiment.seed, 0), layout)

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
            found = got and status_of(*got)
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
        return 2 * self._rules().longest_season() * self.time_scale + MATING_DELAY

    def _working_season(self, c: mqtt.Client, inbox: Inbox, world, ready: dict) -> None:
        robots = self.config.population.robots
        levels = np.array([[ready.get(i, (0, 0, 0)) for i in range(1, robots + 1)]])
        world.configure(tables=np.zeros((1, robots, CODE_COUNT), dtype=np.uint8),
                        enabled=np.ones((1, robots, 8), dtype=bool), levels=levels)
        score, distance = world.begin_season()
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
                                              True, mating_at).pack(), qos=1)
        seen = world.exploration()
        live = [i in self.alive for i in range(1, robots + 1)]
        c.publish(f"{ROOT}/world/season", json.dumps({
            "alive": sorted(self.alive),
            "collisions": world.status[0, :, COLLISIONS].tolist(),
            "distance": distance[0].tolist(),
            "command_steps": score[0, :, -(COMMAND_COUNT + 1):].tolist(),
            "lockstep": self.lockstep,
            "coverage": seen.coverage[0].tolist(),
            "loop_share": [finite_or_none(v) for v in seen.loop_share[0]],
            "joint_coverage": joint_coverage(seen.visited[0].reshape(robots, -1),
                                             world.reachable, live)}), qos=1)

    def _commands(self, c: mqtt.Client, inbox: Inbox, t: int, ask: dict[int, bytes],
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
            topic, payload = got
            parts = topic.split("/")
            if len(parts) == 4 and parts[3] == "motors" and len(payload) == MOTORS.size:
                step, command = MOTORS.unpack(payload)
                if step == t and command < COMMAND_COUNT:
                    answered[int(parts[2])] = command
        return answered


@dataclass
class MonitorProcess:
    """Hears the radio, the world and every robot's reports; writes the store."""

    config: Config
    broker: Broker
    out: Path
    time_scale: float = 1.0
    silence: float = 10.0

    def run(self) -> int:
        """Generations recorded."""
        config = self.config
        robots = config.population.robots
        arena = load_arena(config.world.arena, robots)
        store = Store.create(self.out / STORE_NAME, {
            "config": config.model_dump(mode="json"), "arena": arena.layout.model_dump(
                mode="json"), "embevo": __version__, "replicates": [0], "processes": True})
        c = client("monitor", self.broker)
        inbox = Inbox(c, [TOPIC, HEARD_TOPIC, f"{ROOT}/robot/+/status", f"{ROOT}/world/season",
                          MATING_TOPIC, EVENTS])
        c.publish(MONITOR_STATUS, json.dumps({"event": "ready"}), qos=1, retain=True)
        channel = Channel(bit_rate=config.radio.bit_rate)
        done, self._ended, self.dropped = 0, False, {}
        try:
            while not self._ended and (
                    g := self._generation(inbox, store, channel, done, robots)) is not None:
                done = g + 1
                store.note("link_dropped", self.dropped)
        finally:
            c.publish(MONITOR_STATUS, b"", qos=1, retain=True).wait_for_publish(5)
            c.disconnect()
            c.loop_stop()
            store.close()
        return done

    def _generation(self, inbox: Inbox, store: Store, channel: Channel, g: int,
                    robots: int) -> int | None:
        season = None
        while season is None:
            got = inbox.get(3600)
            if got is None or got[0] == EVENTS:
                return None
            if got[0].endswith("/world/season"):
                season = json.loads(got[1])
        lockstep = bool(season.get("lockstep"))
        alive = set(season["alive"])
        mated: dict[int, dict] = {}
        frames: list[FrameRecord] = []
        mating: dict | None = None
        started = time.time()
        while set(mated) < alive or (lockstep and mating is None):
            got = inbox.get(self.silence + 2 * 60 - (time.time() - started))
            if got is None:
                break
            topic, payload = got
            if topic == TOPIC and not lockstep:
                frames.append(self._frame(g, len(frames), payload, time.time(), False))
            elif topic == HEARD_TOPIC and lockstep and len(payload) > HEARD.size:
                when, collided = HEARD.unpack_from(payload)
                frames.append(self._frame(g, len(frames), payload[HEARD.size:], when,
                                          bool(collided)))
            elif topic == MATING_TOPIC and lockstep:
                mating = json.loads(payload)
                alive &= set(mating["alive"])
                self.dropped["world"] = mating["dropped"]
            elif topic == EVENTS:
                self._ended = True  # the world is done; this last mating season goes on
            elif (found := status_of(topic, payload)) and found[1].get("event") == "mated" \
                    and found[1].get("generation") == g and found[0] in alive \
                    and well_formed(found[1]):
                mated[found[0]] = found[1]
                self.dropped[str(found[0])] = found[1].get("dropped", 0)
        rows = [self._row(g, i, mated.get(i), season) for i in range(1, robots + 1)]
        joint = season.get("joint_coverage")
        if mating is not None:
            record = SeasonRecord(0, g, mating["seconds"], mating["sent"], mating["collided"],
                                  mating["lost"], mating["damaged"], joint)
        else:
            length = ((frames[-1].time - frames[0].time) / self.time_scale
                      + channel.airtime(len(frames[-1].data)) if frames else 0.0)
            record = SeasonRecord(0, g, length, len(frames), 0, 0,
                                  sum(f.damaged for f in frames), joint)
        store.write_generation(g, rows, [record], frames, [], b"")
        return g

    @staticmethod
    def _frame(g: int, idx: int, data: bytes, when: float, collided: bool) -> FrameRecord:
        """A frame the monitor heard at `when`; damaged if it collided or does not parse."""
        try:
            frame = decode(data)
            return FrameRecord(0, g, idx, when, frame.source, frame.kind.name, collided, data)
        except FrameError:
            return FrameRecord(0, g, idx, when, -1, "?", True, data)

    @staticmethod
    def _row(g: int, i: int, report: dict | None, season: dict) -> RobotRecord:
        collisions = int(season["collisions"][i - 1])
        distance = float(season["distance"][i - 1])
        steps = tuple(int(n) for n in season["command_steps"][i - 1])
        seen = (season["coverage"][i - 1], season["loop_share"][i - 1])
        if report is None:
            return RobotRecord(0, g, i, 0, 0.0, "dead", None, b"", b"", collisions, distance,
                               steps, *seen)
        bits = bytes(int(ch) for ch in report.get("chromosome", ""))
        mask = bytes(int(ch) for ch in report.get("mask", ""))
        return RobotRecord(0, g, i, int(report["fitness"]), float(report["score"]),
                           str(report["role"]), report.get("partner"), bits, mask, collisions,
                           distance, steps, *seen)


def well_formed(report: dict) -> bool:
    """A robot's `mated` report with every field the records need, of the right type."""
    bits, mask = report.get("chromosome"), report.get("mask", "")
    return (isinstance(report.get("fitness"), int)
            and isinstance(report.get("score"), int | float)
            and isinstance(report.get("role"), str)
            and (report.get("partner") is None or isinstance(report.get("partner"), int))
            and isinstance(bits, str) and set(bits) <= {"0", "1"}
            and isinstance(mask, str) and set(mask) <= {"0", "1"})


def robot_birth(config: Config, robot_id: int, b: int = 0) -> dict:
    """What robot `robot_id` of replicate b is born with, as plain data for its own
    process (`robot.process.robot_from_birth`): the runner's own robot, written down."""
    robot = new_robot(config, b, robot_id, transport=None)
    rules = robot.evolution.rules
    spec = robot.navigation.spec
    fitness = dataclasses.asdict(config.fitness.resolved())
    for name in COMMAND_SET_FIELDS:
        fitness[name] = sorted(fitness[name])
    e = config.evolution
    return {
        "robot": robot_id,
        "network": {"groups": spec.groups, "neurons": spec.neurons, "inputs": spec.inputs},
        "connectivity": replicate_connectivity(config, b).tolist(),
        "chromosome": "".join(map(str, robot.chromosome.tolist())),
        "speeds_evolved": robot.speeds_evolved,
        "mating": {"robots": rules.robots, "selection": e.selection,
                   "selection_params": strategy_params(config),
                   "mutation_rate": rules.mutation_rate,
                   "evolvable": "".join(str(int(v)) for v in rules.evolvable),
                   "back_mutation": rules.back_mutation,
                   "keeps_rate": rules.back_mutation_keeps_rate,
                   "shared_seed": rules.shared_seed, "bit_rate": rules.channel.bit_rate,
                   "bits_per_byte": rules.channel.bits_per_byte},
        "rng_path": [config.experiment.seed, b, 4, robot_id],
        "link_rng_path": [config.experiment.seed, b, 9, robot_id],
        "radio": {"loss": config.radio.loss, "corruption": config.radio.corruption},
        "fitness": fitness, "step_seconds": config.season.step,
    }


def mosquitto_path() -> str | None:
    return shutil.which("mosquitto") or next(
        (p for p in ("/usr/sbin/mosquitto",) if Path(p).exists()), None)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def die_with_parent() -> None:
    """In a child, before it runs: SIGTERM when the process that started it dies (Linux's
    PR_SET_PDEATHSIG), so that a killed driver leaves no robot, world, monitor or
    mosquitto behind."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


PR_SET_PDEATHSIG = 1


def child_process(argv: list[str], **options) -> subprocess.Popen:
    """A child of the driver that dies with it."""
    return subprocess.Popen(argv, preexec_fn=die_with_parent, **options)


@contextlib.contextmanager
def own_broker(folder: Path):
    """A mosquitto of this run's own on 127.0.0.1 and a free port, stopped by PID:
    (broker, its process)."""
    binary = mosquitto_path()
    if binary is None:
        raise ProcessError("no --broker given and mosquitto is not installed "
                           "(apt-get install mosquitto)")
    broker = Broker("127.0.0.1", free_port())
    conf = folder / "mosquitto.conf"
    # `user`: run as whoever started it (as root mosquitto would switch to its own user,
    # which clears the signal it should get when the driver dies)
    conf.write_text(f"listener {broker.port} 127.0.0.1\nallow_anonymous true\n"
                    f"persistence false\nset_tcp_nodelay true\nuser {getpass.getuser()}\n")
    process = child_process([binary, "-c", str(conf)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10
        while True:
            with contextlib.suppress(OSError), socket.create_connection(
                    (broker.host, broker.port), timeout=0.2):
                break
            if time.monotonic() > deadline or process.poll() is not None:
                raise ProcessError(f"mosquitto did not start on {broker.url}")
            time.sleep(0.02)
        yield broker, process
    finally:
        stop(process)


def reachable(broker: Broker) -> None:
    """A ProcessError unless an MQTT broker answers at the broker's address: something
    listens there, and it speaks MQTT."""
    try:
        with socket.create_connection((broker.host, broker.port), timeout=5):
            pass
    except OSError as error:
        raise ProcessError(f"no broker at {broker.url}: {error.strerror or error}") from None
    try:
        probe(broker)
    except BrokerError as error:
        raise ProcessError(str(error)) from None


def stop(process: subprocess.Popen, grace: float = 5.0) -> None:
    """End a child process by its PID: politely, then for good."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(grace)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(grace)


@dataclass(frozen=True)
class ProcessRun:
    """What a process run recorded: generations asked and recorded, and how many robots
    were alive in the last one."""

    asked: int
    recorded: int
    alive_at_end: int

    def problem(self) -> str | None:
        """Why the run fell short, in one line; None if it did not."""
        if self.recorded < self.asked:
            return (f"the run recorded {self.recorded} of {self.asked} generations "
                    f"({self.alive_at_end} robots alive in the last one)")
        if self.alive_at_end == 0:
            return "every robot was dead by the last generation"
        return None


def recorded_so_far(path: Path) -> tuple[int, float, float] | None:
    """(generations recorded, average and best fitness of the last one) of a store being
    written by the monitor; None before its first generation."""
    if not path.is_file():
        return None
    try:
        store = Store.open_readonly(path)
    except StoreError:
        return None
    try:
        rows = store.query("SELECT generation, avg(fitness), max(fitness) FROM robots "
                           "WHERE role != 'dead' GROUP BY generation ORDER BY generation "
                           "DESC LIMIT 1")
        done = store.query("SELECT count(DISTINCT generation) FROM robots")[0][0]
    except StoreError:
        return None
    finally:
        store.close()
    if not done:
        return None
    average, best = (rows[0][1], rows[0][2]) if rows else (0.0, 0.0)
    return int(done), float(average), float(best)


def run_processes(config: Config, out: Path, broker: Broker | None = None,
                  lockstep: bool = True, time_scale: float = 0.25, force: bool = False,
                  starting: Callable[[str], None] = lambda url: None,
                  progress: Callable[[int, float, float], None] | None = None,
                  record: dict | None = None) -> ProcessRun:
    """Run the config's replicate 0 as processes: a monitor, a world and one process per
    robot, on `broker` (or a mosquitto of its own). `starting` is told the broker once
    everything is checked, `progress` each newly recorded generation (count, average and
    best fitness), and `record` (provenance) goes to run.json with this session's
    outcome. Every child dies with the driver."""
    out = Path(out)
    if config.population.controller != "network":
        raise ProcessError(f"population.controller {config.population.controller!r} is a "
                           "reference stepped in the world, not an embedded controller: it "
                           "runs in one process only (embevo run without --processes)")
    refusal = f"{out} already holds a run; use --force to overwrite it"
    runfolder.check_new(out, STORE_NAME, force, refusal)
    if broker is not None:
        reachable(broker)
    elif mosquitto_path() is None:
        raise ProcessError("no --broker given and mosquitto is not installed "
                           "(apt-get install mosquitto)")
    lock = runfolder.claim(out, STORE_NAME, force, refusal)
    outcome, result = "crashed", None
    try:
        runfolder.write_config(out, config, load_arena(
            config.world.arena, config.population.robots).layout.model_dump(mode="json"))
        if record is not None:
            record = runfolder.begin_session(out, record)
        with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
            pids: dict[str, object] = {}
            if broker is None:
                broker, mosquitto = stack.enter_context(own_broker(Path(tmp)))
                pids["mosquitto"] = mosquitto.pid
            starting(broker.url)
            common = ["--broker", broker.url, "--config", str(out / "config.toml")]
            python = [sys.executable, "-m", "embevo"]
            children: list[subprocess.Popen] = []
            stack.callback(lambda: [stop(p) for p in children])
            monitor = child_process([*python, "monitor", *common, "--out", str(out),
                                     "--time-scale", str(time_scale)])
            children.append(monitor)
            epoch = str(time.time())
            births = out / "robots"
            births.mkdir(exist_ok=True)
            for i in range(1, config.population.robots + 1):
                birth = births / f"{i}.json"
                birth.write_text(json.dumps(robot_birth(config, i)))
                children.append(child_process(
                    [sys.executable, "-m", "embevo.robot.process", "--birth", str(birth),
                     "--broker", broker.url, "--epoch", epoch, "--time-scale",
                     str(time_scale), *([] if lockstep else ["--real-time"])]))
            world = child_process([*python, "world", *common, "--time-scale",
                                   str(time_scale), *([] if lockstep else ["--real-time"])])
            children.append(world)
            (out / PROCESSES_NAME).write_text(json.dumps({
                "broker": broker.url, "driver": os.getpid(), **pids, "monitor": monitor.pid,
                "world": world.pid,
                "robots": {str(i): p.pid for i, p in enumerate(children[1:-1], start=1)}},
                indent=1))
            shown = 0
            while world.poll() is None:
                time.sleep(0.5)
                now = recorded_so_far(out / STORE_NAME) if progress else None
                if now is not None and now[0] > shown:
                    shown = now[0]
                    progress(*now)
            if world.returncode != 0:
                raise ProcessError(f"the world process ended with exit code {world.returncode}")
            if monitor.wait(120) != 0:
                raise ProcessError(f"the monitor ended with exit code {monitor.returncode}")
        result = recorded(out / STORE_NAME, config.experiment.generations)
        if progress and result.recorded > shown:
            final = recorded_so_far(out / STORE_NAME)
            if final is not None:
                progress(*final)
        outcome = "finished" if result.problem() is None else "failed"
        return result
    except KeyboardInterrupt:
        outcome = "interrupted"
        raise
    except ProcessError:
        outcome = "failed"
        raise
    finally:
        if record is not None:
            runfolder.end_session(out, record, outcome, result.recorded if result else 0)
        lock.release()


def recorded(path: Path, asked: int) -> ProcessRun:
    """What the monitor's store holds at the end of a process run."""
    store = Store.open_readonly(path)
    try:
        done = store.query("SELECT count(DISTINCT generation) FROM robots")[0][0]
        alive = store.query("SELECT count(*) FROM robots WHERE role != 'dead' AND "
                            "generation = (SELECT max(generation) FROM robots)")[0][0]
    finally:
        store.close()
    return ProcessRun(asked, int(done), int(alive))
