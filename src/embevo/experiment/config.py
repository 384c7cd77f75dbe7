"""Validated experiment configuration, loaded from TOML.

Every section and key is checked: an unknown key, a wrong type (types are strict: `true`
is not a number), a value out of range, infinity or NaN, or a combination the program
cannot run (a chromosome larger than a mating call can carry, a season too long to hold
in memory) is a `ConfigError` whose message names the field's path and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from embevo.experiment.central_config import CentralSection, central_problems
from embevo.experiment.config_errors import describe_error
from embevo.experiment.handdesigned import HAND_DESIGNED_GROUPS
from embevo.experiment.one_world import one_world_problem
from embevo.experiment.references import CONSTANT_INITS
from embevo.fitness import COMMAND_NAMES, FITNESS_PRESETS, FitnessRules, resolve_rules
from embevo.genome import REGIONS, ChromosomeLayout
from embevo.monitor.navigation import DEFAULT_THRESHOLDS as NAVIGATES
from embevo.radio.frames import MAX_CHROMOSOME_BITS, MAX_ROBOT_ID
from embevo.ramnet import NetworkSpec
from embevo.selection import STRATEGIES
from embevo.tomlfiles import read_named_toml, shipped_files
from embevo.world.body import RANGE_SETTINGS
from embevo.world.exploration import observer_bytes

MAX_SEASON_STEPS = 1_000_000
"""Most control periods in one working season (10,000 s at the chapter's 10 ms)."""
MAX_TRAJECTORY_BYTES = 1 << 30
"""Most memory the recorded trajectories of one working season may take."""
MAX_OBSERVER_BYTES = 1 << 30
"""Most memory the observer's trails and loop windows may take in one batch."""
TRAJECTORY_SAMPLE_BYTES = 3 * 4 + 1 + 4 + 1
"""Bytes per recorded robot and sample: pose (3 float32), command, code, touching."""


class ConfigError(ValueError):
    """A config that cannot be used; the message is one line naming the field."""


def one_of(names: Iterable[str], what: str) -> AfterValidator:
    """A validator admitting only the names of a registry."""
    allowed = tuple(names)

    def check(value: str) -> str:
        if value not in allowed:
            raise ValueError(f"unknown {what} {value!r}; allowed: {', '.join(allowed)}")
        return value

    return AfterValidator(check)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class ExperimentSection(_Section):
    name: Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9._-]+$")] = (
        "experiment")
    description: str = ""
    seed: Annotated[int, Field(ge=0)] = 1
    generations: Annotated[int, Field(ge=1, le=100_000)] = 120
    replicates: Annotated[int, Field(ge=1, le=1024)] = 1


class PopulationSection(_Section):
    """The team, how its chromosomes start (at random, the hand-designed controller, or a
    network that always gives one command: a reference) and what drives the robots (their
    networks, or the sensor-blind random walk, a reference that ignores the network)."""

    robots: Annotated[int, Field(ge=2, le=MAX_ROBOT_ID)] = 6
    init: Literal["random", "hand-designed", *CONSTANT_INITS] = "random"
    controller: Literal["network", "random-walk"] = "network"


class NetworkSection(_Section):
    groups: Annotated[int, Field(ge=2, le=7)] = 7
    neurons: Annotated[int, Field(ge=1, le=255)] = 7
    inputs: Annotated[int, Field(ge=1, le=16)] = 2


class EvolutionSection(_Section):
    regions: list[Literal["sensors", "speeds", "network"]] = ["network"]
    selection: Annotated[str, one_of(STRATEGIES, "selection")] = "elitist"
    window: Annotated[int, Field(ge=1)] = 3
    tournament_size: Annotated[int, Field(ge=1)] = 2
    mutation_rate: Annotated[float, Field(ge=0.0, le=1.0)] = 0.03
    back_mutation: bool = False
    back_mutation_reading: Literal["literal", "keep-rate"] = "literal"

    @field_validator("regions")
    @classmethod
    def _some_region(cls, value: list[str]) -> list[str]:
        if not value:
            raise ValueError(f"at least one region must evolve; allowed: {', '.join(REGIONS)}")
        return value


