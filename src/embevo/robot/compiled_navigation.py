"""The navigation control as the exported C (`embevo.firmware`), compiled for the host a
robot process runs on and loaded with ctypes: what the robot decides with when it runs
with `--controller c`. Rebuilt from each new chromosome, as a robot's flash is rewritten
after a mating season."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from embevo.firmware.bundle import write_export
from embevo.firmware.controller import Controller
from embevo.firmware.toolchain import HostController, build_host_library
from embevo.ramnet import NetworkSpec


class CompiledNavigation:
    """One robot's controller library, rebuilt by gcc in `folder` for each chromosome
    it is configured with (each build a file of its own: a library loaded once stays
    loaded)."""

    def __init__(self, spec: NetworkSpec, connectivity: np.ndarray, speeds_evolved: bool,
                 folder: Path) -> None:
        self.spec, self.connectivity, self.speeds_evolved = spec, connectivity, speeds_evolved
        self.folder = folder
        self._library: HostController | None = None

    def configure(self, chromosome: np.ndarray) -> None:
        """Export `chromosome`'s controller and load it, compiled."""
        controller = Controller.checked(self.spec, self.connectivity, chromosome,
                                        self.speeds_evolved, "a robot process")
        digest = hashlib.sha256(np.asarray(chromosome, dtype=np.uint8).tobytes()).hexdigest()
        build = self.folder / digest[:16]
        if not build.exists():
            write_export(controller, build, firmware=False)
        self._library = HostController(build_host_library(build, f"lib{digest[:16]}.so"))

    def command(self, raw_code: int) -> int:
        """The C's command for a raw 16-line sensor reading."""
        if self._library is None:
            raise RuntimeError("the compiled navigation control has not been configured")
        return self._library.decide(raw_code)
