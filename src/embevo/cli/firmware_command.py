"""`embevo firmware`: one robot's controller as a C99 library and ATmega328P firmware, from
a run's records, or from a config with a bare chromosome or the hand-designed network;
with --check, built and run on the host and on simavr against embevo's own network."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from embevo.cli.common import USER_ERRORS, fail, log, reading
from embevo.experiment.builders import network_spec, replicate_connectivity
from embevo.experiment.config import Config, load_config
from embevo.experiment.handdesigned import hand_designed_chromosome
from embevo.firmware.bundle import ExportError, check_writable, export_names, write_export
from embevo.firmware.controller import Controller, ControllerError
from embevo.firmware.toolchain import ToolchainError
from embevo.monitor.store import STORE_NAME, StoreError
from embevo.monitor.stored_robot import NoSuchRobot, stored_robot
from embevo.radio.birth import bits_of
from embevo.ramnet import NetworkSpec
from embevo.seeding import generator

CHECK_SEED = 2008
"""The seed of the codes --check sends through simavr (the same sample every time)."""


def recorded_controller(run: Path, replicate: int, generation: int | None,
                        robot: int | None) -> tuple[Controller, float]:
    """Robot `robot` of the run in `run` as its working season in `generation` (1-based;
    the last recorded if None) ran it, and the run's control period in seconds."""
    if robot is None:
        fail(f"--robot is needed to export from the run in {run}")
    with reading(run) as store:
        done = store.generations_done()
        if replicate not in store.replicates():
            fail(f"--replicate {replicate}: {run} records replicates {store.replicates()}")
        chosen = done if generation is None else generation
        if not 1 <= chosen <= done:
            fail(f"--generation must be 1..{done} for {run}" if done else
                 f"{run} has no finished generation yet")
        try:
            config = store.config_data()
            found = stored_robot(store, config, replicate, chosen - 1, robot)
            period = float(config["season"]["step"])  # `reading` checked the config
        except (NoSuchRobot, StoreError) as error:
            fail(str(error))
    return checked(found.spec, found.connectivity, found.chromosome, found.speeds_evolved,
                   f"robot {robot} of replicate {replicate}, generation {chosen}, of the "
                   f"run in {run}"), period


def configured_controller(config: Config, replicate: int, chromosome: str | None,
                          hand_designed: bool) -> Controller:
    """A controller of `config`'s network, with replicate `replicate`'s connectivity: the
    chromosome given, or the hand-designed network with every sensor on and full speed."""
    spec = network_spec(config)
    connectivity = replicate_connectivity(config, replicate)
    speeds = "speeds" in config.evolution.regions
    name = config.experiment.name
    if hand_designed:
        try:
            bits = hand_designed_chromosome(spec, connectivity)
        except ValueError as error:
            fail(f"{name}: {error}")
        return checked(spec, connectivity, bits, speeds,
                       f"the hand-designed controller of {name}, replicate {replicate}")
    try:
        bits = bits_of((chromosome or "").strip())
    except ValueError as error:
        fail(f"--chromosome: {error}")
    return checked(spec, connectivity, bits, speeds,
                   f"a chromosome for {name}, replicate {replicate}")


def checked(spec: NetworkSpec, connectivity: np.ndarray, bits: np.ndarray,
            speeds_evolved: bool, origin: str) -> Controller:
    """`Controller.checked`, its refusal a one-line error."""
    try:
        return Controller.checked(spec, connectivity, bits, speeds_evolved, origin)
    except ControllerError as error:
        fail(str(error))


