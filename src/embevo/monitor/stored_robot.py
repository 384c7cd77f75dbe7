"""One recorded robot as its records configure it: the network's size and connectivity,
the chromosome its working season ran and whether its speed genes were evolved. What the
dashboard's robot view and `embevo firmware` both read."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from embevo.genome import ChromosomeLayout
from embevo.monitor.store import Records, StoreError
from embevo.ramnet import NetworkSpec, replicate_connectivity


class NoSuchRobot(LookupError):
    """The records hold no such robot; the message says what they hold."""


@dataclass(frozen=True)
class StoredRobot:
    """Robot `robot` of replicate `replicate` in `generation` (0-based), and the
    `columns` asked for of its robots-table row."""

    replicate: int
    generation: int
    robot: int
    spec: NetworkSpec
    connectivity: np.ndarray
    chromosome: np.ndarray
    speeds_evolved: bool
    columns: tuple


def network_of(config: dict, store: Records) -> tuple[NetworkSpec, bool, int]:
    """The network's size, whether speeds are evolved, and the experiment seed, as a
    stored config gives them."""
    try:
        n = config["network"]
        spec = NetworkSpec(groups=int(n["groups"]), neurons=int(n["neurons"]),
                           inputs=int(n["inputs"]))
        return spec, "speeds" in config["evolution"]["regions"], int(config["experiment"]["seed"])
    except (KeyError, TypeError, ValueError):
        raise StoreError(f"{store.path}: its stored config is damaged") from None


def stored_robot(store: Records, config: dict, replicate: int, generation: int, robot: int,
                 columns: Sequence[str] = ()) -> StoredRobot:
    """The robot as recorded; NoSuchRobot if the records do not hold it, StoreError if its
    chromosome or the run's meta is damaged."""
    rows = store.query(f"SELECT {', '.join(('chromosome', *columns))} FROM robots "
                       "WHERE replicate = ? AND generation = ? AND robot = ?",
                       (replicate, generation, robot))
    if not rows:
        raise NoSuchRobot(f"no robot {robot} in replicate {replicate}, generation "
                          f"{generation + 1}")
    chromosome, *values = rows[0]
    spec, speeds_evolved, seed = network_of(config, store)
    layout = ChromosomeLayout(spec.total_bits)
    bits = np.frombuffer(bytes(chromosome or b""), dtype=np.uint8)
    if len(bits) != layout.length or not np.isin(bits, (0, 1)).all():
        raise StoreError(f"{store.path}: robot {robot}'s chromosome in generation "
                         f"{generation + 1} is damaged ({len(bits)} values, the network "
                         f"needs {layout.length} bits)")
    connectivity = store.connectivity(replicate)
    if connectivity is None:  # a store from before runs kept it: drawn again, as the run did
        connectivity = replicate_connectivity(spec, seed, replicate)
    return StoredRobot(replicate, generation, robot, spec, connectivity, bits.copy(),
                       speeds_evolved, tuple(values))
