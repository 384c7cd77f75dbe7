"""The experiment runner: working seasons on the batch world (replicates are arenas of
one batch), mating seasons through each replicate's robots and radio, the monitor
recording every frame, and a checkpoint after every generation.

Seeds (one experiment seed, a tree by path): replicate b is child b of the experiment
seed, so replicate b of a 10-replicate run is the same as a 1-replicate run with the
same seed. Below it: 0 connectivity, 1 initial chromosomes, 2 the arena (placement and
sensor noise), 3 the radio, (4, i) robot i, 5 the population's shared selection seed.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from embevo import __version__
from embevo.experiment.config import Config, parse_config
from embevo.experiment.handdesigned import hand_designed_network
from embevo.experiment.mating import run_mating_season
from embevo.fitness import rules_named
from embevo.genome import ChromosomeLayout, network_genes
from embevo.monitor.listener import Listener
from embevo.monitor.store import (
    STORE_NAME,
    FrameRecord,
    RobotRecord,
    SeasonRecord,
    Store,
    arrays_to_bytes,
    pack_bits,
)
from embevo.radio.medium import MediumConfig, SimMedium
from embevo.ramnet import NetworkSpec, compile_tables, connectivity_matrix
from embevo.robot.evolution import MatingRules
from embevo.robot.robot import Robot
from embevo.seeding import child, generator
from embevo.selection import make_strategy
from embevo.world import BatchWorld, SensorModel
from embevo.world.arena import Arena, build_arena, load_arena
from embevo.world.recording import Recording


class RunError(RuntimeError):
    """A run that cannot start or resume (existing output, missing or bad records)."""


@dataclass
class Replicate:
    """One population: its robots, its radio and the monitor listening to it."""

    connectivity: np.ndarray
    robots: list[Robot]
    medium: SimMedium
    listener: Listener


@dataclass(frozen=True)
class GenerationSummary:
    """What a progress display shows after each generation (replicate means)."""

    generation: int
    average: float
    best: float
    mating_seconds: float


Progress = Callable[[GenerationSummary], None]


def network_spec(config: Config) -> NetworkSpec:
    n = config.network
    return NetworkSpec(groups=n.groups, neurons=n.neurons, inputs=n.inputs)


def mating_rules(config: Config, replicate_seed: np.random.SeedSequence,
                 layout: ChromosomeLayout) -> MatingRules:
    e = config.evolution
    params = {"inheritance": {"window": e.window}, "tournament": {"size": e.tournament_size}}
    return MatingRules(
        robots=config.population.robots,
        strategy=make_strategy(e.selection, **params.get(e.selection, {})),
        mutation_rate=e.mutation_rate,
        evolvable=layout.evolvable_mask(e.regions),
        back_mutation=e.back_mutation,
        shared_seed=int(child(replicate_seed, 5).generate_state(1)[0]),
        bit_rate=config.radio.bit_rate,
    )


def initial_chromosomes(config: Config, layout: ChromosomeLayout, spec: NetworkSpec,
                        connectivity: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    regions = config.evolution.regions
    chromosomes = [layout.random_chromosome(regions, rng)
                   for _ in range(config.population.robots)]
    if config.population.init == "hand-designed":
        network = hand_designed_network(spec, connectivity)
        for bits in chromosomes:
            bits[layout.region("network")] = network
    return chromosomes


def new_replicate(config: Config, b: int) -> Replicate:
    """Replicate b as it starts: connectivity, robots, radio, monitor."""
    seed = child(config.experiment.seed, b)
    spec = network_spec(config)
    layout = ChromosomeLayout(spec.total_bits)
    connectivity = connectivity_matrix(spec, generator(seed, 0))
    rules = mating_rules(config, seed, layout)
    r = config.radio
    medium = SimMedium(MediumConfig(bit_rate=r.bit_rate, loss=r.loss, corruption=r.corruption,
                                    duplication=r.duplication), generator(seed, 3))
    listener = Listener()
    medium.listen(listener)
    robots = []
    chromosomes = initial_chromosomes(config, layout, spec, connectivity, generator(seed, 1))
    for i, chromosome in enumerate(chromosomes, start=1):
        robot = Robot(i, spec, connectivity, rules, chromosome, medium.port(i),
                      generator(seed, 4, i), speeds_evolved="speeds" in config.evolution.regions)
        medium.attach(robot.evolution)
        robots.append(robot)
    return Replicate(connectivity, robots, medium, listener)


def new_world(config: Config, arena: Arena) -> BatchWorld:
    w = config.world
    sensors = SensorModel(range_setting=w.range, noise_sd=w.noise_sd, false_rate=w.false_rate)
    seeds = [child(child(config.experiment.seed, b), 2)
             for b in range(config.experiment.replicates)]
    return BatchWorld(arena, rules_named(config.fitness.rules), arenas=len(seeds),
                      robots=config.population.robots, seed=seeds, sensors=sensors,
                      step_seconds=config.season.step)


class Run:
    """A run of one experiment config into one output folder."""

    def __init__(self, config: Config, arena: Arena, store: Store, world: BatchWorld,
                 replicates: list[Replicate], generation: int) -> None:
        self.config, self.arena, self.store = config, arena, store
        self.world, self.replicates, self.generation = world, replicates, generation
        self.spec = network_spec(config)
        self.layout = ChromosomeLayout(self.spec.total_bits)

    @classmethod
    def start(cls, config: Config, out: Path, force: bool = False) -> Run:
        """A new run writing into `out` (refused if `out` holds a run, unless `force`)."""
        out = Path(out)
        store_path = out / STORE_NAME
        if store_path.exists():
            if not force:
                raise RunError(f"{out} already holds a run; use --force to overwrite it, "
                               f"or `embevo resume {out}` to continue it")
            for suffix in ("", "-wal", "-shm"):
                Path(str(store_path) + suffix).unlink(missing_ok=True)
        arena = load_arena(config.world.arena, config.population.robots)
        out.mkdir(parents=True, exist_ok=True)
        store = Store.create(store_path, {
            "config": config.model_dump(mode="json"),
            "arena": arena.layout.model_dump(mode="json"),
            "embevo": __version__,
        })
        replicates = [new_replicate(config, b) for b in range(config.experiment.replicates)]
        return cls(config, arena, store, new_world(config, arena), replicates, 0)

    @classmethod
    def resume(cls, out: Path) -> Run:
        """The run in `out`, from the generation after its last finished one."""
        store_path = Path(out) / STORE_NAME
        if not store_path.exists():
            raise RunError(f"{out} holds no run ({STORE_NAME} is missing)")
        store = Store(store_path)
        meta = store.meta()
        config = parse_config(meta["config"], str(store_path))
        arena = build_arena(meta["arena"], str(store_path), config.population.robots)
        world = new_world(config, arena)
        saved = store.checkpoint()
        if saved is None:
            replicates = [new_replicate(config, b) for b in range(config.experiment.replicates)]
            return cls(config, arena, store, world, replicates, 0)
        generation, blob = saved
        state = pickle.loads(blob)
        world.restore(state["world"])
        return cls(config, arena, store, world, state["replicates"], generation)

    @property
    def out(self) -> Path:
        return self.store.path.parent

    @property
    def finished(self) -> bool:
        return self.generation >= self.config.experiment.generations

    def run(self, progress: Progress | None = None) -> None:
        """Run every remaining generation, recording and checkpointing each."""
        while not self.finished:
            summary = self.step()
            if progress:
                progress(summary)

    def _configure_world(self) -> None:
        tables, enabled, levels = [], [], []
        for rep in self.replicates:
            bits = np.stack([network_genes(r.chromosome, self.layout) for r in rep.robots])
            tables.append(compile_tables(self.spec, rep.connectivity, bits))
            enabled.append([r.sensor_module.enabled for r in rep.robots])
            levels.append([r.motor_drive.levels if rep.medium.alive(r.robot_id) else (0, 0, 0)
                           for r in rep.robots])
        self.world.configure(np.stack(tables), np.array(enabled), np.array(levels))

    def _kill_the_dead(self, generation: int) -> None:
        for fault in self.config.faults.dead:
            if fault.generation == generation and fault.robot <= self.config.population.robots:
                for rep in self.replicates:
                    rep.medium.kill(fault.robot)

    def step(self) -> GenerationSummary:
        """One generation: working season, mating season, records, checkpoint."""
        g, config = self.generation, self.config
        self._kill_the_dead(g)
        self._configure_world()
        watched = tuple(b for b in config.record.trajectory_replicates
                        if b < len(self.replicates))
        record = Recording(config.record.trajectory_every, watched) if watched else None
        season = self.world.working_season(config.season.seconds, record)
        robot_rows, season_rows, frame_rows, lengths = [], [], [], []
        for b, rep in enumerate(self.replicates):
            chromosomes = [r.chromosome.copy() for r in rep.robots]
            rep.medium.advance(config.season.seconds)
            fitness = {r.robot_id: int(season.fitness[b, r.robot_id - 1]) for r in rep.robots}
            length = run_mating_season([r.evolution for r in rep.robots], rep.medium, g, fitness)
            lengths.append(length)
            stats = rep.medium.stats
            season_rows.append(SeasonRecord(b, g, length, stats.sent, stats.collided,
                                            stats.lost, stats.damaged))
            for idx, heard in enumerate(rep.listener.drain()):
                frame = heard.frame
                frame_rows.append(FrameRecord(
                    b, g, idx, heard.time, -1 if frame is None else frame.source,
                    "?" if frame is None else frame.kind.name, heard.damaged, heard.data))
            rep.medium.settle()
            for robot, evaluated in zip(rep.robots, chromosomes, strict=True):
                control = robot.evolution
                alive = rep.medium.alive(robot.robot_id)
                outcome = control.outcomes[-1] if alive and control.outcomes else None
                robot_rows.append(RobotRecord(
                    b, g, robot.robot_id, fitness[robot.robot_id],
                    outcome.score if outcome else float(control.score),
                    outcome.role if outcome else "dead",
                    outcome.partner if outcome else None,
                    pack_bits(evaluated), pack_bits(control.marked),
                    int(season.collisions[b, robot.robot_id - 1]),
                    float(season.distance[b, robot.robot_id - 1])))
                control.outcomes.clear()
                robot.reconfigure()
        trajectories = []
        if season.trajectory is not None:
            t = season.trajectory
            for k, b in enumerate(t.arenas):
                trajectories.append((b, g, t.every, arrays_to_bytes(
                    pose=t.pose[k], command=t.command[k], touching=t.touching[k])))
        self.generation = g + 1
        state = {"world": self.world.state(), "replicates": self.replicates}
        self.store.write_generation(g, robot_rows, season_rows, frame_rows, trajectories,
                                    pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
        return GenerationSummary(g, float(season.fitness.mean()),
                                 float(season.fitness.max(axis=1).mean()),
                                 float(np.mean(lengths)))

    def close(self) -> None:
        self.store.close()