def check(controller: Controller, period_s: float) -> None:
    """Build the export on the host and on simavr, in a scratch folder, and say what each
    showed; a mismatch is an error (and nothing is exported)."""
    from embevo.firmware.toolchain import require
    from embevo.firmware.verify import CLOCK_HZ, avr_check, check_codes, host_mismatches

    require("gcc", "make", "pkg-config", "avr-gcc", "avr-size")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        write_export(controller, folder / "build")
        wrong = host_mismatches(controller, folder / "build")
        if wrong:
            fail(f"the export answers {wrong} of 65,536 codes unlike embevo's network")
        log("host (gcc -std=c99 -Wall -Wextra -Werror -pedantic): all 65,536 codes give "
            "embevo's command")
        codes = check_codes(generator(CHECK_SEED))
        seen = avr_check(controller, folder / "build", codes)
    if seen.wrong:
        fail(f"on simavr the firmware answers {seen.wrong} of {seen.codes} codes unlike "
             "embevo's network")
    f = seen.footprint
    log(f"ATmega328P (avr-gcc -Os): controller {f.controller_flash} B flash, "
        f"{f.controller_ram} B RAM (+{f.controller_stack} B stack); firmware "
        f"{f.firmware_flash} B flash, {f.firmware_ram} B RAM")
    log(f"simavr: {seen.codes} codes over the UART, all give embevo's command; "
        f"{seen.median_cycles:.0f} cycles a decision (median, most {seen.most_cycles}) = "
        f"{1e6 * seen.most_cycles / CLOCK_HZ:.0f} us at {CLOCK_HZ / 1e6:g} MHz, "
        f"{100 * seen.share_of_period(period_s):.1f} % of the {period_s * 1000:g} ms "
        "control period")


def firmware(
    source: Annotated[str, typer.Argument(
        help="A run folder, or a preset name or config TOML (with --chromosome or "
             "--hand-designed).")],
    out: Annotated[Path, typer.Option(help="The folder to write the C into.")],
    replicate: Annotated[int, typer.Option(
        help="Replicate (its connectivity matrix, and its robot in a run).", min=0)] = 0,
    generation: Annotated[int | None, typer.Option(
        help="Generation whose working season ran the chromosome (1-based) [default: the "
             "last recorded].")] = None,
    robot: Annotated[int | None, typer.Option(help="Robot (1-based), in a run.")] = None,
    chromosome: Annotated[str | None, typer.Option(
        help="A bare chromosome (0s and 1s, B1 first), with a config.")] = None,
    hand_designed: Annotated[bool, typer.Option(
        help="The hand-designed network (every sensor on, full speed), with a config.")]
    = False,
    no_firmware: Annotated[bool, typer.Option(
        "--no-firmware", help="Only the controller library, no main.c and Makefile.")]
    = False,
    force: Annotated[bool, typer.Option(help="Overwrite files already in OUT.")] = False,
    check_build: Annotated[bool, typer.Option(
        "--check", help="Build it for the host (gcc) and the ATmega328P (avr-gcc), run it "
                        "on simavr, and compare its answers with embevo's network.")]
    = False,
) -> None:
    """Export one robot's controller as C99 (embevo_controller.h/.c) with ATmega328P
    firmware (main.c, Makefile for avr-gcc). With --check, it is exported only if it
    builds and answers as embevo's network on the host and on simavr."""
    run = Path(source)
    if run.is_dir() and (run / STORE_NAME).exists():
        if chromosome is not None or hand_designed:
            fail("--chromosome and --hand-designed are for a config, not a run folder")
        controller, period = recorded_controller(run, replicate, generation, robot)
    else:
        if run.is_dir():
            fail(f"{run} holds no run ({STORE_NAME} is missing)")
        if (chromosome is None) == (not hand_designed):
            fail("give --chromosome BITS or --hand-designed with a config "
                 "(or a run folder, with --robot)")
        if generation is not None or robot is not None:
            fail("--generation and --robot are for a run folder, not a config")
        try:
            config = load_config(source)
        except USER_ERRORS as error:
            fail(str(error))
        period = config.season.step
        controller = configured_controller(config, replicate, chromosome, hand_designed)
    try:
        check_writable(out, export_names(not no_firmware), force)
        if check_build:
            check(controller, period)
        written = write_export(controller, out, firmware=not no_firmware, force=force)
    except (ExportError, ToolchainError) as error:
        fail(str(error))
    log(f"firmware: {controller.origin}")
    for path in written:
        typer.echo(str(path))
