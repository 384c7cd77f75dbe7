"""The record of an experiment: SQLite in WAL mode, one file per run.

One transaction per generation holds that generation's robot rows, every radio frame
of its mating season, its recorded trajectories and the checkpoint to resume after it,
so a run killed at any moment has a consistent record up to its last finished
generation, and resuming it writes exactly what an uninterrupted run would have.

A store is created whole or not at all (schema and meta are written under a temporary
name, then renamed). Readers open it read-only (`mode=ro`): they create nothing and
switch nothing, so a run folder on a read-only disk can be reported and plotted. A
writer leaves the file in rollback-journal mode when it closes, which is what lets such
readers open it. Whatever SQLite says of a damaged file becomes a one-line `StoreError`.
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import zipfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np

from embevo.monitor.records import (
    COMMAND_COLUMNS,
    EXPLORATION_COLUMNS,
    SEASON_MEASURES,
    FrameRecord,
    RobotRecord,
    SeasonRecord,
    TrajectoryRecord,
    bytes_to_arrays,
    check_measure,
    insert_statement,
    measure_table,
    season_series,
)

STEP_COLUMNS = ", ".join(f"{column} INTEGER" for column in COMMAND_COLUMNS)

SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS robots (
    replicate INTEGER, generation INTEGER, robot INTEGER,
    fitness INTEGER, score REAL, role TEXT, partner INTEGER,
    chromosome BLOB, mask BLOB, collisions INTEGER, distance REAL, {STEP_COLUMNS},
    coverage REAL, loop_share REAL,
    PRIMARY KEY (replicate, generation, robot));
CREATE TABLE IF NOT EXISTS seasons (
    replicate INTEGER, generation INTEGER, mating_seconds REAL,
    frames_sent INTEGER, frames_collided INTEGER, frames_lost INTEGER,
    frames_damaged INTEGER, joint_coverage REAL, PRIMARY KEY (replicate, generation));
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

SCHEMA_TABLES = ("meta", "robots", "seasons", "frames", "trajectories", "checkpoint")
STORE_NAME = "records.sqlite"
META_KEYS = ("config", "arena", "embevo")
"""What every store's meta holds."""


class StoreError(RuntimeError):
    """A store that cannot be read or written; the message is one line."""


class StoreGone(StoreError):
    """The store's file was deleted (or replaced) while it was being written: what was
    written is lost with it."""


def _ro_uri(path: Path, immutable: bool = False) -> str:
    return f"{path.resolve().as_uri()}?mode=ro{'&immutable=1' if immutable else ''}"


def create_whole(path: Path, schema: str, fill: Callable[[sqlite3.Connection], None]) -> None:
    """A new SQLite file at `path` with `schema` and what `fill` writes, made under a
    temporary name and renamed: a kill leaves either no file or a whole one."""
    partial = path.with_name(path.name + ".partial")
    partial.unlink(missing_ok=True)
    try:
        db = sqlite3.connect(partial)
        try:
            with db:
                db.executescript(schema)
                fill(db)
        finally:
            db.close()
        os.replace(partial, path)
    except sqlite3.DatabaseError as error:
        partial.unlink(missing_ok=True)
        raise StoreError(f"{path}: cannot create it: {error}") from None
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


def write_meta(db: sqlite3.Connection, meta: dict[str, object]) -> None:
    db.executemany("INSERT INTO meta VALUES (?, ?)", [(k, json.dumps(v)) for k, v in meta.items()])


