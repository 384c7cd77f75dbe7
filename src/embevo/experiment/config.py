"""Validated experiment configuration, loaded from TOML.

Every section and key is checked: an unknown key, a wrong type or a value out of range
is a `ConfigError` whose message names the field's path and what is allowed.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
)

from embevo.fitness import FITNESS_PRESETS
from embevo.genome import REGIONS
from embevo.selection import STRATEGIES
from embevo.tomlfiles import read_named_toml, shipped_files
from embevo.world.body import RANGE_SETTINGS

PRESET_DIR = Path(__file__).resolve().parents[3] / "experiments"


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
    model_config = ConfigDict(extra="forbid", frozen=True)


class ExperimentSection(_Section):
    name: str = "experiment"
    description: str = ""
    seed: Annotated[int, Field(ge=0)] = 1
    generations: Annotated[int, Field(ge=1, le=100_000)] = 120
    replicates: Annotated[int, Field(ge=1, le=1024)] = 1


class PopulationSection(_Section):
    robots: Annotated[int, Field(ge=2, le=64)] = 6
    init: Literal["random", "hand-designed"] = "random"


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

    @field_validator("regions")
    @classmethod
    def _some_region(cls, value: list[str]) -> list[str]:
        if not value:
            raise ValueError(f"at least one region must evolve; allowed: {', '.join(REGIONS)}")
        return value


class SeasonSection(_Section):
    seconds: Annotated[float, Field(gt=0, le=3600)] = 60.0
    step: Annotated[float, Field(gt=0, le=0.1)] = 0.01


class FitnessSection(_Section):
    rules: Annotated[str, one_of(FITNESS_PRESETS, "rules")] = "chapter-exp1"


class WorldSection(_Section):
    arena: str = "complex"
    range: Annotated[str, one_of(RANGE_SETTINGS, "range")] = "medium"
    noise_sd: Annotated[float, Field(ge=0.0, le=0.1)] = 0.005
    false_rate: Annotated[float, Field(ge=0.0, le=1.0)] = 0.001


class RadioSection(_Section):
    bit_rate: Annotated[float, Field(gt=0)] = 1200.0
    loss: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    corruption: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    duplication: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0


class DeadRobot(_Section):
    robot: Annotated[int, Field(ge=1)]
    generation: Annotated[int, Field(ge=0)] = 0


class FaultsSection(_Section):
    dead: list[DeadRobot] = []


class RecordSection(_Section):
    trajectory_every: Annotated[int, Field(ge=1)] = 10
    trajectory_replicates: list[Annotated[int, Field(ge=0)]] = [0]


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
    faults: FaultsSection = FaultsSection()
    record: RecordSection = RecordSection()


def _describe(error: dict, model: type[BaseModel]) -> str:
    path = ".".join(str(p) for p in error["loc"])
    if error["type"] == "extra_forbidden":
        owner: type[BaseModel] | None = model
        for part in error["loc"][:-1]:
            field = owner.model_fields.get(str(part)) if owner else None
            owner = field.annotation if field and isinstance(field.annotation, type) else None
        allowed = ", ".join(owner.model_fields) if owner else "see the presets"
        return f"unknown key {path!r}; allowed here: {allowed}"
    message = error["msg"].removeprefix("Value error, ")
    return f"{path}: {message}"


def parse_config(data: dict, source: str = "<config>") -> Config:
    """Validate a parsed TOML table."""
    try:
        return Config.model_validate(data)
    except ValidationError as error:
        raise ConfigError(f"{source}: {_describe(error.errors()[0], Config)}") from None


def preset_files() -> dict[str, Path]:
    """The presets shipped in `experiments/`, by name."""
    return shipped_files(PRESET_DIR)


def load_config(name_or_path: str | Path) -> Config:
    """The preset called `name_or_path`, or the TOML file at that path."""
    data, path = read_named_toml(name_or_path, preset_files(), "experiment", "presets",
                                 ConfigError)
    return parse_config(data, str(path))
