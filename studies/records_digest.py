"""A digest of what a run records, to compare two embevo versions run for run.

Runs a preset for a few generations (with any overrides), then prints one SHA-256 per
records table (robots, seasons, frames, trajectories) and the run's final fitness.
Run it under two versions (PYTHONPATH=other/src for the other) with the same arguments:
equal digests mean the same records. With --without-exploration the observer's
exploration measures (columns coverage, loop_share, joint_coverage; a trajectory's visited
cells) are left out, to compare with an embevo from before it recorded them.
Run: .venv/bin/python studies/records_digest.py exp3 --generations 5 [--set section.key=value ...]
or:  .venv/bin/python studies/records_digest.py RUN_FOLDER (the records of a run as they are)
"""

from __future__ import annotations

import argparse
import hashlib
import io
import sqlite3
import sys
import tempfile
from pathlib import Path

import numpy as np

from embevo.experiment.config import ConfigError, load_config, parse_config
from embevo.experiment.runs import start_run
from embevo.experiment.study import parse_value, set_path
from embevo.monitor.store import STORE_NAME, Store, StoreError

TABLES = ("robots", "seasons", "frames", "trajectories")
EXPLORATION = {"coverage", "loop_share", "joint_coverage"}
RECORDED = ("pose", "command", "touching", "code")
"""A trajectory's arrays from before the visited cells were kept."""


def table_rows(db: sqlite3.Connection, table: str, exploration: bool) -> list[tuple]:
    """A table's rows in key order; without the exploration measures unless asked."""
    columns = [row[1] for row in db.execute(f"PRAGMA table_info({table})")]
    if not exploration:
        columns = [c for c in columns if c not in EXPLORATION]
    rows = db.execute(f"SELECT {', '.join(columns)} FROM {table} ORDER BY 1, 2, 3").fetchall()
    if table != "trajectories" or exploration:
        return rows
    out = []
    for *key, data in rows:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            out.append((*key, *(npz[name].tobytes() for name in RECORDED if name in npz)))
    return out


def digest(db: sqlite3.Connection, exploration: bool) -> None:
    """Print one digest per table of an open store, and the last generation's best."""
    for table in TABLES:
        rows = table_rows(db, table, exploration)
        print(f"{table:13s} {len(rows):6d} rows  "
              f"{hashlib.sha256(repr(rows).encode()).hexdigest()[:16]}")
    best = db.execute("SELECT max(fitness) FROM robots WHERE generation = "
                      "(SELECT max(generation) FROM robots)").fetchone()[0]
    print(f"best fitness in the last generation: {best}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("preset", help="a preset or config to run, or the folder of a run "
                                       "already recorded (its records are digested as they are)")
    parser.add_argument("--generations", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--without-exploration", action="store_true",
                        help="leave the exploration measures out (to compare with older "
                             "versions)")
    args = parser.parse_args()
    exploration = not args.without_exploration
    folder = Path(args.preset)
    try:
        if folder.is_dir():
            store = Store.open_readonly(folder / STORE_NAME)  # checked, then read as SQL
            store.close()
            db = sqlite3.connect(f"file:{folder / STORE_NAME}?mode=ro", uri=True)
            try:
                digest(db, exploration)
            finally:
                db.close()
            return
        data = load_config(args.preset).model_dump(mode="json")
        data["experiment"]["generations"] = args.generations
        for item in args.set:
            path, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set {item!r}: expected SECTION.KEY=VALUE of a config field")
            set_path(data, path.strip(), parse_value(value.strip()))
        config = parse_config(data)
    except (ConfigError, StoreError, ValueError, sqlite3.DatabaseError) as error:
        sys.exit(f"error: {error}")
    with tempfile.TemporaryDirectory() as tmp:
        run = start_run(config, Path(tmp) / "run")
        run.run()
        run.close()
        db = sqlite3.connect(Path(tmp) / "run" / "records.sqlite")
        try:
            digest(db, exploration)
        finally:
            db.close()


if __name__ == "__main__":
    main()
