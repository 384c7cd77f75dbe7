"""The record of a sweep: one SQLite file for every grid point and replicate.

The tables are a run store's (`robots`, `seasons`, `frames`, `trajectories`) with a leading
`point` column, plus `points` (each grid point's label and resolved config) and `tasks`
(which batches of replicates are recorded). A task's rows and its `tasks` row are one
transaction, so a killed sweep holds whole tasks only and resumes with what is missing.
`PointView` shows one grid point with the reading methods of a run store, so the
statistics and figures of runs work on it unchanged.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from embevo.monitor.records import SEASON_MEASURES, check_measure, measure_table, season_series
from embevo.monitor.store import STEP_COLUMNS, Records, StoreError, create_whole, write_meta

SWEEP_STORE_NAME = "sweep.sqlite"

SCHEMA = f"""
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE points (point INTEGER PRIMARY KEY, label TEXT NOT NULL, preset TEXT NOT NULL,
    overrides TEXT NOT NULL, config TEXT NOT NULL);
CREATE TABLE tasks (point INTEGER, first INTEGER, replicates TEXT NOT NULL,
    PRIMARY KEY (point, first));
CREATE TABLE robots (
    point INTEGER, replicate INTEGER, generation INTEGER, robot INTEGER,
    fitness INTEGER, score REAL, role TEXT, partner INTEGER,
    chromosome BLOB, mask BLOB, collisions INTEGER, distance REAL, {STEP_COLUMNS},
    coverage REAL, loop_share REAL,
    PRIMARY KEY (point, replicate, generation, robot));
CREATE TABLE seasons (
    point INTEGER, replicate INTEGER, generation INTEGER, mating_seconds REAL,
    frames_sent INTEGER, frames_collided INTEGER, frames_lost INTEGER,
    frames_damaged INTEGER, joint_coverage REAL, PRIMARY KEY (point, replicate, generation));
CREATE TABLE frames (
    point INTEGER, replicate INTEGER, generation INTEGER, idx INTEGER, time REAL,
    source INTEGER, kind TEXT, damaged INTEGER, data BLOB,
    PRIMARY KEY (point, replicate, generation, idx));
CREATE TABLE trajectories (
    point INTEGER, replicate INTEGER, generation INTEGER, every INTEGER, data BLOB,
    PRIMARY KEY (point, replicate, generation));
