"""A real MQTT broker for the tests: Debian's mosquitto on 127.0.0.1 and a free port,
started and stopped by PID (`make test` installs mosquitto with apt when it is missing)."""

from __future__ import annotations

import contextlib
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

from embevo.radio.mqtt import Broker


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
