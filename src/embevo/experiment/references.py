"""Fixed reference controllers, to calibrate what the measures and the verdict say: a
network that always gives one command (`population.init = "always-FF"` or
`"always-TRL"`), beside the hand-designed controller and the sensor-blind random walk
(`population.controller = "random-walk"`, stepped in the world: `world.walk`). With a
mutation rate of 0, their populations never change: every robot's chromosome is the
same, so crossover keeps it and nothing mutates (the `reference-*` presets)."""

from __future__ import annotations

import numpy as np

from embevo.commands import Command
from embevo.ramnet import NetworkSpec

CONSTANT_INITS = {"always-FF": int(Command.FF), "always-TRL": int(Command.TRL)}
"""The constant networks an experiment may start from, by name: their command."""


def constant_network(spec: NetworkSpec, command: int) -> np.ndarray:
    """Network bits under which every sensor code gives `command`: each neuron of its
    discriminator fires at every address, no other neuron ever does."""
    if not 0 <= command < spec.groups:
        raise ValueError(f"command {command} needs at least {command + 1} discriminators, "
                         f"the network has {spec.groups}")
    bits = np.zeros((spec.groups, spec.neurons * spec.bits_per_neuron), dtype=np.uint8)
    bits[command] = 1
    return bits.ravel()
