"""Sweeps: a study's grid points x replicates, run as Dask tasks (dask.distributed).

What a sweep runs is its study (`experiment.study`), every grid point's config
validated before anything runs. A task is a batch of replicates of one grid
point, run together on the batch world by `run_task` on any worker; the replicates'
records do not depend on the batch or the worker (replicate b is always child b of the
experiment seed). The driver, the only writer, puts each finished task's records into the
sweep's store in one transaction, so a killed sweep resumes with only what is missing.

Dask is the engine: a LocalCluster on 127.0.0.1 (processes, one thread each) by default,
or an existing scheduler; a task whose worker dies is re-run by Dask, a task that raises
is retried by Dask (`retries`). embevo keeps no queue of its own.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import os
import shutil
import socket
import tempfile
import urllib.parse
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from embevo import __version__
from embevo.experiment import runfolder
from embevo.experiment.config import ConfigError, parse_config
from embevo.experiment.one_world import most_replicates
from embevo.experiment.runs import start_run
from embevo.experiment.study import GridPoint, Study, SweepError, grid_points, study_from_data
from embevo.monitor.store import STORE_NAME, Store
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

SPEC_NAME = "sweep.toml"
TASKS_PER_WORKER = 4
"""Tasks a worker gets on average: enough to keep every worker busy to the end."""
TASK_PREFIX = "embevo-task-"
"""How a task's scratch folder is named in the temporary folder (`task_folder`)."""
RETRIES = 2
"""Times Dask re-runs a task that raised (a dead worker's tasks are re-run anyway)."""
TASK_ROBOTS = 1_024
"""Most robots a task steps (replicates x robots), at least one replicate: a task's records
reach the store only when it ends, so a killed sweep loses its running tasks' work and the
progress moves task by task; batching replicates saves only the per-world overhead, small
beside a thousand robots' steps (a 1,014-robot replicate of 120 generations is some eight
minutes of one core)."""


def check_scheduler(address: str | None) -> None:
    """A SweepError unless something listens at a tcp:// scheduler address (tried before
    anything is written); None, a local cluster, always passes."""
    if address is None or not address.startswith("tcp://"):
        return
    parsed = urllib.parse.urlsplit(address)
    try:
        port = parsed.port
    except ValueError:
        port = None
    if not parsed.hostname or port is None:
        raise SweepError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    try:
        with socket.create_connection((parsed.hostname, port), timeout=5):
            pass
    except OSError as error:
        raise SweepError(f"no Dask scheduler at {address}: "
                         f"{error.strerror or error}") from None


@dataclass(frozen=True)
class Task:
    """A batch of replicates of one grid point."""

    point: int
    replicates: tuple[int, ...]

    @property
    def key(self) -> str:
        return f"embevo-point{self.point}-replicate{self.replicates[0]}"


def batch_size(points: int, replicates: int, workers: int) -> int:
    """Replicates per task: about `TASKS_PER_WORKER` tasks a worker, never more than one
    grid point's replicates."""
    return max(1, min(replicates, math.ceil(points * replicates
                                             / (TASKS_PER_WORKER * max(1, workers)))))