class SeasonSection(_Section):
    seconds: Annotated[float, Field(gt=0, le=10_000)] = 60.0
    step: Annotated[float, Field(gt=0, le=0.1)] = 0.01

    @model_validator(mode="after")
    def _whole_steps(self) -> SeasonSection:
        per_second = 1.0 / self.step
        if abs(per_second - round(per_second)) > 1e-6 * per_second:
            raise ValueError(f"step {self.step} s is not a whole number of steps a second "
                             "(for example 0.01, 0.005, 0.02)")
        steps = self.seconds / self.step
        if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
            raise ValueError(f"seconds {self.seconds} is not a whole number of {self.step} s "
                             "steps")
        if round(steps) > MAX_SEASON_STEPS:
            raise ValueError(f"{round(steps)} steps a season; at most {MAX_SEASON_STEPS} "
                             "(seconds / step)")
        return self


CommandName = Annotated[str, one_of(COMMAND_NAMES, "command")]


FITNESS_POINTS = 1_000_000
"""The largest magnitude of one fitness rule's points: a season's fitness must fit the
mating call's signed 32-bit field whatever the rules (`runnable_problems` checks the whole
season)."""
FitnessPoints = Annotated[int, Field(ge=-FITNESS_POINTS, le=FITNESS_POINTS, strict=True)]
MATING_CALL_FITNESS = 2**31 - 1
"""The largest fitness a mating call carries (a signed 32-bit field)."""


class FitnessSection(_Section):
    """A named rule set, and any of its fields changed (unset fields keep the base's)."""

    rules: Annotated[str, one_of(FITNESS_PRESETS, "rules")] = "chapter-exp1"
    initial: FitnessPoints | None = None
    clear_second_reward: FitnessPoints | None = None
    moving_second_reward: FitnessPoints | None = None
    collision_penalty: FitnessPoints | None = None
    punished_commands: list[CommandName] | None = None
    streak_commands: list[CommandName] | None = None
    streak_seconds: Annotated[float, Field(ge=0, le=10_000)] | None = None
    streak_penalty: FitnessPoints | None = None
    clear_needs_moving: bool | None = None
    streak_mode: Literal["block", "per-second"] | None = None
    streak_break_seconds: Annotated[float, Field(ge=0, le=10_000)] | None = None
    turn_commands: list[CommandName] | None = None
    turn_seconds: Annotated[float, Field(ge=0, le=10_000)] | None = None
    turn_penalty: FitnessPoints | None = None
    cruise_reward: FitnessPoints | None = None

    def resolved(self) -> FitnessRules:
        """The rule set this section names."""
        return resolve_rules(**self.model_dump())


class WorldSection(_Section):
    arena: str = "complex"
    range: Annotated[str, one_of(RANGE_SETTINGS, "range")] = "medium"
    noise_sd: Annotated[float, Field(ge=0.0, le=0.1)] = 0.005
    false_rate: Annotated[float, Field(ge=0.0, le=1.0)] = 0.001


class RadioSection(_Section):
    """The simulated air; `range` unset: every robot hears every robot (the chapter)."""

    bit_rate: Annotated[float, Field(ge=1, le=10_000_000)] = 1200.0
    loss: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    corruption: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    duplication: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    range: Annotated[float, Field(gt=0.0, le=100_000)] | None = None
    carrier_sense: bool = False
    backoff: Annotated[float, Field(ge=0.0, le=10.0)] = 0.02


class MatingSection(_Section):
    """How robots find partners: the chapter's global round of calls in id order, or a
    local protocol (`robot.local_mating`): `window` seconds of calls, `hops` of them for
    gossip."""

    protocol: Literal["chapter", "neighbourhood", "gossip"] = "chapter"
    window: Annotated[float, Field(gt=0.0, le=600.0)] = 2.0
    hops: Annotated[int, Field(ge=1, le=64)] = 3


class DeadRobot(_Section):
    robot: Annotated[int, Field(ge=1, le=64)]
    generation: Annotated[int, Field(ge=0)] = 0


