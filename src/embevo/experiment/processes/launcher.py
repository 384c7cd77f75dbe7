"""The driver of a process run: it checks everything, starts mosquitto (unless given a
broker), a monitor, a world and one process per robot, each born from its birth record,
shows progress as the monitor's records grow, and stops them all by PID. Every child
dies with the driver (Linux's PR_SET_PDEATHSIG), so a killed driver leaves nothing
running; `processes.json` names every PID.
"""

from __future__ import annotations

import contextlib
import ctypes
import getpass
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from embevo.experiment import runfolder
from embevo.experiment.builders import new_robots, replicate_connectivity, strategy_params
from embevo.experiment.config import Config
from embevo.experiment.processes import ProcessError
from embevo.firmware.toolchain import ToolchainError, require
from embevo.monitor.records import DEAD
from embevo.monitor.store import STORE_NAME, Store, StoreError
from embevo.radio.birth import CONTROLLERS, Birth, MatingTerms, bit_string
from embevo.radio.link import Broker, BrokerError, probe
from embevo.radio.mqtt import LinkFaults
from embevo.robot.robot import Robot
from embevo.seeding import Stream
from embevo.world.arena import load_arena

PROCESSES_NAME = "processes.json"
"""In a process run's folder: the broker and the PID of each process it started."""


def births(config: Config, b: int = 0, controller: str = "python") -> list[Birth]:
    """What each robot of replicate b is born with, for its own process
    (`robot.process.robot_from_birth`): the runner's own robots, written down, deciding
    with `controller` (see `Birth`)."""
    connectivity = tuple(map(tuple, replicate_connectivity(config, b).tolist()))
    robots = new_robots(config, b, [None] * config.population.robots)
    return [birth(config, robot, connectivity, b, controller) for robot in robots]


def birth(config: Config, robot: Robot, connectivity: tuple[tuple[int, ...], ...],
          b: int, controller: str = "python") -> Birth:
    """A robot of replicate b as a birth record."""
    rules = robot.evolution.rules
    e = config.evolution
    return Birth(
        robot=robot.robot_id, network=robot.navigation.spec, connectivity=connectivity,
        chromosome=bit_string(robot.chromosome), speeds_evolved=robot.speeds_evolved,
        mating=MatingTerms(
            robots=rules.robots, selection=e.selection,
            selection_params=strategy_params(config), mutation_rate=rules.mutation_rate,
            evolvable=bit_string(rules.evolvable), back_mutation=rules.back_mutation,
            keeps_rate=rules.back_mutation_keeps_rate, shared_seed=rules.shared_seed,
            channel=rules.channel, protocol=rules.protocol, window=rules.window,
            hops=rules.hops),
        rng_path=(config.experiment.seed, b, int(Stream.ROBOT), robot.robot_id),
        link_rng_path=(config.experiment.seed, b, int(Stream.LINK), robot.robot_id),
        radio=LinkFaults(config.radio.loss, config.radio.corruption),
        fitness=config.fitness.resolved(), step_seconds=config.season.step,
        controller=controller)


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
                           f"WHERE role != '{DEAD}' GROUP BY generation ORDER BY generation "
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
                  record: dict | None = None, controller: str = "python") -> ProcessRun:
    """Run the config's replicate 0 as processes: a monitor, a world and one process per
    robot, on `broker` (or a mosquitto of its own). `starting` is told the broker once
    everything is checked, `progress` each newly recorded generation (count, average and
    best fitness), and `record` (provenance) goes to run.json with this session's
    outcome. Each robot decides with `controller` ("python", or "c": its exported C,
    compiled for this host). Every child dies with the driver."""
    out = Path(out)
    refusal = f"{out} already holds a run; use --force to overwrite it"
    check_can_run(config, out, broker, force, refusal, controller, lockstep)
    layout = load_arena(config.world.arena, config.population.robots).layout
    record = record or runfolder.provenance(config.experiment.name, {}, config.experiment.seed)
    with runfolder.claimed(out, STORE_NAME, force, refusal, lambda: runfolder.write_config(
            out, config, layout.model_dump(mode="json")), record) as (lock, record):
        outcome, result = "crashed", None
        try:
            with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
                pids: dict[str, object] = {}
                if broker is None:
                    broker, mosquitto = stack.enter_context(own_broker(Path(tmp)))
                    pids["mosquitto"] = mosquitto.pid
                starting(broker.url)
                world, monitor = start_children(config, out, broker, lockstep, time_scale,
                                                stack, pids, controller)
                shown = watch(world, out / STORE_NAME, progress)
                if world.returncode != 0:
                    raise ProcessError(f"the world process ended with exit code "
                                       f"{world.returncode}")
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
            runfolder.end_session(out, record, outcome, result.recorded if result else 0)
            lock.release()


