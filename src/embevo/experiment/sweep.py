"""Sweeps: a grid of settings x replicates, run as Dask tasks (dask.distributed).

A sweep is presets x the product of grid values (config field paths, such as
`evolution.mutation_rate = [0.01, 0.03]`) x N replicates. Every grid point's config is
built and validated before anything runs. A task is a batch of replicates of one grid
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
import itertools
import math
import os
import socket
import tempfile
import tomllib
import urllib.parse
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from embevo import __version__
from embevo.experiment import runfolder
from embevo.experiment.config import Config, ConfigError, load_config, parse_config
from embevo.experiment.runner import Run
from embevo.monitor.store import STORE_NAME, Store
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, PointRecord, SweepStore
from embevo.tomlfiles import read_toml
from embevo.world.arena import ArenaError, load_arena

SPEC_NAME = "sweep.toml"
TASKS_PER_WORKER = 4
"""Tasks a worker gets on average: enough to keep every worker busy to the end."""
RETRIES = 2
"""Times Dask re-runs a task that raised (a dead worker's tasks are re-run anyway)."""


class SweepError(ValueError):
    """A sweep that cannot be run; the message is one line naming what is wrong."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class SweepSection(_Strict):
    name: Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9._-]+$")] = (
        "sweep")
    presets: Annotated[list[str], Field(min_length=1)]
    replicates: Annotated[int, Field(ge=1, le=1024)]
    generations: Annotated[int | None, Field(ge=1, le=100_000)] = None
    seed: Annotated[int | None, Field(ge=0)] = None


class Variant(_Strict):
    """A named set of config values, applied together (one reading of the rules, say)."""

    name: Annotated[str, Field(min_length=1, max_length=100)]
    set: dict[str, object]
    presets: list[str] | None = None
    """The presets this variant applies to (all by default)."""


class StudyFile(_Strict):
    """A sweep as a reviewable TOML file: `[sweep]`, `[grid]` (a product of values) and
    `[[variants]]` (named sets of values, one at a time)."""

    sweep: SweepSection
    grid: dict[str, Annotated[list, Field(min_length=1)]] = {}
    variants: list[Variant] = []


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs: presets (names or config paths), grid, replicates."""

    name: str
    presets: tuple[str, ...]
    grid: tuple[tuple[str, tuple[object, ...]], ...]
    replicates: int
    generations: int | None = None
    seed: int | None = None
    variants: tuple[tuple[str, tuple[tuple[str, object], ...], tuple[str, ...]], ...] = ()
    """(name, settings, presets it applies to or () for all)."""

    def as_data(self) -> dict:
        data: dict = {"sweep": {"name": self.name, "presets": list(self.presets),
                                "replicates": self.replicates},
                      "grid": {path: list(values) for path, values in self.grid},
                      "variants": [{"name": name, "set": dict(values),
                                    **({"presets": list(only)} if only else {})}
                                   for name, values, only in self.variants]}
        for key in ("generations", "seed"):
            if getattr(self, key) is not None:
                data["sweep"][key] = getattr(self, key)
        return data


def study_from_data(data: dict, source: str, folder: Path | None = None) -> SweepSpec:
    """The sweep of a parsed study file; config paths in it are taken from `folder`."""
    try:
        study = StudyFile.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        message = first["msg"].removeprefix("Value error, ")
        raise SweepError(f"{source}: {where}: {message}") from None
    presets = tuple(str(folder / p) if folder and p.endswith(".toml")
                    and not Path(p).is_absolute() else p for p in study.sweep.presets)
    s = study.sweep
    names = [v.name for v in study.variants]
    if len(set(names)) != len(names):
        raise SweepError(f"{source}: a variant name is given twice: {', '.join(names)}")
    for v in study.variants:
        unknown = set(v.presets or ()) - set(study.sweep.presets)
        if unknown:
            raise SweepError(f"{source}: variant {v.name!r} names presets not in the sweep: "
                             f"{', '.join(sorted(unknown))}")
    variants = tuple((v.name, tuple(v.set.items()), tuple(v.presets or ()))
                     for v in study.variants)
    return SweepSpec(s.name, presets, tuple((k, tuple(v)) for k, v in study.grid.items()),
                     s.replicates, s.generations, s.seed, variants)


def load_study(path: Path) -> SweepSpec:
    """The sweep of a study file (`[sweep]` and `[grid]`)."""
    return study_from_data(read_toml(path, SweepError), str(path), path.parent)


def is_study(path: str) -> bool:
    """Whether `path` names a study file (a TOML file with a `[sweep]` table); a `.toml`
    file that cannot be read as TOML is a SweepError saying why."""
    candidate = Path(path)
    if candidate.suffix != ".toml" or not candidate.is_file():
        return False
    return "sweep" in read_toml(candidate, SweepError)


MAX_GRID_POINTS = 10_000
"""The most grid points a sweep may have (each is a config validated before anything
runs, and a row of the sweep's store)."""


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


def parse_value(text: str) -> object:
    """A grid value from the command line: a TOML value (0.01, true, "x"), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text


def parse_grid(option: str) -> tuple[str, tuple[object, ...]]:
    """`PATH=V1,V2,...` as (path, values)."""
    path, sep, values = option.partition("=")
    if not sep or not path.strip() or not values.strip():
        raise SweepError(f"--grid {option!r}: expected PATH=V1,V2 (for example "
                         "evolution.mutation_rate=0.01,0.03)")
    return path.strip(), tuple(parse_value(v.strip()) for v in values.split(","))


def set_path(data: dict, path: str, value: object) -> dict:
    """`data` with the config field at dotted `path` set to `value`."""
    parts = path.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if not isinstance(child, dict):
            known = ", ".join(k for k, v in node.items() if isinstance(v, dict))
            raise SweepError(f"grid path {path!r}: no section {'.'.join(parts[:i + 1])!r}; "
                             f"sections: {known}")
        node = child
    if parts[-1] not in node:
        raise SweepError(f"grid path {path!r}: no field {parts[-1]!r} in "
                         f"[{'.'.join(parts[:-1]) or 'config'}]; fields: {', '.join(node)}")
    node[parts[-1]] = value
    return data


@dataclass(frozen=True)
class GridPoint:
    """One setting of a sweep: a preset with a variant's and the grid's values applied."""

    point: int
    preset: str
    overrides: tuple[tuple[str, object], ...]
    config: Config
    label: str

    def record(self) -> PointRecord:
        return PointRecord(self.point, self.label, self.preset, dict(self.overrides),
                           self.config.model_dump(mode="json"))


def grid_points(spec: SweepSpec) -> list[GridPoint]:
    """Every grid point's config (presets x variants x the grid's product), validated;
    the first problem raises, naming it."""
    points = []
    paths = [path for path, _ in spec.grid]
    if len(set(paths)) != len(paths):
        raise SweepError(f"a grid path is given twice: {', '.join(paths)}")
    variants = spec.variants or (("", (), ()),)
    count = len(spec.presets) * len(variants) * math.prod(len(v) for _, v in spec.grid)
    if count > MAX_GRID_POINTS:
        raise SweepError(f"the grid has {count:,} points (presets x variants x the product "
                         f"of its values); a sweep may have at most {MAX_GRID_POINTS:,}")
    arenas: set[tuple[str, int]] = set()
    for preset in spec.presets:
        base = load_config(preset).model_dump(mode="json")
        name = Path(preset).stem if preset.endswith(".toml") else preset
        for variant, settings, only in variants:
            if only and preset not in only:
                continue
            for values in itertools.product(*(v for _, v in spec.grid)):
                data = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
                data["experiment"] = {**data["experiment"], "replicates": spec.replicates}
                for key in ("generations", "seed"):
                    if getattr(spec, key) is not None:
                        data["experiment"][key] = getattr(spec, key)
                grid = tuple(zip(paths, values, strict=True))
                for path, value in (*settings, *grid):
                    set_path(data, path, value)
                label = " ".join([name, *([f"[{variant}]"] if variant else []),
                                  *(f"{k}={v}" for k, v in grid)])
                config = parse_config(data, label)
                arena = (config.world.arena, config.population.robots)
                if arena not in arenas:
                    try:
                        load_arena(*arena)
                    except ArenaError as error:
                        raise SweepError(f"{label}: {error}") from None
                    arenas.add(arena)
                points.append(GridPoint(len(points), preset, (*settings, *grid), config,
                                        label))
    return points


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


def plan_tasks(points: int, replicates: int, workers: int,
               recorded: set[tuple[int, int]] = frozenset()) -> list[Task]:
    """The tasks of a sweep still to run, grid point after grid point: the replicates not
    in `recorded` (point, replicate), batched for `workers`."""
    size = batch_size(points, replicates, workers)
    tasks = []
    for p in range(points):
        ids = [b for b in range(replicates) if (p, b) not in recorded]
        tasks += [Task(p, tuple(ids[i:i + size])) for i in range(0, len(ids), size)]
    return tasks


def run_task(config: dict, replicates: Sequence[int], threads: int | None = None) -> dict:
    """Run `replicates` of `config` to the end (on a worker) and return their records as
    plain rows by table, replicate ids as in a run of all of them."""
    if threads:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    with tempfile.TemporaryDirectory(prefix="embevo-task-") as tmp:
        run = Run.start(parse_config(config), Path(tmp) / "run", replicates=replicates)
        try:
            run.run()
        finally:
            run.close()
        store = Store.open_readonly(Path(tmp) / "run" / STORE_NAME)
        try:
            return {"robots": store.robot_rows(), "seasons": store.season_rows(),
                    "frames": store.frame_rows(), "trajectories": store.trajectory_rows()}
        finally:
            store.close()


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


class Sweep:
    """A sweep into one folder: its spec, grid points, store and lock."""

    def __init__(self, spec: SweepSpec, points: list[GridPoint], store: SweepStore,
                 lock: runfolder.FolderLock, provenance: dict) -> None:
        self.spec, self.points, self.store, self._lock = spec, points, store, lock
        self._provenance = provenance

    @property
    def out(self) -> Path:
        return self.store.path.parent

    @classmethod
    def start(cls, spec: SweepSpec, out: Path, force: bool = False) -> Sweep:
        """A new sweep in `out`; everything is validated before the folder is touched."""
        points = grid_points(spec)
        out = Path(out)
        refusal = (f"{out} already holds a sweep; use --force to overwrite it, or "
                   f"`embevo sweep --resume {out}` to finish it")
        runfolder.check_new(out, SWEEP_STORE_NAME, force, refusal)
        lock = runfolder.claim(out, SWEEP_STORE_NAME, force, refusal)
        path = out / SWEEP_STORE_NAME
        try:
            import tomli_w

            (out / SPEC_NAME).write_text(
                "# The sweep as run: `embevo sweep THIS_FILE` runs it again.\n\n"
                + tomli_w.dumps(spec.as_data()), encoding="utf-8")
            record = runfolder.begin_session(out, runfolder.provenance(
                spec.name, {}, spec.seed if spec.seed is not None else -1))
            store = SweepStore.create(path, {"spec": spec.as_data(), "embevo": __version__},
                                      [p.record() for p in points])
        except BaseException:
            lock.release()
            raise
        return cls(spec, points, store, lock, record)

    @classmethod
    def resume(cls, out: Path) -> Sweep:
        """The sweep in `out`, to run what it is missing."""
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
            store = SweepStore.open(out / SWEEP_STORE_NAME)
        except BaseException:
            lock.release()
            raise
        return cls(spec, points, store, lock, runfolder.begin_session(out))

    def missing(self, workers: int) -> list[Task]:
        """The tasks whose records are not in the store yet, batched for `workers`."""
        return plan_tasks(len(self.points), self.spec.replicates, workers,
                          self.store.recorded())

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
