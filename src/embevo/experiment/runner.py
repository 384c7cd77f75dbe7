"""The experiment runner: working seasons on the batch world (replicates are arenas of
one batch), mating seasons through each replicate's robots and radio, the monitor
recording every frame, and a checkpoint after every generation.

What each replicate is built from is `experiment.builders`; its seeds are the tree of
`seeding.Stream`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from embevo import __version__
from embevo.experiment import runfolder
from embevo.experiment.builders import Replicate, network_spec, new_replicate, new_world
from embevo.experiment.checkpoint import CheckpointError, pack_checkpoint, unpack_checkpoint
from embevo.experiment.config import Config, ConfigError, parse_config
from embevo.experiment.mating import run_mating_season
from embevo.experiment.one_world import one_world_problem
from embevo.genome import ChromosomeLayout, network_genes
from embevo.monitor.records import (
    DEAD,
    FrameRecord,
    RobotRecord,
    SeasonRecord,
    TrajectoryRecord,
    arrays_to_bytes,
    pack_bits,
)
from embevo.monitor.store import STORE_NAME, Store
from embevo.ramnet import Networks
from embevo.world import BatchWorld
from embevo.world.arena import Arena, build_arena, load_arena
from embevo.world.batch import SeasonResult
from embevo.world.exploration import joint_coverage
from embevo.world.recording import Recording, Trajectory


class RunError(RuntimeError):
    """A run that cannot start or resume (existing output, missing or bad records)."""


@dataclass(frozen=True)
class GenerationSummary:
    """What a progress display shows after each generation: over replicates, the mean
    of the population average and of the best robot (live robots only)."""

    generation: int
    average: float
    best: float
    mating_seconds: float


Progress = Callable[[GenerationSummary], None]


def replicate_ids(config: Config, chosen: Sequence[int] | None) -> tuple[int, ...]:
    """The replicates a run runs: `chosen` (distinct, each within the config's count), or
    all of the config's; refused (RunError) when their robots do not fit one world."""
    count = config.experiment.replicates
    ids = tuple(range(count)) if chosen is None else tuple(int(b) for b in chosen)
    if not ids or len(set(ids)) != len(ids) or not all(0 <= b < count for b in ids):
        raise ValueError(f"replicates {list(ids)} must be distinct, within 0..{count - 1}")
    problem = one_world_problem("experiment.replicates x robots", len(ids), config.individuals)
    if problem:
        raise RunError(problem)
    return ids


def _default_provenance(config: Config) -> dict:
    return runfolder.provenance(config.experiment.name, {}, config.experiment.seed)


PHASES = ("world", "tables", "mating", "records")
"""Where a generation's time goes: working seasons, configuring every robot (its network
and what the world memoises of it), mating seasons, and writing records and checkpoint."""


class Run:
    """A run of one experiment config into one output folder, which it holds locked.
    `timings` adds up the seconds each phase of a generation took (PHASES).

    This class runs the chapter's embedded GA; a config with a `[central]` section is a
    central baseline, `experiment.central_run.CentralRun` (`experiment.runs` picks)."""

    central = False
    """Whether this kind of run is a central baseline."""

    def __init__(self, config: Config, arena: Arena, store: Store, world: BatchWorld,
                 ids: tuple[int, ...], replicates: list, generation: int,
                 lock: runfolder.FolderLock, provenance: dict) -> None:
        self.config, self.arena, self.store = config, arena, store
        self.world, self.ids, self.replicates = world, ids, replicates
        self.generation = generation
        self.spec = network_spec(config)
        self.layout = ChromosomeLayout(self.spec.total_bits)
        self._lock, self._provenance = lock, provenance
        self.timings: dict[str, float] = dict.fromkeys(PHASES, 0.0)
        self._recorder = ThreadPoolExecutor(max_workers=1, thread_name_prefix="embevo-records")
        self._pending: Future | None = None

    @classmethod
    def start(cls, config: Config, out: Path, force: bool = False,
              provenance: dict | None = None, replicates: Sequence[int] | None = None) -> Run:
        """A new run writing into `out` (refused if `out` holds a run, unless `force`).

        `replicates` picks which of the config's replicates to run (all by default); each
        replicate's records are the same whichever others run beside it. Everything is
        built and checked (arena, placement, output path) before the folder is touched, so
        a refused run leaves an existing one exactly as it was.
        """
        ids = replicate_ids(config, replicates)
        cls._check_kind(config)
        out = Path(out)
        refusal = (f"{out} already holds a run; use --force to overwrite it, "
                   f"or `embevo resume {out}` to continue it")
        runfolder.check_new(out, STORE_NAME, force, refusal)
        arena = load_arena(config.world.arena, config.population.robots)
        population = cls._populations(config, ids)
        world = cls._world(config, arena, ids)
        layout = arena.layout.model_dump(mode="json")
        with runfolder.claimed(out, STORE_NAME, force, refusal,
                               lambda: runfolder.write_config(out, config, layout),
                               provenance or _default_provenance(config)) as (lock, record):
            connectivity = {str(b): rep.connectivity.tolist()
                            for b, rep in zip(ids, population, strict=True)}
            store = Store.create(out / STORE_NAME, {
                "config": config.model_dump(mode="json"), "arena": layout,
                "embevo": __version__, "replicates": list(ids), "connectivity": connectivity})
        return cls(config, arena, store, world, ids, population, 0, lock, record)

    @classmethod
    def resume(cls, out: Path) -> Run:
        """The run in `out`, from the generation after its last finished one."""
        out = Path(out)
        store_path = out / STORE_NAME
        if not store_path.is_file():
            raise RunError(f"{out} holds no run ({STORE_NAME} is missing)")
        lock = runfolder.FolderLock(out)
        try:
            reader = Store.open_readonly(store_path)
            try:
                parts = cls._rebuild(reader)
            finally:
                reader.close()
            store = Store.open(store_path)
        except BaseException:
            lock.release()
            raise
        config, arena, world, ids, replicates, generation, layout = parts
        if not (out / runfolder.CONFIG_NAME).exists():
            runfolder.write_config(out, config, layout)
        record = runfolder.begin_session(out)
        return cls(config, arena, store, world, ids, replicates, generation, lock, record)

    @classmethod
    def _check_kind(cls, config: Config) -> None:
        if (config.central is not None) != cls.central:
            kind = "a central baseline" if config.central is not None else "an embedded run"
            raise RunError(f"{config.experiment.name} is {kind}, not a {cls.__name__} "
                           "(start it with experiment.runs.start_run)")

    @staticmethod
    def _populations(config: Config, ids: Sequence[int]) -> list:
        """Each replicate's population as it starts."""
        return [new_replicate(config, b) for b in ids]

    @staticmethod
    def _world(config: Config, arena: Arena, ids: Sequence[int]) -> BatchWorld:
        """The batch world the replicates' working seasons run in."""
        return new_world(config, arena, ids)

    @classmethod
    def _rebuild(cls, store: Store) -> tuple:
        """Everything a resumed run needs, from its records alone (read, never written)."""
        meta = store.meta()
        if meta.get("processes") is True:
            raise RunError(f"{store.path.parent} is a run of robot processes (--processes): "
                           "its robots keep their state to themselves, so it has no "
                           "checkpoint and cannot be resumed; run it again with --force")
        try:
            config = parse_config(meta["config"], str(store.path))
        except ConfigError as error:
            raise RunError(f"{error} (the stored config)") from None
        cls._check_kind(config)
        arena = build_arena(meta["arena"], str(store.path), config.population.robots)
        try:
            ids = replicate_ids(config, meta.get("replicates"))
        except ValueError as error:
            raise RunError(f"{store.path}: {error}") from None
        world = cls._world(config, arena, ids)
        replicates = cls._populations(config, ids)
        saved = store.checkpoint()
        generation = 0
        if saved is not None:
            generation, blob = saved
            try:
                world_state, states = unpack_checkpoint(blob)
                if len(states) != len(replicates):
                    raise CheckpointError(f"the checkpoint has {len(states)} replicates, "
                                          f"the config {len(replicates)}")
                world.restore(world_state)
                for rep, state in zip(replicates, states, strict=True):
                    rep.restore(state)
            except CheckpointError as error:
                raise RunError(f"{store.path}: {error}") from None
            except (KeyError, TypeError, ValueError) as error:
                raise RunError(f"{store.path}: the checkpoint is damaged ({error})") from None
        return config, arena, world, ids, replicates, generation, meta["arena"]

    @property
    def out(self) -> Path:
        return self.store.path.parent

    @property
    def finished(self) -> bool:
        return self.generation >= self.config.experiment.generations

    def run(self, progress: Progress | None = None) -> None:
        """Run every remaining generation, recording and checkpointing each; when it
        returns, every generation is in the store."""
        while not self.finished:
            summary = self.step()
            if progress:
                progress(summary)
        self.flush()

    def flush(self) -> None:
        """Wait until every finished generation is in the store. A generation's records
        and checkpoint are written by a recorder thread while the next working season
        runs; a write that failed raises here, and `generation` then counts only the
        generations recorded (a run is resumed from its last checkpoint anyway)."""
        pending = self._pending
        if pending is None:
            return
        error = pending.exception()
        self._pending = None
        if error is not None:
            self.generation -= 1
            raise error

    def step(self) -> GenerationSummary:
        """One generation: working season, mating seasons, then its records and checkpoint,
        all written in one transaction (by the recorder thread, see `flush`)."""
        g = self.generation
        clock = time.perf_counter()
        self._configure_robots(g)
        clock = self._lap("tables", clock)
        season = self._working_season()
        clock = self._lap("world", clock)
        robots, seasons, frames, lengths = [], [], [], []
        for k, (b, rep) in enumerate(zip(self.ids, self.replicates, strict=True)):
            evaluated = [r.chromosome.copy() for r in rep.robots]
            length, fitness = self._mating_season(g, k, rep, season)
            lengths.append(length)
            clock = self._lap("mating", clock)
            seasons.append(self._season_record(g, k, b, rep, length, season))
            frames += self._frame_records(g, b, rep)
            rep.medium.settle()
            robots += self._robot_records(g, k, b, rep, season, fitness, evaluated)
            clock = self._lap("records", clock)
        world_state, states = self.world.state(), [rep.state() for rep in self.replicates]
        self.flush()
        self._pending = self._recorder.submit(self._record, g, robots, seasons, frames,
                                              season.trajectory, world_state, states)
        self._lap("records", clock)
        self.generation = g + 1
        return self._summary(g, season, lengths)

    def _record(self, g: int, robots: list[RobotRecord], seasons: list[SeasonRecord],
                frames: list[FrameRecord], trajectory: Trajectory | None,
                world_state: dict, states: list[dict]) -> None:
        """Write generation g (on the recorder thread, from snapshots of its state)."""
        self.store.write_generation(g, robots, seasons, frames,
                                    self._trajectories(g, trajectory),
                                    pack_checkpoint(world_state, states))

    def _lap(self, phase: str, since: float) -> float:
        now = time.perf_counter()
        self.timings[phase] += now - since
        return now

    def _configure_robots(self, g: int) -> None:
        """Kill the robots that die now and configure every robot from its chromosome."""
        for fault in self.config.faults.dead:
            if fault.generation == g:
                for rep in self.replicates:
                    rep.medium.kill(fault.robot)
        bits, enabled, levels = [], [], []
        for rep in self.replicates:
            bits.append([network_genes(r.chromosome, self.layout) for r in rep.robots])
            enabled.append([r.sensor_module.enabled for r in rep.robots])
            levels.append([r.motor_drive.levels if rep.medium.alive(r.robot_id) else (0, 0, 0)
                           for r in rep.robots])
        networks = Networks(self.spec, np.stack([rep.connectivity for rep in self.replicates]),
                            np.array(bits, dtype=np.uint8))
        self.world.configure(enabled=np.array(enabled), levels=np.array(levels),
                             networks=networks,
                             walkers=self.config.population.controller == "random-walk")

    def _working_season(self) -> SeasonResult:
        """The working season in every arena, recorded where the config asks."""
        record = self.config.record
        watched = tuple(k for k, b in enumerate(self.ids) if b in record.trajectory_replicates)
        recording = Recording(record.trajectory_every, watched) if watched else None
        return self.world.working_season(self.config.season.seconds, recording)

    def _mating_season(self, g: int, k: int, rep: Replicate,
                       season: SeasonResult) -> tuple[float, dict[int, int]]:
        """The mating season of the replicate in arena k, on its radio: (length in s,
        fitness by robot id)."""
        rep.medium.advance(self.config.season.seconds)
        rep.medium.place({r.robot_id: self.world.pose[k, r.robot_id - 1, :2] for r in rep.robots})
        fitness = {r.robot_id: int(season.fitness[k, r.robot_id - 1]) for r in rep.robots}
        return run_mating_season([r.evolution for r in rep.robots], rep.medium, g,
                                 fitness), fitness

    def _season_record(self, g: int, k: int, b: int, rep: Replicate, length: float,
                       season: SeasonResult) -> SeasonRecord:
        """Replicate b's seasons: the mating season's radio counts, and the working
        season's joint coverage by its live robots."""
        stats = rep.medium.stats
        live = [rep.medium.alive(r.robot_id) for r in rep.robots]
        joint = joint_coverage(season.exploration.visited[k], self.world.reachable, live)
        return SeasonRecord(b, g, length, stats.sent, stats.collided, stats.lost,
                            stats.damaged, joint)

    @staticmethod
    def _frame_records(g: int, b: int, rep: Replicate) -> list[FrameRecord]:
        """Every frame the monitor heard in this mating season, in order."""
        rows = []
        for idx, heard in enumerate(rep.listener.drain()):
            frame = heard.frame
            rows.append(FrameRecord(b, g, idx, heard.time,
                                    -1 if frame is None else frame.source,
                                    "?" if frame is None else frame.kind.name,
                                    heard.damaged, heard.data))
        return rows

    def _robot_records(self, g: int, k: int, b: int, rep: Replicate, season: SeasonResult,
                       fitness: dict[int, int],
                       evaluated: list[np.ndarray]) -> list[RobotRecord]:
        """Each robot's row (what it did, what it became), then its reconfiguration."""
        rows = []
        for robot, chromosome in zip(rep.robots, evaluated, strict=True):
            control = robot.evolution
            alive = rep.medium.alive(robot.robot_id)
            outcome = control.outcomes[-1] if alive and control.outcomes else None
            i = robot.robot_id - 1
            rows.append(RobotRecord(
                b, g, robot.robot_id, fitness[robot.robot_id],
                outcome.score if outcome else float(control.score),
                outcome.role if outcome else DEAD,
                outcome.partner if outcome else None,
                pack_bits(chromosome), pack_bits(control.marked),
                int(season.collisions[k, i]), float(season.distance[k, i]),
                tuple(int(n) for n in season.command_steps[k, i]),
                float(season.exploration.coverage[k, i]),
                float(season.exploration.loop_share[k, i])))
            control.outcomes.clear()
            robot.reconfigure()
        return rows

    def _trajectories(self, g: int, t: Trajectory | None) -> list[TrajectoryRecord]:
        if t is None:
            return []
        return [TrajectoryRecord(self.ids[k], g, t.every, arrays_to_bytes(
            pose=t.pose[n], command=t.command[n], touching=t.touching[n], code=t.code[n],
            **t.visited[n].arrays())) for n, k in enumerate(t.arenas)]

    def _summary(self, g: int, season: SeasonResult, lengths: list[float]) -> GenerationSummary:
        alive = np.array([[rep.medium.alive(r.robot_id) for r in rep.robots]
                          for rep in self.replicates])
        fitness = np.where(alive, season.fitness, np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            average = float(np.nanmean(np.nanmean(fitness, axis=1)))
            best = float(np.nanmean(np.nanmax(fitness, axis=1)))
        return GenerationSummary(g, average, best, float(np.mean(lengths)))

    def close(self, outcome: str = "finished") -> None:
        """Finish the pending write, close the store, note how this session ended in
        `run.json`, unlock. A write that failed raises after all of that is done."""
        try:
            try:
                self.flush()
            finally:
                self._recorder.shutdown(wait=True)
                self.store.close()
                runfolder.end_session(self.out, self._provenance, outcome, self.generation)
        finally:
            self._lock.release()
