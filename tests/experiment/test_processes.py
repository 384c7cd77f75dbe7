"""The robots as separate processes over a real mosquitto: one world process, one monitor
process and a process per robot that knows only its own sensors, motors and radio.

The runs are Experiment 3 made short (5 s working seasons) in lock-step time, the radio
at four times real time."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.processes.launcher import PROCESSES_NAME, run_processes
from embevo.experiment.processes.monitor import well_formed
from embevo.experiment.runner import Run
from embevo.monitor.store import STORE_NAME, Store
from embevo.radio.wire import RADIO, answer_topic, cue_topic, report_of
from tests.kits.broker import garbage, hostile_publisher
from tests.kits.commands import embevo, generations_done

SCALE = 0.25
COLUMNS = ("generation, robot, fitness, role, partner, chromosome, collisions, "
           "round(distance, 9), steps_FF, steps_TRL, steps_RESCUE, coverage, loop_share")


SEASONS = "generation, mating_seconds, frames_sent, frames_collided, frames_lost, " \
    "frames_damaged, joint_coverage"
FRAMES = "generation, idx, time, source, kind, damaged, data"
LOSSY = {"loss": 0.1, "corruption": 0.05, "duplication": 0.05}


def short(generations: int, **radio: float):
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = generations
    data["season"]["seconds"] = 5.0
    data["radio"].update(radio)
    return parse_config(data)


def rows(folder, where: str = "", table: str = "robots", columns: str = COLUMNS
         ) -> list[tuple]:
    order = "generation, robot" if table == "robots" else "generation" + (
        ", idx" if table == "frames" else "")
    store = Store.open_readonly(folder / STORE_NAME)
    try:
        return store.query(f"SELECT {columns} FROM {table} WHERE replicate = 0 {where} "
                           f"ORDER BY {order}")
    finally:
        store.close()


def records(folder) -> dict[str, list[tuple]]:
    """Every record a lock-step run must share with the one-process run."""
    return {"robots": rows(folder), "seasons": rows(folder, table="seasons", columns=SEASONS),
            "frames": rows(folder, table="frames", columns=FRAMES)}


def one_process(config, out) -> dict[str, list[tuple]]:
    run = Run.start(config, out)
    run.run()
    run.close()
    return records(out)


@pytest.fixture(scope="module")
def in_process_records(tmp_path_factory):
    return one_process(short(5), tmp_path_factory.mktemp("inprocess") / "run")


@pytest.fixture(scope="module")
def in_process(in_process_records):
    return in_process_records["robots"]


def test_five_generations_over_mqtt_equal_the_in_process_run(tmp_path, broker,
                                                             in_process_records):
    """Same seed, lock-step: the same fitness, breeding plans and chromosomes (and
    collisions, distance and commands), the same mating seasons and the same frames on
    the air as the run in one process, whatever the machine's load: the mating season
    runs on the air's clock, which waits for every robot."""
    out = tmp_path / "processes"
    assert run_processes(short(5), out, broker.broker, time_scale=SCALE).recorded == 5
    assert records(out) == in_process_records
    assert len(in_process_records["frames"]) > 5 * 6
    started = json.loads((out / PROCESSES_NAME).read_text())
    assert sorted(started["robots"]) == [str(i) for i in range(1, 7)]


def test_robots_deciding_with_their_exported_c_record_what_the_python_robots_do(
        tmp_path, broker, in_process_records):
    """--controller c: each robot process decides with its controller exported to C and
    compiled by gcc, rebuilt after every mating season; lock-step and lossless, the
    records are those of the run in one process."""
    out = tmp_path / "c"
    assert run_processes(short(5), out, broker.broker, time_scale=SCALE,
                         controller="c").recorded == 5
    born = [json.loads(path.read_text()) for path in sorted((out / "robots").glob("*.json"))]
    assert [b["controller"] for b in born] == ["c"] * 6
    assert records(out) == in_process_records


def test_a_lossy_radio_in_lock_step_loses_what_the_one_process_run_loses(tmp_path, broker):
    """Loss, corruption and duplication come from the air's own random stream, seeded as
    in one process: the same frames are lost and damaged, so the same robots mate."""
    config = short(3, **LOSSY)
    expected = one_process(config, tmp_path / "one")
    assert sum(r[4] + r[5] for r in expected["seasons"]) > 0  # the faults did happen
    out = tmp_path / "processes"
    assert run_processes(config, out, broker.broker, time_scale=SCALE).recorded == 3
    assert records(out) == expected