class FaultsSection(_Section):
    dead: list[DeadRobot] = []


class RecordSection(_Section):
    trajectory_every: Annotated[int, Field(ge=1, le=MAX_SEASON_STEPS)] = 10
    trajectory_replicates: list[Annotated[int, Field(ge=0)]] = [0]


Share = Annotated[float, Field(ge=0.0, le=1.0)]


class NavigationSection(_Section):
    """The thresholds of the observer's verdict "navigates" (`monitor.navigation`): a
    replicate's population navigates in a generation when, over its live robots, all
    hold. The defaults come from the hand-designed controller (docs/reproduction.md)."""

    joint_coverage: Share = NAVIGATES["joint_coverage"]
    coverage: Share = NAVIGATES["coverage"]
    loop_share: Share = NAVIGATES["loop_share"]
    collisions_per_minute: Annotated[float, Field(ge=0.0, le=10_000)] = NAVIGATES[
        "collisions_per_minute"]
    metres_per_minute: Annotated[float, Field(ge=0.0, le=10_000)] = NAVIGATES[
        "metres_per_minute"]


class Config(_Section):
    """A whole experiment: every section has defaults, so a file names only changes."""

    experiment: ExperimentSection = ExperimentSection()
    population: PopulationSection = PopulationSection()
    network: NetworkSection = NetworkSection()
    evolution: EvolutionSection = EvolutionSection()
    season: SeasonSection = SeasonSection()
    fitness: FitnessSection = FitnessSection()
    world: WorldSection = WorldSection()
    radio: RadioSection = RadioSection()
    mating: MatingSection = MatingSection()
    faults: FaultsSection = FaultsSection()
    record: RecordSection = RecordSection()
    navigation: NavigationSection = NavigationSection()
    central: CentralSection | None = None

    @model_validator(mode="after")
    def _runnable(self) -> Config:
        for problem in runnable_problems(self):
            raise ValueError(problem)
        return self

    @property
    def season_steps(self) -> int:
        return int(round(self.season.seconds / self.season.step))

    @property
    def individuals(self) -> int:
        """Robots evaluated per replicate and generation: the team, or a central
        baseline's whole population."""
        return self.central.population if self.central else self.population.robots


def runnable_problems(config: Config) -> list[str]:
    """What makes a config the schema accepts impossible to run, each naming its fields."""
    problems = []
    n, robots = config.network, config.population.robots
    try:
        NetworkSpec(groups=n.groups, neurons=n.neurons, inputs=n.inputs)
    except ValueError as error:
        problems.append(f"network: {error}")
    bits = ChromosomeLayout(n.groups * n.neurons * 2**n.inputs).length
    if bits > MAX_CHROMOSOME_BITS:
        problems.append(f"network.inputs: a chromosome of {bits} bits (groups x neurons x "
                        f"2^inputs + 26); a mating call carries at most {MAX_CHROMOSOME_BITS}")
    init = config.population.init
    if init == "hand-designed" and n.groups < HAND_DESIGNED_GROUPS:
        problems.append(f"population.init: 'hand-designed' needs network.groups >= "
                        f"{HAND_DESIGNED_GROUPS} (FF..TLS2), got {n.groups}")
    if init in CONSTANT_INITS and CONSTANT_INITS[init] >= n.groups:
        problems.append(f"population.init: {init!r} needs network.groups >= "
                        f"{CONSTANT_INITS[init] + 1}, got {n.groups}")
    for i, dead in enumerate(config.faults.dead):
        if dead.robot > robots:
            problems.append(f"faults.dead.{i}.robot: robot {dead.robot} is not in the team "
                            f"of {robots} (allowed: 1..{robots})")
    problems += central_problems(config)
    replicates, individuals = config.experiment.replicates, config.individuals
    for b in config.record.trajectory_replicates:
        if b >= replicates:
            problems.append(f"record.trajectory_replicates: replicate {b} does not exist "
                            f"(allowed: 0..{replicates - 1})")
    too_many = one_world_problem("population.robots", 1, individuals)
    if too_many:
        problems.append(too_many)
    rules = config.fitness.resolved()
    per_step = sum(abs(v) for v in (rules.clear_second_reward, rules.moving_second_reward,
                                    rules.collision_penalty, rules.streak_penalty,
                                    rules.turn_penalty, rules.cruise_reward))
    extreme = abs(rules.initial) + config.season_steps * per_step
    if extreme > MATING_CALL_FITNESS:
        problems.append(f"fitness: a season of {config.season_steps} steps could score "
                        f"{extreme:,} in magnitude under these rules; a mating call carries "
                        f"at most {MATING_CALL_FITNESS:,} (smaller points or a shorter season)")
    watched = observer_bytes(replicates * individuals, config.season_steps, config.season.step)
    if watched > MAX_OBSERVER_BYTES:
        problems.append(f"season: {config.season_steps} steps of {config.season.step} s make "
                        f"the observer's trails and 5 s loop windows of "
                        f"{replicates * individuals} robots {watched >> 20} MB; at most "
                        f"{MAX_OBSERVER_BYTES >> 20} MB (a longer step, a shorter season or "
                        "fewer replicates)")
    recorded = len(set(config.record.trajectory_replicates))
    samples = math.ceil(config.season_steps / config.record.trajectory_every)
    size = recorded * samples * robots * TRAJECTORY_SAMPLE_BYTES
    if size > MAX_TRAJECTORY_BYTES:
        problems.append(f"record: recording {recorded} replicate(s) every "
                        f"{config.record.trajectory_every} steps needs {size >> 20} MB a season; "
                        f"at most {MAX_TRAJECTORY_BYTES >> 20} MB (raise trajectory_every)")
    return problems


