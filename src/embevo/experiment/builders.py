"""What a run is built from, each piece the same wherever it runs: replicate b's
connectivity, robots, radio medium and arena, from the config and the seed tree
(`seeding.Stream`). The runner, the process launcher, the world process and the
benchmarks all build from here, so a robot born for its own process is the runner's
robot, stream for stream.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from embevo import ramnet
from embevo.experiment.checkpoint import CheckpointError
from embevo.experiment.config import Config
from embevo.experiment.handdesigned import hand_designed_network
from embevo.experiment.references import CONSTANT_INITS, constant_network
from embevo.genome import ChromosomeLayout
from embevo.monitor.listener import Listener
from embevo.radio.frames import Channel
from embevo.radio.medium import MediumConfig, SimMedium
from embevo.radio.transport import Transport
from embevo.ramnet import NetworkSpec
from embevo.robot.evolution import MatingRules
from embevo.robot.robot import Robot
from embevo.seeding import Stream, child, generator, replicate_seed
from embevo.selection import make_strategy
from embevo.world import BatchWorld, SensorModel
from embevo.world.arena import Arena, ArenaError
from embevo.world.placement import NoRoomError


@dataclass
class Replicate:
    """One population: its connectivity matrix, its robots, its radio and the monitor
    listening to it."""

    connectivity: np.ndarray
    robots: list[Robot]
    medium: SimMedium
    listener: Listener

    def state(self) -> dict:
        return {"medium": self.medium.state(),
                "robots": [r.evolution.state() for r in self.robots]}

    def restore(self, state: dict) -> None:
        if len(state["robots"]) != len(self.robots):
            raise CheckpointError(f"the checkpoint has {len(state['robots'])} robots, "
                                  f"the config {len(self.robots)}")
        self.medium.restore(state["medium"])
        for robot, saved in zip(self.robots, state["robots"], strict=True):
            robot.evolution.restore(saved)
            robot.reconfigure()


def network_spec(config: Config) -> NetworkSpec:
    n = config.network
    return NetworkSpec(groups=n.groups, neurons=n.neurons, inputs=n.inputs)


def strategy_params(config: Config) -> dict[str, int]:
    """The parameters of the config's selection strategy (`selection.make_strategy`)."""
    e = config.evolution
    return {"inheritance": {"window": e.window},
            "tournament": {"size": e.tournament_size}}.get(e.selection, {})


def mating_rules(config: Config, seed: np.random.SeedSequence,
                 layout: ChromosomeLayout) -> MatingRules:
    """What replicate `seed`'s robots agree on before the experiment starts."""
    e = config.evolution
    return MatingRules(
        robots=config.population.robots,
        strategy=make_strategy(e.selection, **strategy_params(config)),
        mutation_rate=e.mutation_rate,
        evolvable=layout.evolvable_mask(e.regions),
        back_mutation=e.back_mutation,
        back_mutation_keeps_rate=e.back_mutation_reading == "keep-rate",
        shared_seed=int(child(seed, Stream.SELECTION).generate_state(1)[0]),
        channel=channel(config),
        protocol=config.mating.protocol,
        window=config.mating.window,
        hops=config.mating.hops if config.mating.protocol == "gossip" else 1,
    )


def channel(config: Config) -> Channel:
    return Channel(bit_rate=config.radio.bit_rate)


def initial_chromosomes(config: Config, layout: ChromosomeLayout, spec: NetworkSpec,
                        connectivity: np.ndarray, rng: np.random.Generator,
                        count: int | None = None) -> list[np.ndarray]:
    """The chromosomes a population starts with: `count` of them (the team by default),
    drawn one after another from `rng`."""
    regions = config.evolution.regions
    chromosomes = [layout.random_chromosome(regions, rng)
                   for _ in range(count or config.population.robots)]
    init = config.population.init
    if init == "hand-designed" or init in CONSTANT_INITS:
        network = (hand_designed_network(spec, connectivity) if init == "hand-designed"
                   else constant_network(spec, CONSTANT_INITS[init]))
        for bits in chromosomes:
            bits[layout.region("network")] = network
    return chromosomes


def replicate_connectivity(config: Config, b: int) -> np.ndarray:
    """Replicate b's connectivity matrix: fixed for the run, shared by its robots."""
    return ramnet.replicate_connectivity(network_spec(config), config.experiment.seed, b)


def new_medium(config: Config, b: int) -> SimMedium:
    """Replicate b's radio medium, with its own random stream: the same air whether the
    robots run in the runner or as processes in lock-step."""
    r = config.radio
    return SimMedium(MediumConfig(channel=channel(config), loss=r.loss,
                                  corruption=r.corruption, duplication=r.duplication,
                                  range=r.range, carrier_sense=r.carrier_sense,
                                  backoff=r.backoff),
                     generator(replicate_seed(config.experiment.seed, b), Stream.RADIO))


def new_replicate(config: Config, b: int) -> Replicate:
    """Replicate b as it starts: connectivity, robots, radio, monitor."""
    medium = new_medium(config, b)
    listener = Listener()
    medium.listen(listener)
    robots = new_robots(config, b, [medium.port(i)
                                    for i in range(1, config.population.robots + 1)])
    for robot in robots:
        medium.attach(robot.evolution)
    return Replicate(replicate_connectivity(config, b), robots, medium, listener)


def new_robots(config: Config, b: int, transports: Sequence[Transport | None]) -> list[Robot]:
    """Replicate b's robots as they start, robot i on the radio `transports[i - 1]`: the
    same robots whether they run in the runner or each as a process of its own."""
    seed = replicate_seed(config.experiment.seed, b)
    spec = network_spec(config)
    layout = ChromosomeLayout(spec.total_bits)
    connectivity = replicate_connectivity(config, b)
    chromosomes = initial_chromosomes(config, layout, spec, connectivity,
                                      generator(seed, Stream.CHROMOSOMES))
    return [Robot(i, spec, connectivity, mating_rules(config, seed, layout), chromosome,
                  transport, generator(seed, Stream.ROBOT, i),
                  speeds_evolved="speeds" in config.evolution.regions)
            for i, (chromosome, transport) in enumerate(
                zip(chromosomes, transports, strict=True), start=1)]


def new_world(config: Config, arena: Arena, ids: Sequence[int],
              seeds: Sequence[np.random.SeedSequence] | None = None) -> BatchWorld:
    """The batch world of replicates `ids`: arena k of the batch is replicate ids[k], or
    one arena per seed of `seeds` when given."""
    if seeds is None:
        seeds = [child(replicate_seed(config.experiment.seed, b), Stream.ARENA) for b in ids]
    w = config.world
    sensors = SensorModel(range_setting=w.range, noise_sd=w.noise_sd, false_rate=w.false_rate)
    try:
        return BatchWorld(arena, config.fitness.resolved(), arenas=len(seeds),
                          robots=config.population.robots, seed=seeds, sensors=sensors,
                          step_seconds=config.season.step)
    except NoRoomError as error:
        raise ArenaError(f"{arena.source}: no room to place {config.population.robots} "
                         f"robots for this seed ({error})") from None
