"""Building and running an export: gcc for the host (a shared library loaded with ctypes),
avr-gcc for the ATmega328P, simavr to run the firmware and talk to it over its UART.
Every missing tool or failed build is a ToolchainError that names it."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from embevo.firmware.source import SOURCE, template

HOST_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
"""What the controller library must compile under, on the host."""
ANSWER_BYTES = 5
"""The firmware's answer to one code: the command, then a 32-bit cycle count."""
FEEDER = "simavr_uart"
PACKAGES = {"gcc": "gcc", "avr-gcc": "gcc-avr avr-libc", "avr-size": "binutils-avr",
            "make": "make", "pkg-config": "pkg-config"}
"""The Debian packages that bring each tool."""


class ToolchainError(RuntimeError):
    """A tool that is missing or a build that failed (the message says which)."""


def require(*tools: str) -> None:
    """A ToolchainError naming the first of `tools` not on this machine."""
    for tool in tools:
        if shutil.which(tool) is None:
            raise ToolchainError(f"{tool} is not installed (apt-get install "
                                 f"{PACKAGES.get(tool, tool)})")


def _run(argv: list[str], what: str, **options) -> subprocess.CompletedProcess:
    done = subprocess.run(argv, capture_output=True, **options)
    if done.returncode != 0:
        output = (done.stderr or b"").decode(errors="replace").strip().splitlines()
        raise ToolchainError(f"{what} failed: {output[0] if output else done.returncode}")
    return done


def build_host_library(folder: Path, name: str = "libembevo_controller.so") -> Path:
    """The export's controller compiled by gcc under HOST_FLAGS as a shared library."""
    require("gcc")
    library = folder / name
    _run(["gcc", *HOST_FLAGS, "-O2", "-shared", "-fPIC", "-o", str(library),
          str(folder / SOURCE)], "gcc")
    return library


class HostController:
    """A controller library loaded with ctypes: the C's own answers, on the host."""

    def __init__(self, library: Path) -> None:
        self._lib = ctypes.CDLL(str(library))
        self._lib.embevo_decide.argtypes = [ctypes.c_uint16]
        self._lib.embevo_decide.restype = ctypes.c_uint8
        self._lib.embevo_sensor_mask.restype = ctypes.c_uint16

    def decide(self, sensor_lines: int) -> int:
        return int(self._lib.embevo_decide(sensor_lines))

    def commands(self) -> np.ndarray:
        """The command for every 16-line code, 0..65535."""
        decide = self._lib.embevo_decide
        return np.fromiter((decide(code) for code in range(1 << 16)), dtype=np.uint8,
                           count=1 << 16)

    @property
    def sensor_mask(self) -> int:
        return int(self._lib.embevo_sensor_mask())

    def levels(self) -> tuple[int, int, int]:
        levels = (ctypes.c_uint8 * 3)()
        self._lib.embevo_speed_levels(levels)
        return tuple(levels)  # type: ignore[return-value]

    def wheels(self, command: int) -> tuple[int, int]:
        left, right = ctypes.c_int16(), ctypes.c_int16()
        self._lib.embevo_wheels(ctypes.c_uint8(command), ctypes.byref(left),
                                ctypes.byref(right))
        return left.value, right.value


def build_firmware(folder: Path) -> Path:
    """The export's firmware built with its own Makefile (avr-gcc -Os); the ELF file."""
    require("make", "avr-gcc")
    _run(["make", "-s", "-C", str(folder), "firmware.elf"], "make (avr-gcc)")
    return folder / "firmware.elf"


@dataclass(frozen=True)
class Footprint:
    """Flash and RAM in bytes, as avr-size gives them, of the controller alone and of
    the whole firmware, and the most stack any controller function uses."""

    controller_flash: int
    controller_ram: int
    controller_stack: int
    firmware_flash: int
    firmware_ram: int


def footprint(folder: Path) -> Footprint:
    """The built firmware's sizes (`build_firmware` first)."""
    require("avr-size")
    out = _run(["avr-size", "embevo_controller.o", "firmware.elf"], "avr-size",
               cwd=folder).stdout.decode()
    rows = [line.split() for line in out.splitlines()[1:] if line.strip()]
    (ctext, cdata, cbss), (ftext, fdata, fbss) = ([int(v) for v in row[:3]] for row in rows)
    stack = [int(m) for m in re.findall(r"\t(\d+)\t", (folder / "embevo_controller.su")
                                        .read_text())]
    return Footprint(ctext + cdata, cdata + cbss, max(stack, default=0), ftext + fdata,
                     fdata + fbss)


def build_feeder(folder: Path) -> Path:
    """The simavr host program (`c/simavr_uart.c`) compiled against libsimavr."""
    require("gcc", "pkg-config")
    source = folder / f"{FEEDER}.c"
    source.write_text(template(f"{FEEDER}.c"))
    flags = subprocess.run(["pkg-config", "--cflags", "--libs", "simavr"],
                           capture_output=True, text=True)
    if flags.returncode != 0:
        raise ToolchainError("libsimavr is not installed (apt-get install simavr "
                             "libsimavr-dev libelf-dev)")
    feeder = folder / FEEDER
    _run(["gcc", "-std=c99", "-O2", "-o", str(feeder), str(source), *flags.stdout.split(),
          "-lelf"], "gcc (simavr host)")
    return feeder


def simulate(feeder: Path, elf: Path, codes: np.ndarray,
             timeout: float = 600.0) -> tuple[np.ndarray, np.ndarray]:
    """(commands, cycles) the firmware answers on simavr for each of `codes`."""
    sent = np.asarray(codes, dtype="<u2").tobytes()
    try:
        done = _run([str(feeder), str(elf)], "simavr", input=sent, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise ToolchainError(f"simavr did not answer {len(codes)} codes in {timeout} s") \
            from None
    answers = np.frombuffer(done.stdout, dtype=np.uint8)
    if len(answers) != ANSWER_BYTES * len(codes):
        raise ToolchainError(f"simavr answered {len(answers)} bytes for {len(codes)} codes")
    answers = answers.reshape(-1, ANSWER_BYTES)
    cycles = answers[:, 1:].copy().view("<u4").ravel()
    return answers[:, 0].copy(), cycles
