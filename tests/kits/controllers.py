"""Controllers to export: random ones of every network shape the config allows at its
limits, robots evolved in a short recorded run, and the hand-designed network."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from embevo.experiment.builders import network_spec, replicate_connectivity
from embevo.experiment.config import load_config, parse_config
from embevo.experiment.handdesigned import hand_designed_chromosome
from embevo.firmware.controller import Controller
from embevo.genome import ChromosomeLayout
from embevo.monitor.store import STORE_NAME, Store
from embevo.monitor.stored_robot import stored_robot
from embevo.ramnet import NetworkSpec, connectivity_matrix
from tests.kits.runs import run_to_end

SHAPES = ((7, 7, 2), (7, 255, 2), (2, 8, 1), (7, 1, 13), (2, 1, 14), (7, 255, 5),
          (2, 255, 7), (2, 2, 4), (5, 4, 2), (3, 9, 3))
"""(groups, neurons, inputs): the default, the most neurons, the fewest inputs, the most
inputs for 7 and for 2 discriminators, the longest chromosomes (65,306 bits for
2 x 255 x 2^7), the fewest discriminators, and two in between."""


def random_controller(shape: tuple[int, int, int], seed: int, all_sensors: bool = True,
                      speeds_evolved: bool = True) -> Controller:
    """Random network bits and speed genes; every sensor on, or random sensor genes."""
    rng = np.random.default_rng(seed)
    spec = NetworkSpec(*shape)
    layout = ChromosomeLayout(spec.total_bits)
    bits = layout.random_chromosome(("sensors", "speeds", "network"), rng)
    if all_sensors:
        bits[layout.region("sensors")] = 0
    return Controller.checked(spec, connectivity_matrix(spec, rng), bits, speeds_evolved,
                              f"random {shape}, seed {seed}")


def hand_designed(preset: str = "exp1-hand", replicate: int = 0) -> Controller:
    config = load_config(preset)
    spec = network_spec(config)
    connectivity = replicate_connectivity(config, replicate)
    return Controller.checked(spec, connectivity, hand_designed_chromosome(spec, connectivity),
                              False, f"hand-designed {replicate}")


def short_run(out: Path, generations: int = 4, regions=("sensors", "speeds", "network")
              ) -> Path:
    """Experiment 3 with 5 s working seasons, every region evolving, run to its end."""
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"]["generations"] = generations
    data["season"]["seconds"] = 5.0
    data["evolution"]["regions"] = list(regions)
    run_to_end(parse_config(data), out)
    return out


def evolved(out: Path, generation: int) -> list[Controller]:
    """Every robot of replicate 0 of the run in `out` as it ran in `generation` (0-based)."""
    store = Store.open_readonly(out / STORE_NAME)
    try:
        config = store.config_data()
        found = [stored_robot(store, config, 0, generation, robot)
                 for robot in range(1, config["population"]["robots"] + 1)]
    finally:
        store.close()
    return [Controller.checked(f.spec, f.connectivity, f.chromosome, f.speeds_evolved,
                               f"evolved robot {f.robot}") for f in found]