def check_real_time(config: Config) -> None:
    """A ProcessError for a radio with range or a local mating protocol in real time: they
    run in lock-step only, where the world process simulates the air at the robots'
    places (in real time the radio is the broker's one topic)."""
    if config.radio.range is not None or config.mating.protocol != "chapter":
        field = "radio.range" if config.radio.range is not None else "mating.protocol"
        raise ProcessError(f"{field}: a radio with range and the local mating protocols "
                           "run in lock-step only (without --real-time), where the world "
                           "process simulates the air at the robots' places")


def check_can_run(config: Config, out: Path, broker: Broker | None, force: bool,
                  refusal: str, controller: str = "python", lockstep: bool = True) -> None:
    """A ProcessError or FolderError, before anything is touched, for a run that cannot be
    made: a reference controller, an unknown robot controller or a C one without gcc, a
    radio with range or a local protocol in real time (`lockstep` False), a folder that
    holds a run, a broker that does not answer MQTT, no broker and no mosquitto to start."""
    if config.population.controller != "network":
        raise ProcessError(f"population.controller {config.population.controller!r} is a "
                           "reference stepped in the world, not an embedded controller: it "
                           "runs in one process only (embevo run without --processes)")
    if controller not in CONTROLLERS:
        raise ProcessError(f"controller {controller!r}: choose from {', '.join(CONTROLLERS)}")
    if not lockstep:
        check_real_time(config)
    if controller == "c":
        try:
            require("gcc")
        except ToolchainError as error:
            raise ProcessError(f"--controller c: {error}") from None
    runfolder.check_new(out, STORE_NAME, force, refusal)
    if broker is not None:
        reachable(broker)
    elif mosquitto_path() is None:
        raise ProcessError("no --broker given and mosquitto is not installed "
                           "(apt-get install mosquitto)")


def start_children(config: Config, out: Path, broker: Broker, lockstep: bool,
                   time_scale: float, stack: contextlib.ExitStack,
                   pids: dict[str, object], controller: str = "python",
                   ) -> tuple[subprocess.Popen, subprocess.Popen]:
    """The monitor, each robot (born from its record in OUT/robots) and the world, each a
    child that dies with the driver and is stopped when `stack` closes; every PID goes to
    processes.json. (world, monitor)."""
    common = ["--broker", broker.url, "--config", str(out / "config.toml")]
    python = [sys.executable, "-m", "embevo"]
    mode = [] if lockstep else ["--real-time"]
    children: list[subprocess.Popen] = []
    stack.callback(lambda: [stop(p) for p in children])
    monitor = child_process([*python, "monitor", *common, "--out", str(out),
                             "--time-scale", str(time_scale)])
    children.append(monitor)
    epoch = str(time.time())
    born_in = out / "robots"
    born_in.mkdir(exist_ok=True)
    for i, born in enumerate(births(config, controller=controller), start=1):
        birth_file = born_in / f"{i}.json"
        birth_file.write_text(born.to_json())
        children.append(child_process(
            [sys.executable, "-m", "embevo.robot.process", "--birth", str(birth_file),
             "--broker", broker.url, "--epoch", epoch, "--time-scale", str(time_scale),
             *mode]))
    world = child_process([*python, "world", *common, "--time-scale", str(time_scale), *mode])
    children.append(world)
    (out / PROCESSES_NAME).write_text(json.dumps({
        "broker": broker.url, "driver": os.getpid(), **pids, "monitor": monitor.pid,
        "world": world.pid,
        "robots": {str(i): p.pid for i, p in enumerate(children[1:-1], start=1)}}, indent=1))
    return world, monitor


def watch(world: subprocess.Popen, store: Path,
          progress: Callable[[int, float, float], None] | None) -> int:
    """Wait for the world process to end, telling `progress` each generation the store
    gains; the generations shown."""
    shown = 0
    while world.poll() is None:
        time.sleep(0.5)
        now = recorded_so_far(store) if progress else None
        if now is not None and now[0] > shown:
            shown = now[0]
            progress(*now)
    return shown


def recorded(path: Path, asked: int) -> ProcessRun:
    """What the monitor's store holds at the end of a process run."""
    store = Store.open_readonly(path)
    try:
        done = store.query("SELECT count(DISTINCT generation) FROM robots")[0][0]
        alive = store.query(f"SELECT count(*) FROM robots WHERE role != '{DEAD}' AND "
                            "generation = (SELECT max(generation) FROM robots)")[0][0]
    finally:
        store.close()
    return ProcessRun(asked, int(done), int(alive))
