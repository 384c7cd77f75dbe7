"""A real MQTT broker for the tests: Debian's mosquitto on 127.0.0.1 and a free port,
started and stopped by PID (`make test` installs mosquitto with apt when it is missing),
and a hostile publisher that puts garbage on its radio channel."""

from __future__ import annotations

import contextlib
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import paho.mqtt.client as mqtt

from embevo.radio.frames import CRC, HEADER, Frame, MatingCall, Stop, crc16, encode
from embevo.radio.link import Broker
from embevo.radio.wire import RADIO


def mosquitto() -> str:
    found = shutil.which("mosquitto") or (
        "/usr/sbin/mosquitto" if Path("/usr/sbin/mosquitto").exists() else None)
    assert found, "mosquitto is not installed (make test installs it with apt)"
    return found


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class RunningBroker:
    """A mosquitto process on one port, which can be killed and started again there."""

    def __init__(self, folder: Path) -> None:
        self.broker = Broker("127.0.0.1", free_port())
        self.config = folder / "mosquitto.conf"
        self.config.write_text(f"listener {self.broker.port} 127.0.0.1\n"
                               "allow_anonymous true\npersistence false\nset_tcp_nodelay true\n")
        self.process: subprocess.Popen | None = None

    def start(self) -> RunningBroker:
        self.process = subprocess.Popen([mosquitto(), "-c", str(self.config)],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), socket.create_connection(
                    (self.broker.host, self.broker.port), timeout=0.2):
                return self
            time.sleep(0.02)
        self.stop()
        raise RuntimeError(f"mosquitto did not listen on {self.broker.url}")

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)


@contextlib.contextmanager
def running_broker(folder: Path) -> Iterator[RunningBroker]:
    broker = RunningBroker(folder).start()
    try:
        yield broker
    finally:
        broker.stop()


def garbage(rng: np.random.Generator, generation: int) -> list[bytes]:
    """What a broken or hostile publisher puts on the channel: random bytes, frames with a
    valid CRC and a payload that does not parse, a mating call of the wrong length for a
    real robot, and (last) a flood of 300 STOPs for a generation long gone."""
    noise = [rng.integers(0, 256, int(n), dtype=np.uint8).tobytes()
             for n in rng.integers(1, 80, 40)]
    header = HEADER.pack(2, 3, 9000, 5)
    bad_payload = header + b"\x01\x02\x03\x04\x05"
    wrong_length = encode(Frame(3, 9001, MatingCall(3, generation, 4696, 4696.0,
                                                    np.ones(10, dtype=np.uint8))))
    flood = [encode(Frame(4, 9100 + k, Stop(generation + 50))) for k in range(300)]
    return [*noise, bad_payload + CRC.pack(crc16(bad_payload)), wrong_length, *flood]


@contextlib.contextmanager
def hostile_publisher(broker: Broker, junk: list[bytes], flood_first: bool = False,
                      topics: tuple[str, ...] = (RADIO,)) -> Iterator[None]:
    """A publisher on the radio channel (or `topics`) that, while the block runs, puts
    `junk` (a `garbage` list) on it every 0.25 s; the 300 STOPs at its end are sent once,
    first, when `flood_first`, and not at all otherwise."""
    hostile = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
    hostile.connect(broker.host, broker.port)
    hostile.loop_start()
    stop = threading.Event()

    def publish() -> None:
        for data in junk[-300:] if flood_first else []:
            hostile.publish(RADIO, data)
        while not stop.is_set():
            for topic in topics:
                for data in junk[:-300]:
                    hostile.publish(topic, data)
            stop.wait(0.25)

    flooding = threading.Thread(target=publish)
    flooding.start()
    try:
        yield
    finally:
        stop.set()
        flooding.join()
        hostile.loop_stop()
        hostile.disconnect()
