"""A study: what a sweep runs, from a reviewable TOML file or the command line, and the
grid points it makes.

A study is presets x the product of grid values (config field paths, such as
`evolution.mutation_rate = [0.01, 0.03]`) x named variants x N replicates. Every grid
point's config is built and validated (its arena loaded) before anything runs, and the
grid's size is bounded.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from embevo.experiment.config import Config, load_config, parse_config
from embevo.monitor.sweep_store import PointRecord
from embevo.tomlfiles import read_toml
from embevo.world.arena import ArenaError, load_arena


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


class Study(_Strict):
    """What a sweep runs, one type wherever it comes from (a study file, the command line,
    a sweep's store): `[sweep]` (name, presets, replicates, and generations and seed for
    every point), `[grid]` (config field paths and their values, a product) and
    `[[variants]]` (named sets of values, one at a time). Validated whole on creation."""

    sweep: SweepSection
    grid: dict[str, Annotated[list, Field(min_length=1)]] = {}
    variants: list[Variant] = []

    @classmethod
    def of(cls, name: str, presets: Sequence[str], grid: Sequence[tuple[str, Sequence]],
           replicates: int, generations: int | None = None, seed: int | None = None,
           variants: Sequence[Variant] = ()) -> Study:
        """A study from its parts (a SweepError naming what is wrong); a grid path given
        twice is refused."""
        paths = [path for path, _ in grid]
        if len(set(paths)) != len(paths):
            raise SweepError(f"a grid path is given twice: {', '.join(paths)}")
        section = {"name": name, "presets": list(presets), "replicates": replicates,
                   "generations": generations, "seed": seed}
        return study_from_data({"sweep": section, "grid": {p: list(v) for p, v in grid},
                                "variants": [v.model_dump() for v in variants]}, "the sweep")

    @property
    def name(self) -> str:
        return self.sweep.name

    @property
    def presets(self) -> list[str]:
        return self.sweep.presets

    @property
    def replicates(self) -> int:
        return self.sweep.replicates

    @property
    def generations(self) -> int | None:
        return self.sweep.generations

    @property
    def seed(self) -> int | None:
        return self.sweep.seed

    def as_data(self) -> dict:
        """The study as a study file holds it (what `sweep.toml` and the store keep)."""
        return self.model_dump(exclude_none=True)


def study_from_data(data: dict, source: str, folder: Path | None = None) -> Study:
    """The study of a parsed study file; relative config paths in it (presets, and the
    presets a variant applies to) are taken from `folder`."""
    try:
        study = Study.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        message = first["msg"].removeprefix("Value error, ")
        raise SweepError(f"{source}: {where}: {message}") from None
    names = [v.name for v in study.variants]
    if len(set(names)) != len(names):
        raise SweepError(f"{source}: a variant name is given twice: {', '.join(names)}")
    for v in study.variants:
        unknown = set(v.presets or ()) - set(study.presets)
        if unknown:
            raise SweepError(f"{source}: variant {v.name!r} names presets not in the sweep: "
                             f"{', '.join(sorted(unknown))}")

    def placed(preset: str) -> str:
        return (str(folder / preset) if folder and preset.endswith(".toml")
                and not Path(preset).is_absolute() else preset)

    return study.model_copy(update={
        "sweep": study.sweep.model_copy(update={"presets": [placed(p) for p in study.presets]}),
        "variants": [v.model_copy(update={"presets": None if v.presets is None else
                                          [placed(p) for p in v.presets]})
                     for v in study.variants]})


def load_study(path: Path) -> Study:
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


def grid_points(spec: Study) -> list[GridPoint]:
    """Every grid point's config (presets x variants x the grid's product), validated;
    the first problem raises, naming it."""
    points = []
    paths = list(spec.grid)
    variants = [(v.name, tuple(v.set.items()), tuple(v.presets or ()))
                for v in spec.variants] or [("", (), ())]
    count = len(spec.presets) * len(variants) * math.prod(len(v) for v in spec.grid.values())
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
            for values in itertools.product(*spec.grid.values()):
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


def command_line_study(experiment: str | None, replicates: int | None, grid: Sequence[str],
                       presets: Sequence[str], generations: int | None,
                       seed: int | None) -> Study:
    """The study `embevo sweep` is given: a study file, or a preset or config with
    `--replicates`, and on top of either more presets, grid values, generations and a
    seed; a SweepError for what cannot make one."""
    if experiment is None:
        raise SweepError("give a preset, a config file or a study file (or --resume DIR)")
    for name, value in (("--generations", generations), ("--replicates", replicates)):
        if value is not None and value < 1:
            raise SweepError(f"{name} must be 1 or more, got {value}")
    if is_study(experiment):
        study = load_study(Path(experiment))
    elif replicates is None:
        raise SweepError("--replicates is needed (or give a study file)")
    else:
        study = Study.of(Path(experiment).stem if experiment.endswith(".toml")
                         else experiment, [experiment], [], replicates)
    return Study.of(study.name, [*study.presets, *presets],
                    [*study.grid.items(), *(parse_grid(g) for g in grid)],
                    replicates or study.replicates,
                    generations if generations is not None else study.generations,
                    seed if seed is not None else study.seed, study.variants)
