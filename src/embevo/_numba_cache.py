"""Numba's on-disk cache, keyed by embevo's source.

Numba invalidates a cached function when its own file changes, not when a compiled
function it calls from another module does: an edited `fitness.account_step` would go on
running inside a cached `world.season` kernel. embevo therefore keeps its numba cache in a
folder named by a hash of all its source files and of where they are installed, so that
any change compiles afresh and no two installs share one.
An explicitly set NUMBA_CACHE_DIR is respected.

A user who cannot write the cache location still runs: the cache then goes to a private
temporary folder that is removed at exit (every run compiles afresh), with one warning.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def source_hash() -> str:
    """A short hash of where the package is installed and of every Python file of it.
    The place counts: numba keys its index files by the source file's path, so the cache
    of another install of the same source (a wheel, a checkout) holds files of the same
    names that this install cannot use, and would pass for a warm cache."""
    digest = hashlib.sha256(str(PACKAGE).encode())
    for path in sorted(PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_dir(environ: dict[str, str]) -> Path:
    """Where numba should cache for this source, given the environment."""
    if "NUMBA_CACHE_DIR" in environ:
        return Path(environ["NUMBA_CACHE_DIR"])
    base = Path(environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "embevo"
    return base / f"numba-{source_hash()}"


def writable(folder: Path) -> bool:
    """Whether `folder` exists or can be made, and a file can be written in it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


SEASON_INDEX = "season._arena_season-*.nbi"
"""numba's index file of the compiled working season, the kernel that takes longest."""


def season_compiled(environ: dict[str, str]) -> bool:
    """Whether numba's cache for this source already holds the working season (else the
    first season waits for it to compile, several seconds)."""
    folder = Path(environ["NUMBA_CACHE_DIR"]) if "NUMBA_CACHE_DIR" in environ \
        else cache_dir(environ)
    return folder.is_dir() and any(folder.rglob(SEASON_INDEX))


def use_source_keyed_cache() -> None:
    """Point numba's cache at a folder for this exact source, or at a temporary folder
    when that one cannot be written."""
    wanted = cache_dir(dict(os.environ))
    if writable(wanted):
        if "NUMBA_CACHE_DIR" in os.environ:
            return
        os.environ["NUMBA_CACHE_DIR"] = str(wanted)
    else:
        fallback = tempfile.mkdtemp(prefix="embevo-numba-")
        atexit.register(shutil.rmtree, fallback, ignore_errors=True)
        print(f"warning: cannot write the numba cache at {wanted}; compiling without a "
              "lasting cache (set NUMBA_CACHE_DIR to a writable folder)", file=sys.stderr)
        os.environ["NUMBA_CACHE_DIR"] = fallback
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()
