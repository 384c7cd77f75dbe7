"""Damaging a store on disk as a bad disk or a careless user would: pages overwritten."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np


def root_pages(path: Path, tables: tuple[str, ...]) -> list[int]:
    """The first page of each of `tables` in the SQLite file at `path`."""
    db = sqlite3.connect(path)
    pages = [db.execute("SELECT rootpage FROM sqlite_master WHERE name = ?", (t,)).fetchone()[0]
             for t in tables]
    db.close()
    return pages


def overwrite_pages(path: Path, pages: list[int]) -> None:
    """Those 4 KiB pages of the file replaced by random bytes (seeded)."""
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(5)
    for page in pages:
        start = (page - 1) * 4096
        data[start:start + 4096] = rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))