def test_gossip_over_a_radio_with_range_in_lock_step_equals_the_in_process_run(
        tmp_path, broker):
    """A 1 m range with carrier sense and gossip: the world process places every radio
    where its body ended the working season, so the same robots hear each other, the same
    frames collide and the same robots keep as in one process."""
    config = short(3, range=1.0, carrier_sense=True)
    data = config.model_dump(mode="json")
    data["mating"].update(protocol="gossip", hops=2, window=3.0)
    config = parse_config(data)
    expected = one_process(config, tmp_path / "one")
    roles = [r[3] for r in expected["robots"]]
    assert "keep" in roles and set(roles) - {"keep"}  # the range did part the robots
    out = tmp_path / "processes"
    assert run_processes(config, out, broker.broker, time_scale=SCALE).recorded == 3
    assert records(out) == expected
    born = json.loads((out / "robots" / "1.json").read_text())["mating"]
    assert (born["protocol"], born["hops"], born["window"]) == ("gossip", 2, 3.0)


def background(config, out, broker, **options) -> threading.Thread:
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault(
        "done", run_processes(config, out, broker, time_scale=SCALE, **options).recorded))
    thread.result = result
    thread.start()
    return thread


def wait_for(check, timeout: float = 240.0) -> None:
    deadline = time.monotonic() + timeout
    while not check():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def test_a_killed_robot_process_is_survived_and_recorded_dead(tmp_path, broker, in_process):
    out = tmp_path / "killed"
    run = background(short(5), out, broker.broker)
    wait_for(lambda: generations_done(out) >= 1)
    pids = json.loads((out / PROCESSES_NAME).read_text())
    os.kill(pids["robots"]["3"], signal.SIGKILL)
    run.join(600)
    assert run.result.get("done") == 5
    found = rows(out)
    assert len(found) == 30 and found[:6] == in_process[:6]
    killed_at = min(g for g, robot, *_ in found if robot == 3 and _[1] == "dead")
    assert all(r[3] == "dead" for r in found if r[1] == 3 and r[0] >= killed_at)
    others = [r for r in found if r[1] != 3 and r[0] >= killed_at]
    assert len(others) == 5 * (5 - killed_at) and all(r[3] != "dead" for r in others)
    after = [r for r in others if r[0] > killed_at]
    assert after and all(r[3] in ("survive", "mate", "keep") for r in after)


def test_the_broker_killed_and_restarted_mid_run(tmp_path, broker):
    out = tmp_path / "restarted"
    run = background(short(5), out, broker.broker)
    wait_for(lambda: generations_done(out) >= 2)
    broker.stop()
    time.sleep(1.5)
    broker.start()
    run.join(600)
    assert run.result.get("done") == 5
    found = rows(out)
    keys = [(r[0], r[1]) for r in found]
    assert keys == sorted(set(keys)) and len(keys) == 30
    for r in found:
        if r[3] != "dead":
            bits = np.frombuffer(r[5], dtype=np.uint8)
            assert len(bits) == 222 and set(np.unique(bits)) <= {0, 1}
    assert sum(r[3] != "dead" for r in found if r[0] == 4) == 6


def test_garbage_on_the_radio_and_the_air_links_changes_nothing(tmp_path, broker,
                                                                in_process_records):
    """Garbage on the shared radio topic, on every robot's cues and on every robot's
    answers: the lock-step run's records equal the one-process run's, and what each side
    dropped is counted in the store's meta."""
    out = tmp_path / "garbage"
    topics = (RADIO, *(t for i in range(1, 7) for t in (cue_topic(i), answer_topic(i))))
    with hostile_publisher(broker.broker, garbage(np.random.default_rng(3), 1),
                           topics=topics):
        assert run_processes(short(3), out, broker.broker, time_scale=SCALE).recorded == 3
    found = records(out)
    assert found["robots"] == in_process_records["robots"][:18]
    assert found["seasons"] == in_process_records["seasons"][:3]
    store = Store.open_readonly(out / STORE_NAME)
    try:
        dropped = store.meta()["link_dropped"]
    finally:
        store.close()
    assert dropped["world"] > 0 and all(dropped[str(i)] > 0 for i in range(1, 7))


