"""A digest of what a run records, to compare two embevo versions run for run.

Runs a preset for a few generations (with any overrides), then prints one SHA-256 per
records table (robots, seasons, frames, trajectories) and the run's final fitness.
Run it under two versions (PYTHONPATH=other/src for the other) with the same arguments:
equal digests mean the same records.
Run: .venv/bin/python studies/records_digest.py exp3 --generations 5 [--set section.key=value ...]
"""

from __future__ import annotations

import argparse
import hashlib
import sqlite3
import tempfile
from pathlib import Path

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run

TABLES = ("robots", "seasons", "frames", "trajectories")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("preset")
    parser.add_argument("--generations", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    args = parser.parse_args()
    data = load_config(args.preset).model_dump(mode="json")
    data["experiment"]["generations"] = args.generations
    for item in args.set:
        path, value = item.split("=", 1)
        section, key = path.split(".", 1)
        data[section][key] = type(data[section][key])(value)
    with tempfile.TemporaryDirectory() as tmp:
        run = Run.start(parse_config(data), Path(tmp) / "run")
        run.run()
        run.close()
        db = sqlite3.connect(Path(tmp) / "run" / "records.sqlite")
        for table in TABLES:
            rows = db.execute(f"SELECT * FROM {table} ORDER BY 1, 2, 3").fetchall()
            digest = hashlib.sha256(repr(rows).encode()).hexdigest()[:16]
            print(f"{table:13s} {len(rows):6d} rows  {digest}")
        best = db.execute("SELECT max(fitness) FROM robots WHERE generation = ?",
                          (args.generations - 1,)).fetchone()[0]
        print(f"best fitness in the last generation: {best}")
        db.close()


if __name__ == "__main__":
    main()
