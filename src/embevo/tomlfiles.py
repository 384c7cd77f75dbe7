"""Data files as TOML: the ones shipped inside the package by name, or any file by path.

Arenas and experiment presets are both looked up this way. The shipped ones live in the
package (`importlib.resources`), so a wheel installed anywhere has them. A file that is
missing, unreadable, not UTF-8, not TOML or nested too deeply raises the caller's own
error type, with a message naming the file: a data file can never crash the program.
"""

from __future__ import annotations

import tomllib
from importlib.resources import files
from importlib.resources.abc import Traversable
from pathlib import Path

MAX_FILE_BYTES = 4 * 1024 * 1024
"""Largest data file read (a preset or an arena is a few kB)."""


def shipped_files(folder: str) -> dict[str, Traversable]:
    """The `*.toml` files of the package folder `folder`, by name (file stem), in order."""
    found = {f.name.removesuffix(".toml"): f for f in files("embevo").joinpath(folder).iterdir()
             if f.is_file() and f.name.endswith(".toml")}
    return dict(sorted(found.items()))


def read_toml(source: Traversable | Path, error: type[Exception]) -> dict:
    """The parsed table of a TOML file; every failure raises `error` naming the file."""
    try:
        with source.open("rb") as file:
            data = file.read(MAX_FILE_BYTES + 1)  # never more: a huge file is refused unread
    except OSError as problem:
        raise error(f"{source}: cannot be read ({problem.strerror or problem})") from None
    if len(data) > MAX_FILE_BYTES:
        raise error(f"{source}: more than {MAX_FILE_BYTES} bytes; a data file may have at "
                    f"most {MAX_FILE_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as problem:
        raise error(f"{source}: not a UTF-8 text file (byte {problem.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as problem:
        raise error(f"{source}: not valid TOML: {problem}") from None
    except RecursionError:
        raise error(f"{source}: not valid TOML: nested too deeply") from None


def read_named_toml(
    name_or_path: str | Path,
    shipped: dict[str, Traversable],
    what: str,
    listing: str,
    error: type[Exception],
) -> tuple[dict, Traversable | Path]:
    """The parsed table and location of the shipped file `name_or_path`, or of that path.

    `what` names the kind of file ("arena"), `listing` how the shipped ones are listed
    ("shipped"); every failure raises `error`.
    """
    text = str(name_or_path)
    if text in shipped:
        return read_toml(shipped[text], error), shipped[text]
    path = Path(text)
    if not text or not path.suffix:
        raise error(f"unknown {what} {text!r}; {listing}: "
                    f"{', '.join(shipped)} (or give the path of a .toml file)")
    if not path.exists():
        raise error(f"{what} file {path} does not exist")
    if not path.is_file():
        raise error(f"{what} file {path} is not a file")
    return read_toml(path, error), path
