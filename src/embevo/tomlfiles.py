"""Data files as TOML: a folder of shipped ones by name, or any file by its path.

Arenas and experiment presets are both looked up this way; a file that is missing or not
TOML raises the caller's own error type, with a message naming the file.
"""

from __future__ import annotations

import tomllib
from pathlib import Path


def shipped_files(folder: Path) -> dict[str, Path]:
    """The `*.toml` files of `folder`, by name (file stem), in name order."""
    return {path.stem: path for path in sorted(folder.glob("*.toml"), key=lambda p: p.stem)}


def read_named_toml(
    name_or_path: str | Path,
    shipped: dict[str, Path],
    what: str,
    listing: str,
    error: type[Exception],
) -> tuple[dict, Path]:
    """The parsed table and path of the shipped file `name_or_path`, or of that path.

    `what` names the kind of file ("arena"), `listing` how the shipped ones are listed
    ("shipped"); every failure raises `error`.
    """
    path = Path(name_or_path)
    if str(name_or_path) in shipped:
        path = shipped[str(name_or_path)]
    elif not path.suffix:
        raise error(f"unknown {what} {str(name_or_path)!r}; {listing}: "
                    f"{', '.join(shipped)} (or give the path of a .toml file)")
    if not path.is_file():
        raise error(f"{what} file {path} does not exist")
    try:
        return tomllib.loads(path.read_text()), path
    except tomllib.TOMLDecodeError as problem:
        raise error(f"{path}: not valid TOML: {problem}") from None