class Records:
    """What every embevo SQLite record shares: one connection, damage as `StoreError`,
    and a writer that leaves the file in rollback-journal mode when it closes."""

    def __init__(self, path: Path, db: sqlite3.Connection, readonly: bool) -> None:
        self.path, self._db, self.readonly = Path(path), db, readonly
        try:
            found = self.path.stat()
            self._identity: tuple[int, int] | None = (found.st_dev, found.st_ino)
        except OSError:
            self._identity = None
        self._known_columns: dict[str, set[str]] = {}

    @contextlib.contextmanager
    def _guard(self, doing: str) -> Iterator[None]:
        try:
            yield
        except sqlite3.DatabaseError as error:
            raise StoreError(f"{self.path}: cannot {doing}: {error}") from None

    def close(self) -> None:
        """Close; a writer first leaves the file in rollback-journal mode (see module)."""
        if not self.readonly:
            with contextlib.suppress(sqlite3.DatabaseError):
                self._db.execute("PRAGMA journal_mode=DELETE")
        self._db.close()

    @contextlib.contextmanager
    def snapshot(self) -> Iterator[None]:
        """Reads inside see one state of the records while a writer goes on adding
        generations (one read transaction, which WAL keeps whole), so that measures read
        one after another agree on how many generations there are. Nested, the outer one
        holds."""
        if self._db.in_transaction:
            yield
            return
        with self._guard("begin a read"):
            self._db.execute("BEGIN")
        try:
            yield
        finally:
            with contextlib.suppress(sqlite3.DatabaseError):
                self._db.rollback()

    def columns(self, table: str) -> tuple[str, ...]:
        """The columns of one of the store's tables, in order."""
        with self._guard("read its tables"):
            return tuple(row[1] for row in self._db.execute(f"PRAGMA table_info({table})"))

    def has_measure(self, table: str, column: str) -> bool:
        """Whether the store records `column` (a store written before embevo recorded the
        exploration measures lacks them)."""
        if table not in self._known_columns:
            self._known_columns[table] = set(self.columns(table))
        return column in self._known_columns[table]

    def add_missing_columns(self) -> None:
        """Give a store written by an older embevo the exploration columns (NULL in its
        older rows), so that a resumed run records them from then on."""
        with self._guard("add the exploration columns"), self._db:
            for table, names in EXPLORATION_COLUMNS.items():
                present = set(self.columns(table))
                for name in names:
                    if name not in present:
                        self._db.execute(f"ALTER TABLE {table} ADD COLUMN {name} REAL")
        self._known_columns = {}

    def query(self, sql: str, args: Sequence[object] = ()) -> list[tuple]:
        """Rows of a read query, with damage reported as a `StoreError`."""
        with self._guard("read its records"):
            return self._db.execute(sql, args).fetchall()

    def check_still_there(self) -> None:
        """A StoreGone if the file this store writes is no longer at its path (deleted,
        its folder with it, or replaced by another file)."""
        try:
            there = self.path.stat()
        except OSError:
            there = None
        if there is None or (there.st_dev, there.st_ino) != self._identity:
            raise StoreGone(f"{self.path} was deleted while the run was writing it: its "
                            "records are lost")

    def check_whole(self) -> None:
        """A StoreError unless SQLite finds every page of the file sound (`quick_check`):
        a reader that will serve the records for a long time checks them once first."""
        with self._guard("check it"):
            verdict = self._db.execute("PRAGMA quick_check(1)").fetchone()[0]
        if verdict != "ok":
            raise StoreError(f"{self.path}: damaged records ({' '.join(verdict.split())}); "
                             "it is left as it is")

    def note(self, key: str, value: object) -> None:
        """Set one meta entry (a process run's link counts, written when it ends)."""
        with self._guard("write its meta"), self._db:
            self._db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                             (key, json.dumps(value)))

    def connectivity(self, replicate: int) -> np.ndarray | None:
        """Replicate `replicate`'s connectivity matrix as the run kept it in its meta;
        None in a store written before runs kept it."""
        kept = self.meta().get("connectivity")
        matrix = kept.get(str(replicate)) if isinstance(kept, dict) else None
        if matrix is None:
            return None
        try:
            return np.array(matrix, dtype=np.int64).reshape(len(matrix), -1)
        except (TypeError, ValueError):
            raise StoreError(f"{self.path}: its meta is damaged (connectivity)") from None

    def meta(self) -> dict[str, object]:
        with self._guard("read its meta"):
            rows = self._db.execute("SELECT key, value FROM meta").fetchall()
        try:
            return {k: json.loads(v) for k, v in rows}
        except (TypeError, ValueError, RecursionError):
            raise StoreError(f"{self.path}: its meta is damaged (not JSON)") from None


