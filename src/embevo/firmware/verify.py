"""Whether an export is the same controller where it runs: on the host (gcc, every one of
the 65,536 sensor codes) and on an ATmega328P simulated by simavr (a seeded sample of
codes, fed over its UART), with the firmware's footprint and the cycles each decision
takes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from embevo.firmware import toolchain
from embevo.firmware.controller import Controller
from embevo.ramnet import LINE_COUNT

CLOCK_HZ = 16_000_000
"""The ATmega328P's clock on an Arduino-style board (the firmware's F_CPU)."""
SAMPLE = 4096
"""Random codes a simavr check sends, besides no line, every single line and all lines."""


@dataclass(frozen=True)
class AvrCheck:
    """What simavr showed: codes sent, how many answers differed from embevo's, the
    cycles per decision (median and most), and the firmware's footprint."""

    codes: int
    wrong: int
    median_cycles: float
    most_cycles: int
    footprint: toolchain.Footprint

    def share_of_period(self, period_s: float) -> float:
        """The slowest decision as a share of a control period at CLOCK_HZ."""
        return self.most_cycles / (period_s * CLOCK_HZ)


def check_codes(rng: np.random.Generator, sample: int = SAMPLE) -> np.ndarray:
    """The codes a simavr check sends: `sample` drawn at random, then no line, each
    single line and all lines."""
    edges = [0, *(1 << line for line in range(LINE_COUNT)), (1 << LINE_COUNT) - 1]
    drawn = rng.integers(0, 1 << LINE_COUNT, size=sample)
    return np.concatenate([drawn, edges]).astype(np.uint16)


def host_mismatches(controller: Controller, folder: Path) -> int:
    """How many of the 65,536 codes the export in `folder`, compiled for the host, answers
    differently from embevo's own network (0 for a faithful export)."""
    library = toolchain.HostController(toolchain.build_host_library(folder))
    return int(np.count_nonzero(library.commands() != controller.commands()))


def avr_check(controller: Controller, folder: Path, codes: np.ndarray) -> AvrCheck:
    """Build the firmware in `folder` (an export with firmware) and run `codes` through
    it on simavr."""
    elf = toolchain.build_firmware(folder)
    answers, cycles = toolchain.simulate(toolchain.build_feeder(folder), elf, codes)
    wrong = int(np.count_nonzero(answers != controller.commands()[codes]))
    return AvrCheck(len(codes), wrong, float(np.median(cycles)), int(cycles.max()),
                    toolchain.footprint(folder))
