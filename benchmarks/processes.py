"""Benchmark of the robots as processes over mosquitto: Experiment 3 with its 60 s working
seasons, replicate 0, in lock-step time and in real time (both with the radio at
`--time-scale`, default 0.25 of real time, and real-time working seasons scaled alike).

Prints generations per minute of each mode, the messages published per generation (a
listener on `embevo/#` counts every publish once) and the broker throughput the run
needed (messages a second).
Run: .venv/bin/python benchmarks/processes.py [--generations 2] [--time-scale 0.25]
"""

from __future__ import annotations

import sys
import tempfile
import threading
import time
from pathlib import Path

import paho.mqtt.client as mqtt

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.processes.launcher import own_broker, run_processes


def option(name: str, default: float) -> float:
    return float(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else default


def counted_run(config, out: Path, lockstep: bool, scale: float) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as tmp, own_broker(Path(tmp)) as (broker, _):
        counter = {"n": 0}
        lock = threading.Lock()

        def count(client, userdata, message) -> None:
            with lock:
                counter["n"] += 1

        listener = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
        listener.on_message = count
        listener.connect(broker.host, broker.port)
        listener.subscribe("embevo/#", 0)
        listener.loop_start()
        start = time.perf_counter()
        run_processes(config, out, broker, lockstep=lockstep, time_scale=scale)
        wall = time.perf_counter() - start
        listener.loop_stop()
        listener.disconnect()
        return wall, counter["n"]


def main() -> None:
    generations = int(option("--generations", 2))
    scale = option("--time-scale", 0.25)
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = generations
    config = parse_config(data)
    with tempfile.TemporaryDirectory() as tmp:
        for name, lockstep in (("lock-step", True), ("real time", False)):
            wall, messages = counted_run(config, Path(tmp) / name, lockstep, scale)
            print(f"{name:9s} (radio x{scale:g}): {generations} generations in {wall:6.1f} s, "
                  f"{60 * generations / wall:5.2f} generations a minute; "
                  f"{messages / generations:9,.0f} messages a generation, "
                  f"{messages / wall:8,.0f} messages/s through the broker")


if __name__ == "__main__":
    main()