class Store(Records):
    """An experiment's SQLite record; open it with `create`, `open` or `open_readonly`."""

    @classmethod
    def create(cls, path: Path, meta: dict[str, object]) -> Store:
        """A new store at `path` holding `meta`, whole or not at all."""
        path = Path(path)
        create_whole(path, SCHEMA, lambda db: write_meta(db, meta))
        return cls.open(path)

    @classmethod
    def open(cls, path: Path) -> Store:
        """The store at `path`, for writing (WAL). Its writer may be another thread than
        its opener (a run records from a recorder thread), one at a time."""
        path = Path(path)
        if not path.is_file():
            raise StoreError(f"{path.parent} holds no run ({path.name} is missing)")
        try:
            db = sqlite3.connect(path, check_same_thread=False)
        except sqlite3.DatabaseError as error:
            raise StoreError(f"{path}: not a readable embevo store: {error}") from None
        store = cls(path, db, readonly=False)
        store._check()
        with store._guard("check it"):
            verdict = db.execute("PRAGMA quick_check(1)").fetchone()[0]
        if verdict != "ok":
            db.close()
            raise StoreError(f"{path}: damaged records ({' '.join(verdict.split())}); "
                             "it is left as it is")
        with store._guard("open it for writing"):
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")
        store.add_missing_columns()
        return store

    @classmethod
    def open_readonly(cls, path: Path) -> Store:
        """The store at `path`, read-only: nothing is created, changed or switched."""
        path = Path(path)
        if not path.is_file():
            raise StoreError(f"{path.parent} holds no run ({path.name} is missing)")
        try:
            db = sqlite3.connect(_ro_uri(path), uri=True)
            db.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except sqlite3.OperationalError:
            if Path(str(path) + "-wal").exists():
                raise StoreError(f"{path}: cannot be opened read-only while its WAL cannot "
                                 "be shared (open it where it can be written)") from None
            # a WAL-mode file with no WAL beside it, where no -shm can be made: nobody is
            # writing it, so it can be read as the immutable file it is
            db = sqlite3.connect(_ro_uri(path, immutable=True), uri=True)
        except sqlite3.DatabaseError as error:
            raise StoreError(f"{path}: not a readable embevo store: {error}") from None
        store = cls(path, db, readonly=True)
        store._check()
        return store

    def _check(self) -> None:
        with self._guard("read its meta"):
            tables = {name for (name,) in self._db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if "meta" not in tables:
                self._db.close()
                raise StoreError(f"{self.path}: holds no run (no meta: not an embevo store, "
                                 "or its creation was interrupted); start anew with --force")
            missing = set(SCHEMA_TABLES) - tables
            if missing:
                self._db.close()
                raise StoreError(f"{self.path}: not an embevo store (tables missing: "
                                 f"{', '.join(sorted(missing))})")
        meta = self.meta()
        absent = [k for k in META_KEYS if k not in meta]
        if absent:
            self._db.close()
            raise StoreError(f"{self.path}: holds no run (meta lacks {', '.join(absent)})")

    def write_generation(
        self,
        generation: int,
        robots: Iterable[RobotRecord],
        seasons: Iterable[SeasonRecord],
        frames: Iterable[FrameRecord],
        trajectories: Iterable[TrajectoryRecord],
        checkpoint: bytes,
    ) -> None:
        """Everything about `generation`, and the state to resume after it, atomically."""
        self.check_still_there()
        with self._guard(f"write generation {generation + 1}"), self._db:
            self._db.executemany(insert_statement("robots", RobotRecord),
                                 (r.row() for r in robots))
            self._db.executemany(insert_statement("seasons", SeasonRecord),
                                 (s.row() for s in seasons))
            self._db.executemany(insert_statement("frames", FrameRecord),
                                 (f.row() for f in frames))
            self._db.executemany(insert_statement("trajectories", TrajectoryRecord),
                                 (t.row() for t in trajectories))
            self._db.execute("INSERT OR REPLACE INTO checkpoint VALUES (1, ?, ?)",
                             (generation + 1, checkpoint))

    def checkpoint(self) -> tuple[int, bytes] | None:
        """(next generation, state) of the last finished generation, or None."""
        with self._guard("read its checkpoint"):
            row = self._db.execute("SELECT generation, state FROM checkpoint").fetchone()
        return None if row is None else (int(row[0]), bytes(row[1]))

    def generations_done(self) -> int:
        with self._guard("read its checkpoint"):
            row = self._db.execute("SELECT generation FROM checkpoint").fetchone()
        return 0 if row is None else int(row[0])

    def replicates(self) -> list[int]:
        return [r for (r,) in self.query(
            "SELECT DISTINCT replicate FROM robots ORDER BY replicate")]

    def per_robot(self, replicate: int, column: str) -> np.ndarray:
        """(generations, robots) of one robots-table column of one replicate, as float,
        NaN where the robot was dead (a dead robot's supervisor scores nobody) and where
        the store does not record it."""
        value = check_measure(column) if self.has_measure("robots", column) else "NULL"
        return measure_table(self.query(
            f"SELECT generation, robot, role, {value} FROM robots "
            "WHERE replicate = ? ORDER BY generation, robot", (replicate,)))

    def per_season(self, replicate: int, column: str) -> np.ndarray:
        """(generations,) of one seasons-table column of one replicate, NaN where the
        store does not record it."""
        value = (check_measure(column, SEASON_MEASURES)
                 if self.has_measure("seasons", column) else "NULL")
        return season_series(self.query(
            f"SELECT generation, {value} FROM seasons WHERE replicate = ? ORDER BY generation",
            (replicate,)))

    def config_data(self) -> dict:
        """The run's config as stored (a plain table)."""
        config = self.meta()["config"]
        if not isinstance(config, dict):
            raise StoreError(f"{self.path}: its stored config is damaged")
        return config

    def fitness(self, replicate: int) -> np.ndarray:
        """(generations, robots) fitness of one replicate, NaN for dead robots."""
        return self.per_robot(replicate, "fitness")

    def robot_rows(self, replicate: int | None = None) -> list[tuple]:
        return self._rows("robots", "replicate, generation, robot", replicate)

    def frame_rows(self, replicate: int | None = None) -> list[tuple]:
        return self._rows("frames", "replicate, generation, idx", replicate)

    def season_rows(self, replicate: int | None = None) -> list[tuple]:
        return self._rows("seasons", "replicate, generation", replicate)

    def trajectory_rows(self, replicate: int | None = None) -> list[tuple]:
        return self._rows("trajectories", "replicate, generation", replicate)

    def _rows(self, table: str, order: str, replicate: int | None) -> list[tuple]:
        where, args = ("", ()) if replicate is None else (" WHERE replicate = ?", (replicate,))
        return self.query(f"SELECT * FROM {table}{where} ORDER BY {order}", args)

    def trajectory(self, replicate: int, generation: int) -> tuple[int, dict] | None:
        rows = self.query("SELECT every, data FROM trajectories WHERE replicate = ? "
                          "AND generation = ?", (replicate, generation))
        if not rows:
            return None
        try:
            return int(rows[0][0]), bytes_to_arrays(bytes(rows[0][1]))
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):
            raise StoreError(f"{self.path}: the trajectory of replicate {replicate}, "
                             f"generation {generation + 1} is damaged") from None
