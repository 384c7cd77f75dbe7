"""A controller as C99 text: `embevo_controller.h` and `embevo_controller.c`, its data
(chromosome bytes, connectivity masks, Table 1's velocities) filled into the package's
templates. Pure: text in, text out; `bundle` writes it."""

from __future__ import annotations

from importlib.resources import files
from string import Template

import numpy as np

from embevo import __version__
from embevo.firmware.controller import Controller
from embevo.genome import (
    FAST_GENES,
    MAX_SPEED_LEVEL,
    MEDIUM_GENES,
    SLOW_GENES,
    SPEED_LEVEL_VELOCITY,
)

HEADER = "embevo_controller.h"
SOURCE = "embevo_controller.c"
PER_LINE = 12
"""Values per line of a C array."""


def template(name: str) -> str:
    """One of the package's C files (`firmware/c/NAME`)."""
    return files("embevo.firmware").joinpath("c", name).read_text()


def chromosome_bytes(chromosome: np.ndarray) -> bytes:
    """The chromosome as the C holds it: gene B(i+1) at bit i % 8 of byte i / 8."""
    return np.packbits(np.asarray(chromosome, dtype=np.uint8), bitorder="little").tobytes()


def c_array(values: list[str]) -> str:
    """Array initialiser lines, PER_LINE values a line."""
    return ",\n".join("    " + ", ".join(values[k:k + PER_LINE])
                      for k in range(0, len(values), PER_LINE))


def controller_sources(controller: Controller) -> dict[str, str]:
    """{file name: C text} of the controller library."""
    spec = controller.spec
    values = {
        "origin": " ".join(controller.origin.replace("*/", "* /").split()),
        "version": __version__,
        "groups": spec.groups, "neurons": spec.neurons, "inputs": spec.inputs,
        "chromosome_bits": len(controller.chromosome),
        "speeds_evolved": int(controller.speeds_evolved),
        "neuron_bits": f"{spec.bits_per_neuron}u",
        "group_bits": f"{spec.neurons * spec.bits_per_neuron}u",
        "network_start": f"{controller.layout.region('network').start}u",
        "speed_start": f"{controller.layout.region('speeds').start}u",
        "fast_genes": f"{FAST_GENES}u", "medium_genes": f"{MEDIUM_GENES}u",
        "slow_genes": f"{SLOW_GENES}u", "max_level": MAX_SPEED_LEVEL,
    }
    data = chromosome_bytes(controller.chromosome)
    lines = [f"0x{1 << int(line):04x}u" for line in controller.connectivity.ravel()]
    body = Template(template(SOURCE + ".in")).substitute(
        values, chromosome_bytes=len(data), chromosome=c_array([f"0x{b:02x}" for b in data]),
        lines=c_array(lines),
        velocities=", ".join(str(round(v * 1000)) for v in SPEED_LEVEL_VELOCITY))
    return {HEADER: Template(template(HEADER + ".in")).substitute(values), SOURCE: body}