def test_garbage_on_the_radio_in_real_time_is_dropped_and_counted(tmp_path, broker):
    """In real time the radio is the broker's shared topic on the wall clock: no
    equality is claimed, but the run goes on with every robot and the monitor counts
    the garbage it heard as damaged frames."""
    out = tmp_path / "garbage"
    with hostile_publisher(broker.broker, garbage(np.random.default_rng(3), 1)):
        assert run_processes(short(2), out, broker.broker, time_scale=SCALE,
                             lockstep=False).recorded == 2
    found = rows(out)
    assert len(found) == 12 and all(r[3] != "dead" for r in found)
    damaged = rows(out, table="seasons", columns="frames_damaged")
    assert all(n > 0 for (n,) in damaged)


def test_a_robot_process_stopped_by_sigterm_removes_its_c_builds(tmp_path, broker):
    """The driver stops its children with SIGTERM: a robot deciding in C removes the
    folder of its builds on the way out (and a Python robot makes none)."""
    from embevo.experiment.processes.launcher import births

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    birth = tmp_path / "1.json"
    birth.write_text(births(short(1), controller="c")[0].to_json())
    robot = subprocess.Popen([sys.executable, "-m", "embevo.robot.process", "--birth",
                              str(birth), "--broker", broker.broker.url],
                             env={**os.environ, "TMPDIR": str(scratch)},
                             stderr=subprocess.PIPE, text=True)
    try:
        def built() -> bool:  # gcc's own temporary files gone: the build is over
            return bool(list(scratch.glob("embevo-robot-1-*/**/*.so"))) and all(
                p.name.startswith("embevo-robot-1-") for p in scratch.iterdir())

        wait_for(lambda: built() or robot.poll() is not None, timeout=120)
        assert robot.poll() is None
        robot.send_signal(signal.SIGTERM)
        assert robot.wait(60) == 128 + signal.SIGTERM
    finally:
        if robot.poll() is None:
            robot.kill()
            robot.wait()
    assert list(scratch.iterdir()) == [] and "Traceback" not in robot.stderr.read()


@pytest.mark.parametrize("topic, payload", [
    ("embevo/robot/x/status", b'{"event": "mated"}'),
    ("embevo/robot/2/status", b"not json"),
    ("embevo/robot/2/status", b"[1, 2]"),
    ("embevo/robot/2/motors", b'{"event": "mated"}'),
])
def test_a_status_message_that_is_not_a_robot_report_is_ignored(topic, payload):
    assert report_of(topic, payload) is None


def test_a_mated_report_is_taken_only_whole():
    whole = {"event": "mated", "generation": 0, "fitness": 4100, "score": 4100.0,
             "role": "mate", "partner": 1, "chromosome": "0110", "mask": ""}
    assert well_formed(whole)
    for key, bad in (("fitness", "4100"), ("chromosome", "01x"), ("partner", "one"),
                     ("role", None), ("mask", "2")):
        assert not well_formed({**whole, key: bad})


