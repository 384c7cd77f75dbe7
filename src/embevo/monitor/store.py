"""The record of an experiment: SQLite in WAL mode, one file per run.

One transaction per generation holds that generation's robot rows, every radio frame
of its mating season, its recorded trajectories and the checkpoint to resume after it,
so a run killed at any moment has a consistent record up to its last finished
generation, and resuming it writes exactly what an uninterrupted run would have.
"""

from __future__ import annotations

import io
import json
import sqlite3
from collections.abc import Iterable, Sequence
from dataclasses import astuple, dataclass
from pathlib import Path

import numpy as np

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS robots (
    replicate INTEGER, generation INTEGER, robot INTEGER,
    fitness INTEGER, score REAL, role TEXT, partner INTEGER,
    chromosome BLOB, mask BLOB, collisions INTEGER, distance REAL,
    PRIMARY KEY (replicate, generation, robot));
CREATE TABLE IF NOT EXISTS seasons (
    replicate INTEGER, generation INTEGER, mating_seconds REAL,
    frames_sent INTEGER, frames_collided INTEGER, frames_lost INTEGER,
    frames_damaged INTEGER, PRIMARY KEY (replicate, generation));
CREATE TABLE IF NOT EXISTS frames (
    replicate INTEGER, generation INTEGER, idx INTEGER, time REAL,
    source INTEGER, kind TEXT, damaged INTEGER, data BLOB,
    PRIMARY KEY (replicate, generation, idx));
CREATE TABLE IF NOT EXISTS trajectories (
    replicate INTEGER, generation INTEGER, every INTEGER, data BLOB,
    PRIMARY KEY (replicate, generation));
CREATE TABLE IF NOT EXISTS checkpoint (
    id INTEGER PRIMARY KEY CHECK (id = 1), generation INTEGER, state BLOB);
"""

STORE_NAME = "records.sqlite"


@dataclass(frozen=True)
class RobotRecord:
    """One robot in one generation: its season and what it did in the mating season.

    `chromosome` is the one evaluated in the working season; `mask` the back-mutation
    mask after the mating season (empty without back-mutation prevention).
    """

    replicate: int
    generation: int
    robot: int
    fitness: int
    score: float
    role: str
    partner: int | None
    chromosome: bytes
    mask: bytes
    collisions: int
    distance: float


@dataclass(frozen=True)
class SeasonRecord:
    replicate: int
    generation: int
    mating_seconds: float
    frames_sent: int
    frames_collided: int
    frames_lost: int
    frames_damaged: int


@dataclass(frozen=True)
class FrameRecord:
    replicate: int
    generation: int
    idx: int
    time: float
    source: int
    kind: str
    damaged: bool
    data: bytes


def pack_bits(bits: np.ndarray | None) -> bytes:
    return b"" if bits is None else np.asarray(bits, dtype=np.uint8).tobytes()


def arrays_to_bytes(**arrays: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def bytes_to_arrays(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data)) as npz:
        return {name: npz[name] for name in npz.files}


class Store:
    """An experiment's SQLite record."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._db = sqlite3.connect(self.path)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(SCHEMA)

    @classmethod
    def create(cls, path: Path, meta: dict[str, object]) -> Store:
        store = cls(path)
        with store._db:
            store._db.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                                  [(k, json.dumps(v)) for k, v in meta.items()])
        return store

    def close(self) -> None:
        self._db.close()

    def meta(self) -> dict[str, object]:
        return {k: json.loads(v) for k, v in self._db.execute("SELECT key, value FROM meta")}

    def write_generation(
        self,
        generation: int,
        robots: Iterable[RobotRecord],
        seasons: Iterable[SeasonRecord],
        frames: Iterable[FrameRecord],
        trajectories: Iterable[tuple[int, int, int, bytes]],
        checkpoint: bytes,
    ) -> None:
        """Everything about `generation`, and the state to resume after it, atomically."""
        with self._db:
            self._db.executemany("INSERT INTO robots VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                                 (astuple(r) for r in robots))
            self._db.executemany("INSERT INTO seasons VALUES (?,?,?,?,?,?,?)",
                                 (astuple(s) for s in seasons))
            self._db.executemany("INSERT INTO frames VALUES (?,?,?,?,?,?,?,?)",
                                 (astuple(f) for f in frames))
            self._db.executemany("INSERT INTO trajectories VALUES (?,?,?,?)", trajectories)
            self._db.execute("INSERT OR REPLACE INTO checkpoint VALUES (1, ?, ?)",
                             (generation + 1, checkpoint))

    def checkpoint(self) -> tuple[int, bytes] | None:
        """(next generation, state) of the last finished generation, or None."""
        row = self._db.execute("SELECT generation, state FROM checkpoint").fetchone()
        return None if row is None else (int(row[0]), bytes(row[1]))

    def generations_done(self) -> int:
        row = self._db.execute("SELECT generation FROM checkpoint").fetchone()
        return 0 if row is None else int(row[0])

    def replicates(self) -> list[int]:
        return [r for (r,) in self._db.execute(
            "SELECT DISTINCT replicate FROM robots ORDER BY replicate")]

    def fitness(self, replicate: int) -> np.ndarray:
        """(generations, robots) fitness of one replicate."""
        rows = self._db.execute(
            "SELECT generation, robot, fitness FROM robots WHERE replicate = ? "
            "ORDER BY generation, robot", (replicate,)).fetchall()
        if not rows:
            return np.zeros((0, 0), dtype=np.int64)
        generations = max(r[0] for r in rows) + 1
        robots = max(r[1] for r in rows)
        out = np.zeros((generations, robots), dtype=np.int64)
        for g, robot, fitness in rows:
            out[g, robot - 1] = fitness
        return out

    def robot_rows(self, replicate: int | None = None) -> list[tuple]:
        query = "SELECT * FROM robots"
        args: Sequence[object] = ()
        if replicate is not None:
            query, args = query + " WHERE replicate = ?", (replicate,)
        return self._db.execute(query + " ORDER BY replicate, generation, robot",
                                args).fetchall()

    def frame_rows(self, replicate: int | None = None) -> list[tuple]:
        query = "SELECT * FROM frames"
        args: Sequence[object] = ()
        if replicate is not None:
            query, args = query + " WHERE replicate = ?", (replicate,)
        return self._db.execute(query + " ORDER BY replicate, generation, idx", args).fetchall()

    def trajectory(self, replicate: int, generation: int) -> tuple[int, dict] | None:
        row = self._db.execute("SELECT every, data FROM trajectories WHERE replicate = ? "
                               "AND generation = ?", (replicate, generation)).fetchone()
        return None if row is None else (int(row[0]), bytes_to_arrays(bytes(row[1])))