"""
RECORD_TABLES = ("robots", "seasons", "frames", "trajectories")


@dataclass(frozen=True)
class PointRecord:
    """A grid point as the store keeps it."""

    point: int
    label: str
    preset: str
    overrides: dict[str, object]
    config: dict


class SweepStore(Records):
    """A sweep's SQLite record; one writer (the sweep's driver), any number of readers."""

    @classmethod
    def create(cls, path: Path, meta: dict[str, object],
               points: Sequence[PointRecord]) -> SweepStore:
        """A new store holding the sweep's meta and grid points, made whole or not at all."""
        path = Path(path)

        def fill(db: sqlite3.Connection) -> None:
            write_meta(db, meta)
            db.executemany("INSERT INTO points VALUES (?, ?, ?, ?, ?)",
                           [(p.point, p.label, p.preset, json.dumps(p.overrides),
                             json.dumps(p.config)) for p in points])

        create_whole(path, SCHEMA, fill)
        return cls.open(path)

    @classmethod
    def open(cls, path: Path) -> SweepStore:
        """The store at `path`, for writing."""
        store = cls._connect(Path(path), readonly=False)
        with store._guard("open it for writing"):
            verdict = store._db.execute("PRAGMA quick_check(1)").fetchone()[0]
            if verdict != "ok":
                store._db.close()
                raise StoreError(f"{path}: damaged records ({' '.join(verdict.split())})")
            store._db.execute("PRAGMA journal_mode=WAL")
        store.add_missing_columns()
        return store

    @classmethod
    def open_readonly(cls, path: Path) -> SweepStore:
        """The store at `path`, read-only."""
        return cls._connect(Path(path), readonly=True)

    @classmethod
    def _connect(cls, path: Path, readonly: bool) -> SweepStore:
        if not path.is_file():
            raise StoreError(f"{path.parent} holds no sweep ({path.name} is missing)")
        uri = f"{path.resolve().as_uri()}?mode=ro" if readonly else str(path)
        try:
            db = sqlite3.connect(uri, uri=readonly)
            tables = {name for (name,) in db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
        except sqlite3.DatabaseError as error:
            raise StoreError(f"{path}: not a readable sweep store: {error}") from None
        if not {"meta", "points", "tasks", *RECORD_TABLES} <= tables:
            db.close()
            raise StoreError(f"{path}: not an embevo sweep store")
        return cls(path, db, readonly)

    def points(self) -> list[PointRecord]:
        rows = self.query("SELECT point, label, preset, overrides, config FROM points "
                          "ORDER BY point")
        try:
            return [PointRecord(p, label, preset, json.loads(o), json.loads(c))
                    for p, label, preset, o, c in rows]
        except (TypeError, ValueError):
            raise StoreError(f"{self.path}: its grid points are damaged (not JSON)") from None

    def recorded(self) -> set[tuple[int, int]]:
        """(point, replicate) of every replicate whose records are in."""
        rows = self.query("SELECT point, replicates FROM tasks")
        try:
            return {(p, int(b)) for p, ids in rows for b in json.loads(ids)}
        except (TypeError, ValueError):
            raise StoreError(f"{self.path}: its task list is damaged") from None

    def write_task(self, point: int, replicates: Sequence[int],
                   rows: dict[str, list[tuple]]) -> None:
        """A finished task's records (run-store rows, without the point) and its mark."""
        with self._guard(f"write grid point {point}"), self._db:
            for table in RECORD_TABLES:
                found = rows.get(table, [])
                if found:
                    marks = ",".join("?" * (len(found[0]) + 1))
                    self._db.executemany(f"INSERT INTO {table} VALUES ({marks})",
                                         [(point, *row) for row in found])
            self._db.execute("INSERT INTO tasks VALUES (?, ?, ?)",
                             (point, min(replicates), json.dumps(list(replicates))))

    def grow(self, spec: dict, configs: dict[int, dict]) -> None:
        """A sweep given more replicates: its study and its grid points' configs, at once."""
        with self._guard("record its new replicate count"), self._db:
            self._db.execute("UPDATE meta SET value = ? WHERE key = 'spec'", (json.dumps(spec),))
            self._db.executemany("UPDATE points SET config = ? WHERE point = ?",
                                 [(json.dumps(c), p) for p, c in configs.items()])

    def rows(self, table: str, point: int | None = None) -> list[tuple]:
        """Every row of a record table (of one grid point), in key order."""
        if table not in RECORD_TABLES:
            raise ValueError(f"unknown table {table!r}")
        where, args = ("", ()) if point is None else (" WHERE point = ?", (point,))
        return self.query(f"SELECT * FROM {table}{where} ORDER BY 1, 2, 3, 4", args)

    def view(self, point: int) -> PointView:
        return PointView(self, point)


class PointView:
    """One grid point of a sweep, read like a run store (for statistics and figures)."""

    def __init__(self, store: SweepStore, point: int) -> None:
        self.store, self.point = store, point
        self.path = store.path

    def snapshot(self) -> contextlib.AbstractContextManager[None]:
        """One state of the sweep's records for the reads inside (`Records.snapshot`)."""
        return self.store.snapshot()

    def config_data(self) -> dict:
        """The grid point's resolved config (a plain table)."""
        rows = self.store.query("SELECT config FROM points WHERE point = ?", (self.point,))
        try:
            return json.loads(rows[0][0])
        except (IndexError, TypeError, ValueError):
            raise StoreError(f"{self.path}: grid point {self.point} is damaged") from None

    def setting(self) -> tuple[str, dict[str, object]]:
        """The grid point's preset and the config fields the grid set for it."""
        rows = self.store.query("SELECT preset, overrides FROM points WHERE point = ?",
                                (self.point,))
        try:
            overrides = json.loads(rows[0][1])
        except (IndexError, TypeError, ValueError):
            raise StoreError(f"{self.path}: grid point {self.point} is damaged") from None
        if not isinstance(overrides, dict):
            raise StoreError(f"{self.path}: grid point {self.point} is damaged")
        return str(rows[0][0]), overrides

    def replicates(self) -> list[int]:
        return [r for (r,) in self.store.query(
            "SELECT DISTINCT replicate FROM robots WHERE point = ? ORDER BY replicate",
            (self.point,))]

    def per_robot(self, replicate: int, column: str) -> np.ndarray:
        value = check_measure(column) if self.store.has_measure("robots", column) else "NULL"
        return measure_table(self.store.query(
            f"SELECT generation, robot, role, {value} FROM robots "
            "WHERE point = ? AND replicate = ? ORDER BY generation, robot",
            (self.point, replicate)))

    def per_season(self, replicate: int, column: str) -> np.ndarray:
        value = (check_measure(column, SEASON_MEASURES)
                 if self.store.has_measure("seasons", column) else "NULL")
        return season_series(self.store.query(
            f"SELECT generation, {value} FROM seasons WHERE point = ? AND replicate = ? "
            "ORDER BY generation", (self.point, replicate)))

    def fitness(self, replicate: int) -> np.ndarray:
        return self.per_robot(replicate, "fitness")
