"""The rows of an experiment's record, as the runner, the process monitor and the sweeps
write them: one dataclass per table, whose fields name its columns in order (a robot's
command steps spread over one column per command), and the codecs of the blobs they hold
(bit arrays, .npz archives)."""

from __future__ import annotations

import io
import math
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from embevo.fitness import COMMAND_NAMES

DEAD = "dead"
"""The role a dead robot is recorded with (beside `selection.RoleKind`'s): its fitness
never counts."""
COMMAND_COLUMNS = tuple(f"steps_{name}" for name in COMMAND_NAMES)
"""The robots table's columns of steps under each command (FF .. TLL, RESCUE)."""
EXPLORATION_COLUMNS = {"robots": ("coverage", "loop_share"), "seasons": ("joint_coverage",)}
"""The observer's exploration measures (`world.exploration`), the last columns of their
tables. A store written before embevo recorded them lacks them: readers read them as
missing (NaN), and a writer that resumes it adds them (NULL in the older rows)."""

ROBOT_MEASURES = ("fitness", "score", "collisions", "distance", *COMMAND_COLUMNS,
                  *EXPLORATION_COLUMNS["robots"])
SEASON_MEASURES = ("mating_seconds", *EXPLORATION_COLUMNS["seasons"])


def fields_of(record: object) -> tuple:
    """A record's fields in order, as they are (`dataclasses.astuple` deep-copies every
    value, which costs more than writing the row)."""
    return tuple(vars(record).values())


@dataclass(frozen=True)
class RobotRecord:
    """One robot in one generation: its season and what it did in the mating season.

    `chromosome` is the one evaluated in the working season; `mask` the back-mutation
    mask after the mating season (empty without back-mutation prevention);
    `command_steps` the control periods it spent under FF .. TLL and RESCUE; `coverage`
    and `loop_share` what the observer saw of its exploration (`world.exploration`; loop
    share None for a season shorter than a loop window).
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
    command_steps: tuple[int, ...]
    coverage: float | None
    loop_share: float | None

    def row(self) -> tuple:
        values = fields_of(self)
        return (*values[:11], *self.command_steps, *(finite_or_none(v) for v in values[12:]))


def finite_or_none(value: float | None) -> float | None:
    """A measure as SQLite keeps it: NaN (no value) as NULL."""
    return None if value is None or math.isnan(value) else float(value)


@dataclass(frozen=True)
class SeasonRecord:
    """One replicate's seasons in one generation: the mating season's length and radio
    counts, and the population's joint coverage of the working season (live robots)."""

    replicate: int
    generation: int
    mating_seconds: float
    frames_sent: int
    frames_collided: int
    frames_lost: int
    frames_damaged: int
    joint_coverage: float | None

    def row(self) -> tuple:
        return (*fields_of(self)[:-1], finite_or_none(self.joint_coverage))


@dataclass(frozen=True)
class FrameRecord:
    """One radio frame as the monitor heard it in a mating season (`source` -1 and kind
    "?" for one that does not parse)."""

    replicate: int
    generation: int
    idx: int
    time: float
    source: int
    kind: str
    damaged: bool
    data: bytes

    def row(self) -> tuple:
        return fields_of(self)


@dataclass(frozen=True)
class TrajectoryRecord:
    """One replicate's recorded working season: every `every`-th control period's poses,
    commands, contacts and sensor codes, and the cells visited (an .npz archive)."""

    replicate: int
    generation: int
    every: int
    data: bytes

    def row(self) -> tuple:
        return fields_of(self)


def pack_bits(bits: np.ndarray | None) -> bytes:
    return b"" if bits is None else np.asarray(bits, dtype=np.uint8).tobytes()


NPZ_LEVEL = 1
"""zlib level of the stored .npz blobs: level 1 packs trajectories nearly as small as
numpy's default (6) at a fraction of the time a generation spends writing them."""


def arrays_to_bytes(compress: bool = True, **arrays: np.ndarray) -> bytes:
    """An .npz archive of `arrays` (what `np.load` reads), deflated at NPZ_LEVEL or
    stored as is."""
    buffer = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(buffer, "w", method, compresslevel=NPZ_LEVEL) as archive:
        for name, array in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
    return buffer.getvalue()


def bytes_to_arrays(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        return {name: npz[name] for name in npz.files}


def columns_of(record_type: type) -> tuple[str, ...]:
    """The table columns a record type's rows fill, in order."""
    names: list[str] = []
    for f in fields(record_type):
        names += COMMAND_COLUMNS if f.name == "command_steps" else [f.name]
    return tuple(names)


def insert_statement(table: str, record_type: type) -> str:
    """The INSERT of one row of `record_type` into `table`, its columns named."""
    columns = columns_of(record_type)
    return f"INSERT INTO {table} ({', '.join(columns)}) VALUES ({','.join('?' * len(columns))})"


def check_measure(column: str, measures: Sequence[str] = ROBOT_MEASURES) -> str:
    """`column` if it is one of `measures` (per robot in the robots table by default)."""
    if column not in measures:
        raise ValueError(f"unknown measure {column!r}; allowed: {', '.join(measures)}")
    return column


def measure_table(rows: Sequence[tuple]) -> np.ndarray:
    """(generations, robots) from rows of (generation, robot, role, value), NaN for the
    dead and for what is missing."""
    if not rows:
        return np.zeros((0, 0))
    out = np.full((max(r[0] for r in rows) + 1, max(r[1] for r in rows)), np.nan)
    for g, robot, role, value in rows:
        if role != DEAD and value is not None:
            out[g, robot - 1] = value
    return out


def season_series(rows: Sequence[tuple]) -> np.ndarray:
    """(generations,) from rows of (generation, value), NaN for what is missing."""
    out = np.full(max((r[0] for r in rows), default=-1) + 1, np.nan)
    for g, value in rows:
        if value is not None:
            out[g] = value
    return out