def task_replicates(robots: int) -> int:
    """The most replicates of `robots` robots in one task: within `TASK_ROBOTS` and what
    one world holds, at least one."""
    return max(1, min(most_replicates(robots), TASK_ROBOTS // robots))


def plan_tasks(points: int, replicates: int, workers: int,
               recorded: set[tuple[int, int]] = frozenset(),
               most: Sequence[int] | None = None) -> list[Task]:
    """The tasks of a sweep still to run: the replicates not in `recorded` (point,
    replicate), batched for `workers`, at most most[p] replicates a task of point p
    (`task_replicates`), taking the grid points in turn (each point's first batch, then
    each one's second...), so that a sweep stopped half-way holds about as many
    replicates of every point."""
    size = batch_size(points, replicates, workers)
    by_point = []
    for p in range(points):
        cut = min(size, most[p]) if most else size
        ids = [b for b in range(replicates) if (p, b) not in recorded]
        by_point.append([Task(p, tuple(ids[i:i + cut])) for i in range(0, len(ids), cut)])
    return [task for turn in itertools.zip_longest(*by_point) for task in turn
            if task is not None]


def run_task(config: dict, replicates: Sequence[int], threads: int | None = None) -> dict:
    """Run `replicates` of `config` to the end (on a worker) and return their records as
    plain rows by table, replicate ids as in a run of all of them."""
    if threads:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    with task_folder() as tmp:
        run = start_run(parse_config(config), tmp / "run", replicates=replicates)
        try:
            run.run()
        finally:
            run.close()
        store = Store.open_readonly(tmp / "run" / STORE_NAME)
        try:
            return {"robots": store.robot_rows(), "seasons": store.season_rows(),
                    "frames": store.frame_rows(), "trajectories": store.trajectory_rows()}
        finally:
            store.close()


@contextlib.contextmanager
def task_folder() -> Iterator[Path]:
    """A scratch folder in the temporary folder for one task's run, locked while the task
    lives. The folders of dead tasks (a worker killed, a sweep interrupted), which can
    hold hundreds of megabytes of records, are removed first: nothing holds their lock."""
    scratch = Path(tempfile.gettempdir())
    clear_dead_tasks(scratch)
    made = Path(tempfile.mkdtemp(prefix=f".{TASK_PREFIX}", dir=scratch))
    lock = runfolder.FolderLock(made)
    try:
        folder = made.with_name(made.name[1:])  # locked before another task can see it
        made.rename(folder)
        made = folder
        yield folder
    finally:
        shutil.rmtree(made, ignore_errors=True)
        lock.release()


def clear_dead_tasks(scratch: Path) -> list[Path]:
    """Remove the task folders in `scratch` that are this user's and whose lock is free;
    the folders removed."""
    removed = []
    for path in sorted(scratch.glob(f"{TASK_PREFIX}*")):
        try:
            if not path.is_dir() or path.is_symlink() or path.stat().st_uid != os.getuid():
                continue
            lock = runfolder.FolderLock(path)
        except (runfolder.FolderError, OSError):
            continue
        try:
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
        finally:
            lock.release()
    return removed


@dataclass(frozen=True)
class TaskDone:
    """What a progress display hears after each finished task."""

    task: Task
    label: str
    replicates_done: int
    replicates_total: int


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None,
                dashboard: bool) -> Iterator[tuple[object, int]]:
    """(client, workers): an existing cluster at `scheduler`, or a LocalCluster on
    127.0.0.1 with `workers` processes (one thread each) that is stopped afterwards."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as error:
            raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
        with client:
            yield client, max(1, len(client.scheduler_info().get("workers", {})))
        return
    count = workers or max(1, os.cpu_count() or 1)
    # The scheduler always runs an HTTP server: without --dashboard it serves no dashboard
    # and listens on a free loopback port; with it, the dashboard is on 127.0.0.1:8787.
    cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                           host="127.0.0.1",
                           dashboard_address="127.0.0.1:8787" if dashboard else "127.0.0.1:0",
                           scheduler_kwargs={"dashboard": dashboard},
                           silence_logs=logging.ERROR)
    try:
        with Client(cluster) as client:
            yield client, count
    finally:
        cluster.close()


def spec_text(spec: Study) -> str:
    """A sweep's `sweep.toml`: the study as run, a study file of its own."""
    import tomli_w

    return ("# The sweep as run: `embevo sweep THIS_FILE` runs it again.\n\n"
            + tomli_w.dumps(spec.as_data()))


def more_replicates(spec: Study, points: Sequence[GridPoint],
                    replicates: int) -> tuple[Study, list[GridPoint]]:
    """A sweep's study and grid points with `replicates` replicates a point. Only growth:
    replicate b's records depend on b alone (its seed is child b of the experiment seed),
    so the grown sweep records what a sweep of that many from the start does."""
    if replicates < spec.replicates:
        raise SweepError(f"--replicates {replicates}: the sweep has {spec.replicates} "
                         f"replicates a grid point already; a resumed sweep can only gain "
                         f"replicates")
    data = spec.as_data()
    data["sweep"] = {**data["sweep"], "replicates": replicates}
    grown = study_from_data(data, f"--replicates {replicates}")
    rebuilt = []
    for point in points:
        config = point.config.model_dump(mode="json")
        config["experiment"] = {**config["experiment"], "replicates": replicates}
        rebuilt.append(dataclasses.replace(point, config=parse_config(config, point.label)))
    return grown, rebuilt


class Sweep:
    """A sweep into one folder: its spec, grid points, store and lock."""

    def __init__(self, spec: Study, points: list[GridPoint], store: SweepStore,
                 lock: runfolder.FolderLock, provenance: dict) -> None:
        self.spec, self.points, self.store, self._lock = spec, points, store, lock
        self._provenance = provenance

    @property
    def out(self) -> Path:
        return self.store.path.parent

    @classmethod
    def start(cls, spec: Study, out: Path, force: bool = False) -> Sweep:
        """A new sweep in `out`; everything is validated before the folder is touched."""
        points = grid_points(spec)
        out = Path(out)
        refusal = (f"{out} already holds a sweep; use --force to overwrite it, or "
                   f"`embevo sweep --resume {out}` to finish it")
        runfolder.check_new(out, SWEEP_STORE_NAME, force, refusal)

        def write_spec() -> None:
            runfolder.atomic_write(out / SPEC_NAME, spec_text(spec))

        provenance = runfolder.provenance(spec.name, {}, spec.seed if spec.seed is not None
                                          else -1)
        with runfolder.claimed(out, SWEEP_STORE_NAME, force, refusal, write_spec,
                               provenance) as (lock, record):
            store = SweepStore.create(out / SWEEP_STORE_NAME, {
                "spec": spec.as_data(), "embevo": __version__}, [p.record() for p in points])
        return cls(spec, points, store, lock, record)

    @classmethod
    def resume(cls, out: Path, replicates: int | None = None) -> Sweep:
        """The sweep in `out`, to run what it is missing; with `replicates`, grown to that
        many replicates a grid point (checked before anything is written)."""
        out = Path(out)
        lock = runfolder.FolderLock(out) if out.is_dir() else None
        if lock is None:
            raise SweepError(f"{out} holds no sweep (not a folder)")
        try:
            reader = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
            try:  # rebuilt from a reader: a sweep that cannot be resumed is left untouched
                spec = study_from_data(reader.meta()["spec"], str(reader.path))
                points = [GridPoint(p.point, p.preset, tuple(p.overrides.items()),
                                    parse_config(p.config, f"{reader.path} point {p.point}"),
                                    p.label) for p in reader.points()]
                reader.check_whole()
            except (KeyError, TypeError, ConfigError) as error:
                raise SweepError(f"{reader.path}: its sweep cannot be rebuilt ({error})") from None
            finally:
                reader.close()
            grown = None if replicates is None else more_replicates(spec, points, replicates)
            store = SweepStore.open(out / SWEEP_STORE_NAME)
            if grown is not None and grown[0] != spec:
                spec, points = grown
                store.grow(spec.as_data(), {p.point: p.record().config for p in points})
                runfolder.atomic_write(out / SPEC_NAME, spec_text(spec))
        except BaseException:
            lock.release()
            raise
        return cls(spec, points, store, lock, runfolder.begin_session(out))

    def missing(self, workers: int) -> list[Task]:
        """The tasks whose records are not in the store yet, batched for `workers`."""
        return plan_tasks(len(self.points), self.spec.replicates, workers,
                          self.store.recorded(),
                          [task_replicates(p.config.individuals) for p in self.points])

    def run(self, client, workers: int, threads: int | None,
            progress: Callable[[TaskDone], None] | None = None) -> None:
        """Submit every missing task and record each as it finishes."""
        from distributed import as_completed

        tasks = self.missing(workers)
        total = len(self.points) * self.spec.replicates
        done = total - sum(len(t.replicates) for t in tasks)
        futures = {client.submit(run_task, self.points[t.point].config.model_dump(mode="json"),
                                 list(t.replicates), threads, key=t.key, pure=False,
                                 retries=RETRIES): t for t in tasks}
        try:
            for future in as_completed(futures):
                task = futures[future]
                self.store.write_task(task.point, task.replicates, future.result())
                done += len(task.replicates)
                if progress:
                    progress(TaskDone(task, self.points[task.point].label, done, total))
        finally:
            for future in futures:
                future.cancel()

    def close(self, outcome: str = "finished") -> None:
        """Close the store, note how this session ended in `run.json`, unlock."""
        try:
            done = len(self.store.recorded())
            self.store.close()
            runfolder.end_session(self.out, self._provenance, outcome, done,
                                  "replicates_done")
        finally:
            self._lock.release()
