"""Numba's on-disk cache, keyed by embevo's source.

Numba invalidates a cached function when its own file changes, not when a compiled
function it calls from another module does: an edited `fitness.account_step` would go on
running inside a cached `world.season` kernel. embevo therefore keeps its numba cache in a
folder named by a hash of all its source files, so that any change compiles afresh.
An explicitly set NUMBA_CACHE_DIR is respected.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def source_hash() -> str:
    """A short hash of every Python file of the package."""
    digest = hashlib.sha256()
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


def use_source_keyed_cache() -> None:
    """Point numba's cache at a folder for this exact source, unless one is set."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    os.environ["NUMBA_CACHE_DIR"] = str(cache_dir(dict(os.environ)))
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()