def parse_config(data: dict, source: str = "<config>") -> Config:
    """Validate a parsed TOML table."""
    try:
        return Config.model_validate(data)
    except ValidationError as error:
        raise ConfigError(f"{source}: {describe_error(error.errors()[0], Config)}") from None
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply") from None


def preset_files() -> dict[str, Traversable]:
    """The presets shipped in the package (`embevo/presets/`), by name."""
    return shipped_files("presets")


def _resolve_arena(data: dict, folder: Path) -> dict:
    """`data` with a relative `[world] arena` path made relative to the config's folder."""
    world = data.get("world")
    arena = world.get("arena") if isinstance(world, dict) else None
    if not isinstance(arena, str) or not Path(arena).suffix or Path(arena).is_absolute():
        return data
    return {**data, "world": {**world, "arena": str(folder / arena)}}


MAX_EXTENDS = 16
"""Deepest chain of presets extending presets."""


def merged(base: dict, overlay: dict) -> dict:
    """`overlay` on top of `base`: tables merge key by key, anything else is replaced."""
    out = dict(base)
    for key, value in overlay.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def config_data(name_or_path: str | Path, chain: tuple[str, ...] = ()) -> tuple[dict, str]:
    """The table of a preset or config file with what it `extends` merged under it, and
    where it came from. A relative arena path is taken from the folder of the file that
    names it."""
    data, path = read_named_toml(name_or_path, preset_files(), "experiment", "presets",
                                 ConfigError)
    source = str(path)
    if isinstance(path, Path):
        data = _resolve_arena(data, path.parent)
    if "extends" not in data:
        return data, source
    base = data.pop("extends")
    if not isinstance(base, str):
        raise ConfigError(f"{source}: extends must name a preset or a config file")
    if source in chain or len(chain) >= MAX_EXTENDS:
        loop = " -> ".join((*chain, source))
        raise ConfigError(f"{source}: extends makes a cycle or too deep a chain ({loop})")
    if isinstance(path, Path) and base.endswith(".toml") and not Path(base).is_absolute():
        base = str(path.parent / base)
    try:
        under, _ = config_data(base, (*chain, source))
    except ConfigError as error:
        raise ConfigError(f"{source}: extends {base!r}: {error}") from None
    return merged(under, data), source


def load_config(name_or_path: str | Path) -> Config:
    """The preset called `name_or_path`, or the TOML file at that path, with any preset it
    `extends` underneath."""
    data, source = config_data(name_or_path)
    return parse_config(data, source)
