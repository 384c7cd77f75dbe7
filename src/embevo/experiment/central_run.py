"""A central baseline run (a config with `[central]`): the same world, controller, fitness
rules and records as the embedded GA, with evolution done the way a host computer would.

Each generation, replicate b's population of P individuals plays in P / robots arenas
of the batch world, slots 1..robots in the first, and so on; the GA's shuffle after every
generation draws each team at random from the population. Team 0 plays in the
replicate's own arena stream, so a baseline of one team meets the embedded run's arenas.
Then `central_ga.next_generation` makes the next population. The robots table holds a
row per individual (robot = slot); its role and partner say how the slot's next
chromosome was made (survive, mate, copy; partner: the parent's slot). The seasons table
holds, as mating seconds, the time the host's radio needs to send every robot of every
team its chromosome (one mating call's airtime each), and the teams' mean joint coverage.
A replicate's working season is recorded (trajectories) for its first team.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np

from embevo.experiment.builders import (
    channel,
    initial_chromosomes,
    network_spec,
    new_world,
    replicate_connectivity,
)
from embevo.experiment.central_ga import Breeding, next_generation
from embevo.experiment.checkpoint import CheckpointError
from embevo.experiment.config import Config
from embevo.experiment.runner import GenerationSummary, Run
from embevo.genome import ChromosomeLayout, decode, network_genes
from embevo.monitor.records import RobotRecord, SeasonRecord, pack_bits
from embevo.radio.frames import FrameType, frame_size
from embevo.ramnet import Networks
from embevo.seeding import Stream, child, generator, replicate_seed
from embevo.world import BatchWorld
from embevo.world.arena import Arena
from embevo.world.batch import SeasonResult
from embevo.world.exploration import joint_coverage
from embevo.world.recording import Recording, Trajectory


class CentralPopulation:
    """One replicate of a central baseline: its connectivity (shared by every individual,
    as a team's robots share it) and its individuals' chromosomes and back-mutation
    masks (None where none are kept)."""

    def __init__(self, connectivity: np.ndarray, chromosomes: np.ndarray,
                 marks: np.ndarray | None) -> None:
        self.connectivity, self.chromosomes, self.marks = connectivity, chromosomes, marks

    def state(self) -> dict:
        """The checkpoint's shape of a replicate: each individual as a robot."""
        marks = [None] * len(self.chromosomes) if self.marks is None else list(self.marks)
        return {"medium": {}, "robots": [{"chromosome": c, "marked": m}
                                         for c, m in zip(self.chromosomes, marks, strict=True)]}

    def restore(self, state: dict) -> None:
        robots = state["robots"]
        if len(robots) != len(self.chromosomes):
            raise CheckpointError(f"the checkpoint has {len(robots)} individuals, the config "
                                  f"{len(self.chromosomes)}")
        chromosomes = np.stack([np.asarray(r["chromosome"], dtype=np.uint8) for r in robots])
        if chromosomes.shape != self.chromosomes.shape:
            raise CheckpointError(f"the checkpoint's chromosomes are {chromosomes.shape[1]} "
                                  f"bits, the config's {self.chromosomes.shape[1]}")
        self.chromosomes = chromosomes
        if self.marks is not None:
            self.marks = np.stack([np.asarray(r["marked"], dtype=bool) for r in robots])


def new_population(config: Config, b: int) -> CentralPopulation:
    """Replicate b's individuals as they start: drawn as the embedded run draws its team
    (the first `population.robots` are the embedded replicate's robots)."""
    spec = network_spec(config)
    layout = ChromosomeLayout(spec.total_bits)
    connectivity = replicate_connectivity(config, b)
    seed = replicate_seed(config.experiment.seed, b)
    chromosomes = np.stack(initial_chromosomes(config, layout, spec, connectivity,
                                               generator(seed, Stream.CHROMOSOMES),
                                               config.individuals))
    kept = config.evolution.back_mutation and config.central.operators == "chapter"
    marks = np.zeros(chromosomes.shape, dtype=bool) if kept else None
    return CentralPopulation(connectivity, chromosomes, marks)


def team_seeds(config: Config, ids: Sequence[int]) -> list[np.random.SeedSequence]:
    """The arena seed of every team of every replicate, replicate after replicate."""
    teams = config.central.teams(config.population.robots)
    seeds = []
    for b in ids:
        seed = replicate_seed(config.experiment.seed, b)
        seeds += [child(seed, Stream.ARENA) if t == 0 else child(seed, Stream.TEAM_ARENA, t)
                  for t in range(teams)]
    return seeds


def breeding(config: Config) -> Breeding:
    """The GA's settings for this config."""
    central, e = config.central, config.evolution
    layout = ChromosomeLayout(network_spec(config).total_bits)
    evolvable = layout.evolvable_mask(e.regions)
    flip = central.flip_rate if central.flip_rate is not None else 1.0 / int(evolvable.sum())
    return Breeding(central.operators, central.tournament_size, central.elite,
                    central.crossover_rate, flip, evolvable, e.mutation_rate,
                    e.back_mutation_reading == "keep-rate")


class CentralRun(Run):
    """A central baseline's run: `Run`'s folder, store, checkpoint, resume and records,
    with the generation of the module docstring."""

    central = True

    @staticmethod
    def _populations(config: Config, ids: Sequence[int]) -> list:
        return [new_population(config, b) for b in ids]

    @staticmethod
    def _world(config: Config, arena: Arena, ids: Sequence[int]) -> BatchWorld:
        return new_world(config, arena, ids, team_seeds(config, ids))

    @property
    def teams(self) -> int:
        return self.config.central.teams(self.config.population.robots)

    def step(self) -> GenerationSummary:
        """One generation: every team's working season, then each replicate's GA step;
        its records and checkpoint written as `Run.step` writes them."""
        g = self.generation
        clock = time.perf_counter()
        self._configure_robots(g)
        clock = self._lap("tables", clock)
        season = self._working_season()
        clock = self._lap("world", clock)
        ga, upload = breeding(self.config), self._upload_seconds()
        robots, seasons = [], []
        for k, (b, population) in enumerate(zip(self.ids, self.replicates, strict=True)):
            arenas = range(k * self.teams, (k + 1) * self.teams)
            fitness = season.fitness[arenas.start:arenas.stop].reshape(-1)
            made = next_generation(population.chromosomes, population.marks, fitness, ga,
                                   child(replicate_seed(self.config.experiment.seed, b),
                                         Stream.CENTRAL, g))
            clock = self._lap("mating", clock)
            joint = [joint_coverage(season.exploration.visited[a], self.world.reachable)
                     for a in arenas]
            seasons.append(SeasonRecord(b, g, upload, self.config.individuals, 0, 0, 0,
                                        float(np.mean(joint))))
            robots += self._individual_records(g, k, b, season, population, made)
            population.chromosomes, population.marks = made.chromosomes, made.marks
            clock = self._lap("records", clock)
        world_state, states = self.world.state(), [p.state() for p in self.replicates]
        self.flush()
        self._pending = self._recorder.submit(self._record, g, robots, seasons, [],
                                              season.trajectory, world_state, states)
        self._lap("records", clock)
        self.generation = g + 1
        return self._summary(g, season, [upload])

    def _upload_seconds(self) -> float:
        """The host's radio time to give every robot its chromosome for one generation."""
        bits = ChromosomeLayout(self.spec.total_bits).length
        return self.config.individuals * channel(self.config).airtime(
            frame_size(FrameType.MATING_CALL, bits))

    def _individual_records(self, g: int, k: int, b: int, season: SeasonResult,
                            population: CentralPopulation, made) -> list[RobotRecord]:
        """Each individual's row: its season, and how its slot's next chromosome was made."""
        rows = []
        robots_per_team = self.config.population.robots
        for slot, chromosome in enumerate(population.chromosomes):
            a, i = k * self.teams + slot // robots_per_team, slot % robots_per_team
            fitness = int(season.fitness[a, i])
            rows.append(RobotRecord(
                b, g, slot + 1, fitness, float(fitness), made.roles[slot],
                made.parents[slot] + 1, pack_bits(chromosome),
                pack_bits(None if made.marks is None else made.marks[slot]),
                int(season.collisions[a, i]), float(season.distance[a, i]),
                tuple(int(n) for n in season.command_steps[a, i]),
                float(season.exploration.coverage[a, i]),
                float(season.exploration.loop_share[a, i])))
        return rows

    def _configure_robots(self, g: int) -> None:
        """Configure every team's robots from its individuals' chromosomes."""
        robots_per_team, speeds = self.config.population.robots, "speeds" in \
            self.config.evolution.regions
        bits, enabled, levels, connectivity = [], [], [], []
        for population in self.replicates:
            for team in population.chromosomes.reshape(self.teams, robots_per_team, -1):
                phenotypes = [decode(c, speeds) for c in team]
                bits.append(network_genes(team, self.layout))
                enabled.append([p.enabled for p in phenotypes])
                levels.append([p.levels for p in phenotypes])
                connectivity.append(population.connectivity)
        networks = Networks(self.spec, np.stack(connectivity), np.array(bits, dtype=np.uint8))
        self.world.configure(enabled=np.array(enabled), levels=np.array(levels),
                             networks=networks, walkers=False)

    def _working_season(self) -> SeasonResult:
        """Every team's working season; each recorded replicate's first team recorded."""
        record = self.config.record
        watched = tuple(k * self.teams for k, b in enumerate(self.ids)
                        if b in record.trajectory_replicates)
        recording = Recording(record.trajectory_every, watched) if watched else None
        return self.world.working_season(self.config.season.seconds, recording)

    def _trajectories(self, g: int, t: Trajectory | None) -> list:
        if t is None:
            return []
        return super()._trajectories(g, dataclasses.replace(
            t, arenas=tuple(a // self.teams for a in t.arenas)))

    def _summary(self, g: int, season: SeasonResult, lengths: list[float]) -> GenerationSummary:
        fitness = season.fitness.reshape(len(self.ids), -1)
        return GenerationSummary(g, float(fitness.mean(axis=1).mean()),
                                 float(fitness.max(axis=1).mean()), float(lengths[0]))
