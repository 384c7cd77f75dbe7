"""`embevo robot`, `embevo world` and `embevo monitor`: the processes of a process run,
each of which can also be started by hand on a broker."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from embevo.cli.common import fail, process_config
from embevo.monitor.store import StoreError


def robot(
    robot_id: Annotated[int, typer.Option("--id", help="This robot's id (1..robots).", min=1)],
    broker: Annotated[str, typer.Option(help="The MQTT broker, mqtt://HOST:PORT.")],
    config: Annotated[Path, typer.Option(help="The run's config (OUT/config.toml).")],
    epoch: Annotated[float | None, typer.Option(
        help="The run's radio clock origin (wall time) [default: now].")] = None,
    time_scale: Annotated[float, typer.Option(help="Wall seconds per radio second.",
                                              min=0.01, max=100.0)] = 1.0,
    loss: Annotated[float | None, typer.Option(
        help="Share of received frames lost [default: the config's radio.loss].",
        min=0.0, max=1.0)] = None,
    corruption: Annotated[float | None, typer.Option(
        help="Share of received frames damaged [default: the config's radio.corruption].",
        min=0.0, max=1.0)] = None,
    real_time: Annotated[bool, typer.Option(
        help="The radio on the broker's shared topic in (scaled) real time, not on the "
             "world's air in lock-step (as the world process's --real-time).")] = False,
) -> None:
    """One robot of replicate 0 as its own process: its sensors and motors from the world
    process, its radio on the broker. (`embevo run --processes` starts each robot as
    `python -m embevo.robot.process --birth FILE`, which loads nothing but the robot's own
    code; this command is the same robot, born from the config.)"""
    from embevo.experiment.processes import ProcessError
    from embevo.experiment.processes.launcher import births, check_real_time
    from embevo.radio.link import Broker, BrokerError
    from embevo.radio.mqtt import LinkFaults
    from embevo.robot.process import live

    settings = process_config(config)
    if robot_id > settings.population.robots:
        fail(f"--id {robot_id}: the team has robots 1..{settings.population.robots}")
    try:
        if real_time:
            check_real_time(settings)
    except ProcessError as error:
        fail(str(error))
    faults = LinkFaults(settings.radio.loss if loss is None else loss,
                        settings.radio.corruption if corruption is None else corruption)
    try:
        live(births(settings)[robot_id - 1], Broker.parse(broker), epoch, time_scale, faults,
             lockstep=not real_time)
    except BrokerError as error:
        fail(str(error))


def world(
    broker: Annotated[str, typer.Option(help="The MQTT broker, mqtt://HOST:PORT.")],
    config: Annotated[Path, typer.Option(help="The run's config (OUT/config.toml).")],
    time_scale: Annotated[float, typer.Option(help="Wall seconds per simulated second.",
                                              min=0.01, max=100.0)] = 1.0,
    real_time: Annotated[bool, typer.Option(help="Working seasons in real time, not "
                                            "lock-step.")] = False,
) -> None:
    """The world process: the bodies of replicate 0, each robot served its own sensors."""
    from embevo.experiment.processes import ProcessError
    from embevo.experiment.processes.launcher import check_real_time
    from embevo.experiment.processes.world import WorldProcess
    from embevo.radio.link import Broker, BrokerError

    settings = process_config(config)
    try:
        if real_time:
            check_real_time(settings)
        WorldProcess(settings, Broker.parse(broker), lockstep=not real_time,
                     time_scale=time_scale).run()
    except (BrokerError, ProcessError) as error:
        fail(str(error))


def monitor(
    broker: Annotated[str, typer.Option(help="The MQTT broker, mqtt://HOST:PORT.")],
    config: Annotated[Path, typer.Option(help="The run's config (OUT/config.toml).")],
    out: Annotated[Path, typer.Option(help="The run folder to write records.sqlite into.")],
    time_scale: Annotated[float, typer.Option(help="Wall seconds per radio second.",
                                              min=0.01, max=100.0)] = 1.0,
) -> None:
    """The monitor process: hears the radio and every robot's reports, writes the store."""
    from embevo.experiment.processes.monitor import MonitorProcess
    from embevo.radio.link import Broker, BrokerError

    settings = process_config(config)
    try:
        MonitorProcess(settings, Broker.parse(broker), out, time_scale).run()
    except (BrokerError, StoreError) as error:
        fail(str(error))
