"""An export folder: the controller library (`embevo_controller.h` / `.c`) and, around it,
the ATmega328P firmware (`main.c`, `Makefile`). Written whole or not at all."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from embevo.firmware.controller import Controller
from embevo.firmware.source import HEADER, SOURCE, controller_sources, template

FIRMWARE_FILES = ("main.c", "Makefile")
"""The package's firmware files, copied beside the controller library."""


class ExportError(RuntimeError):
    """An export folder that cannot be written (the message says why)."""


def export_names(firmware: bool = True) -> list[str]:
    """The files an export folder holds."""
    return [HEADER, SOURCE, *(FIRMWARE_FILES if firmware else ())]


def export_files(controller: Controller, firmware: bool = True) -> dict[str, str]:
    """{file name: text} of an export folder."""
    texts = controller_sources(controller)
    if firmware:
        texts.update({name: template(name) for name in FIRMWARE_FILES})
    return texts


def check_writable(out: Path, names: list[str], force: bool) -> None:
    """An ExportError, before anything is written, for a folder that cannot take the
    export: not a folder, a parent that does not exist, files already there."""
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out} is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise ExportError(f"{out.parent} does not exist")
    there = [name for name in names if (out / name).exists()]
    if there and not force:
        raise ExportError(f"{out} already holds {', '.join(there)}; use --force to "
                          "overwrite")


def write_export(controller: Controller, out: Path, firmware: bool = True,
                 force: bool = False) -> list[Path]:
    """Write the export folder `out`; the paths written. Every file is written beside it
    first and moved in when all are there, so a failure leaves `out` as it was."""
    texts = export_files(controller, firmware)
    check_writable(out, list(texts), force)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    except OSError as error:
        raise ExportError(f"cannot write in {out.parent}: {error.strerror}") from None
    try:
        for name, text in texts.items():
            (staging / name).write_text(text)
        if not out.exists():
            staging.rename(out)
            return [out / name for name in texts]
        for name in texts:
            os.replace(staging / name, out / name)
        return [out / name for name in texts]
    except OSError as error:
        raise ExportError(f"cannot write {out}: {error.strerror}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