def test_a_robot_process_loads_no_world_experiment_or_monitor_code():
    """What `run --processes` starts for each robot loads only the robot's own code, its
    radio and the pure core."""
    done = subprocess.run([sys.executable, "-c",
                           "import embevo.robot.process, sys; print(sorted(m for m in "
                           "sys.modules if m.startswith(('embevo.world', 'embevo.experiment',"
                           " 'embevo.monitor', 'embevo.cli'))))"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stderr


def test_bad_robot_and_process_options_are_one_line(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text('extends = "exp3"\n')
    gossip = tmp_path / "gossip.toml"
    gossip.write_text('extends = "exp3"\n[mating]\nprotocol = "gossip"\n')
    for argv, words in ((["robot", "--id", "9", "--broker", "mqtt://127.0.0.1:1",
                          "--config", config], "robots 1..6"),
                        (["robot", "--id", "1", "--broker", "mqtt://127.0.0.1:1",
                          "--config", gossip, "--real-time"], "run in lock-step only"),
                        (["world", "--broker", "mqtt://127.0.0.1:1", "--config", gossip,
                          "--real-time"], "run in lock-step only"),
                        (["robot", "--id", "2", "--broker", "http://x", "--config", config],
                         "expected mqtt://HOST:PORT"),
                        (["run", "exp3", "--processes", "--broker", "mqtt://127.0.0.1:1",
                          "--out", tmp_path / "never"], "no broker at")):
        refused = embevo(*argv)
        assert refused.code == 2 and words in refused.err_lines[-1]
    assert not (tmp_path / "never").exists()
    birth = tmp_path / "birth.json"
    birth.write_text("{not json")
    done = subprocess.run([sys.executable, "-m", "embevo.robot.process", "--birth", str(birth),
                           "--broker", "mqtt://127.0.0.1:1"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr and "birth.json" in done.stderr


SHORT_TOML = ('extends = "exp3"\n[experiment]\ngenerations = {generations}\n'
              '[season]\nseconds = 5.0\n')


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_run_processes_from_the_command_line_as_a_user_sees_it(tmp_path):
    """`embevo run --processes`: progress, provenance, figures and the behaviour line as
    `embevo run` gives them; `resume` says truly why such a run cannot be resumed."""
    config = tmp_path / "short.toml"
    config.write_text(SHORT_TOML.format(generations=3))
    out = tmp_path / "run"
    done = embevo("run", config, "--processes", "--out", out)
    assert done.code == 0, done.err
    assert "generation 3/3" in done.err and "3 generations in" in done.err
    assert "behaviour:" in done.out and "records:" in done.out and "figures:" in done.out
    assert (out / "figures" / "fitness-average-best.png").is_file()
    sessions = json.loads((out / "run.json").read_text())["sessions"]
    assert sessions[-1]["outcome"] == "finished" and sessions[-1]["generations_done"] == 3
    started = json.loads((out / PROCESSES_NAME).read_text())
    assert "mosquitto" in started and "driver" in started
    refused = embevo("resume", out)
    assert refused.code == 2 and len(refused.err_lines) == 1
    assert "cannot be resumed" in refused.err and "--processes" in refused.err


def test_a_run_whose_robots_all_die_says_so_and_fails(tmp_path):
    """Every robot process killed at once after the first generation: the world stops,
    and the run says it recorded fewer generations than asked, exiting 1."""
    config = tmp_path / "short.toml"
    config.write_text(SHORT_TOML.format(generations=6))
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "embevo", "run", str(config),
                                "--processes", "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: generations_done(out) >= 1)
        for pid in json.loads((out / PROCESSES_NAME).read_text())["robots"].values():
            os.kill(pid, signal.SIGKILL)
        stdout, stderr = process.communicate(timeout=600)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 1, stderr
    assert "of 6 generations" in stderr and "Traceback" not in stderr
    sessions = json.loads((out / "run.json").read_text())["sessions"]
    assert sessions[-1]["outcome"] == "failed"


def test_a_killed_driver_leaves_no_process_behind(tmp_path):
    """SIGKILL of `embevo run --processes`: its mosquitto, world, monitor and robots all
    end (each dies with the driver), and every PID is in processes.json."""
    config = tmp_path / "short.toml"
    config.write_text(SHORT_TOML.format(generations=20))
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "embevo", "run", str(config),
                                "--processes", "--out", str(out)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: generations_done(out) >= 1)
        started = json.loads((out / PROCESSES_NAME).read_text())
        pids = [started["mosquitto"], started["world"], started["monitor"],
                *started["robots"].values()]
        assert all(alive(pid) for pid in pids)
        process.kill()
        process.wait(60)
        wait_for(lambda: not any(alive(pid) for pid in pids), timeout=60)
    finally:
        if process.poll() is None:
            process.kill()


class SilentListener:
    """A TCP listener that accepts connections and never says a word (not MQTT)."""

    def __init__(self) -> None:
        import socket

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.held: list = []
        self.thread = threading.Thread(target=self._accept, daemon=True)
        self.thread.start()

    def _accept(self) -> None:
        with contextlib.suppress(OSError):
            while True:
                self.held.append(self.sock.accept()[0])

    def close(self) -> None:
        for conn in self.held:
            conn.close()
        self.sock.close()


@pytest.mark.parametrize("address", [
    "mqtt://[::1:1883", "mqtt://127.0.0.1:1", "mqtt://nohost.invalid:1883",
    "mqtt://user:secret@127.0.0.1:1883", "mqtt://127.0.0.1", "mqtt://127.0.0.1:1883/x",
    "http://127.0.0.1:1883", "mqtt://127.0.0.1:99999", "SILENT",
])
def test_a_bad_broker_is_one_line_promptly_and_writes_nothing(tmp_path, address):
    listener = SilentListener() if address == "SILENT" else None
    if listener is not None:
        address = f"mqtt://127.0.0.1:{listener.port}"
    try:
        started = time.monotonic()
        refused = embevo("run", "exp3", "--processes", "--broker", address,
                         "--out", tmp_path / "never")
        took = time.monotonic() - started
    finally:
        if listener is not None:
            listener.close()
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert "Traceback" not in refused.err
    assert not (tmp_path / "never").exists()
    assert took < 60  # not the 20 s per try of a client that waits to be answered
