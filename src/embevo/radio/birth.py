"""The birth record: everything a robot process is born with, as the launcher writes it
for each robot (`robots/N.json` in a process run's folder).

A robot process reads nothing else of the run: its network's size and connectivity,
its first chromosome, the mating rules its population agreed on, its supervisor's
rules, and the paths of its own random streams. The record is a frozen dataclass; its
JSON is pydantic's, read back with every field checked, so a damaged file is one
ValueError naming the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, TypeAdapter, ValidationError

from embevo.fitness import FitnessRules
from embevo.radio.frames import Channel
from embevo.radio.mqtt import LinkFaults
from embevo.ramnet import NetworkSpec

BitString = Annotated[str, Field(pattern="^[01]*$")]
CONTROLLERS = ("python", "c")
"""What a robot process decides with: embevo's own network, or its exported C."""
ControllerName = Literal[CONTROLLERS]


@dataclass(frozen=True)
class MatingTerms:
    """What the population agreed on before the experiment (`robot.evolution.MatingRules`
    as plain data): its size, the selection strategy and its parameters, the mutation
    rate, the evolvable bits, back-mutation prevention, the shared seed, the link, and the
    mating protocol with its call window (s) and hops (`robot.local_mating`)."""

    robots: int
    selection: str
    mutation_rate: float
    evolvable: BitString
    back_mutation: bool
    keeps_rate: bool
    shared_seed: int
    channel: Channel
    selection_params: dict[str, int] = field(default_factory=dict)
    protocol: Literal["chapter", "neighbourhood", "gossip"] = "chapter"
    window: Annotated[float, Field(gt=0)] = 2.0
    hops: Annotated[int, Field(ge=1)] = 1


@dataclass(frozen=True)
class Birth:
    """Robot `robot` as it starts. `rng_path` is its own random stream's path in the
    run's seed tree (`seeding.generator`), `link_rng_path` that of the faults its
    real-time radio injects (`radio`); `controller` what it decides with: embevo's
    network ("python") or its exported C compiled for the host ("c")."""

    robot: int
    network: NetworkSpec
    connectivity: tuple[tuple[int, ...], ...]
    chromosome: BitString
    speeds_evolved: bool
    mating: MatingTerms
    rng_path: tuple[int, ...]
    link_rng_path: tuple[int, ...]
    radio: LinkFaults
    fitness: FitnessRules
    step_seconds: float
    controller: ControllerName = "python"

    def to_json(self) -> str:
        return _adapter().dump_json(self).decode()

    @classmethod
    def from_json(cls, text: str | bytes) -> Birth:
        """The record in `text`; a ValueError naming the first field that is wrong."""
        try:
            return _adapter().validate_json(text)
        except ValidationError as error:
            first = error.errors()[0]
            where = ".".join(str(part) for part in first["loc"]) or "the record"
            raise ValueError(f"birth record: {where}: {first['msg']}") from None


@cache
def _adapter() -> TypeAdapter[Birth]:
    return TypeAdapter(Birth)


def bit_string(bits: np.ndarray) -> str:
    """A bit array as the record writes it ("0110...")."""
    return "".join(str(int(bit)) for bit in bits)


def bits_of(text: str) -> np.ndarray:
    """A bit string ("0110...") as a uint8 array; a ValueError for anything else."""
    if not set(text) <= {"0", "1"}:
        raise ValueError("a bit string holds only 0 and 1")
    return np.frombuffer(text.encode(), dtype=np.uint8) - ord("0")
