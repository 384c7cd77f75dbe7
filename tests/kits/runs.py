"""Runs to the end, and their records as rows, to compare two runs."""

from __future__ import annotations

from pathlib import Path

from embevo.experiment.runs import resume_run, start_run
from embevo.monitor.store import STORE_NAME, Store


def records(out):
    store = Store.open_readonly(Path(out) / STORE_NAME)
    rows = (store.robot_rows(), store.frame_rows(),
            store._db.execute("SELECT * FROM seasons ORDER BY 1, 2").fetchall(),
            store._db.execute("SELECT * FROM trajectories ORDER BY 1, 2").fetchall())
    store.close()
    return rows


def run_to_end(config, out):
    run = start_run(config, out)
    run.run()
    run.close()


def killed_and_resumed(config, out, steps: int):
    """A run of `config` in `out` stopped after `steps` generations (as a kill leaves it),
    then resumed to its end; the resumed run (closed)."""
    first = start_run(config, out)
    for _ in range(steps):
        first.step()
    first.close("interrupted")
    resumed = resume_run(out)
    assert resumed.generation == steps
    resumed.run()
    resumed.close()
    return resumed
