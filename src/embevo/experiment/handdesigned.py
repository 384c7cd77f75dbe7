"""The hand-designed controller (section 4.1, Figure 13), written into the RAM network by
training: for every sensor situation the sensors can tell apart (each of the eight
sensors clear, far or near: 3^8 situations), the designer's rule gives a command, and
the neurons of that command's discriminator write 1 at the addresses the situation forms.

The designer's rule: something ahead (S1, or S2 / S8 at +-45 degrees) -> spin away for
200 ms towards the freer side (counting S2, S3 against S8, S7; left on a tie); otherwise
something near at a side (S3 / S7) -> a short spin away; otherwise forward. Obstacles
behind are ignored.

Because discriminators saturate and ties go to FF, the network is not the rule: how close
it comes depends on the connectivity matrix (`agreement`).
"""

from __future__ import annotations

from itertools import product

import numpy as np

from embevo.commands import Command
from embevo.genome import ChromosomeLayout
from embevo.ramnet import NetworkSpec, compile_tables, train

CLEAR, FAR, NEAR = 0, 1, 3
"""A sensor's 2-bit reading: lines (a, b) as bit 0 and bit 1."""
HAND_DESIGNED_GROUPS = int(Command.TLS2) + 1
"""Discriminators the designer's rule needs: it uses the commands FF..TLS2."""


def designer_command(readings: tuple[int, ...]) -> Command:
    """The designer's command for the readings of S1..S8 (each CLEAR, FAR or NEAR)."""
    s1, s2, s3, _s4, _s5, _s6, s7, s8 = readings
    if s1 or s2 or s8:
        left = (s2 > 0) + (s2 == NEAR) + (s3 > 0)
        right = (s8 > 0) + (s8 == NEAR) + (s7 > 0)
        return Command.TRS2 if left > right else Command.TLS2
    if s3 == NEAR:
        return Command.TRS1
    if s7 == NEAR:
        return Command.TLS1
    return Command.FF


def situation_code(readings: tuple[int, ...]) -> int:
    """The 16-line code of the readings of S1..S8."""
    return sum(reading << (2 * k) for k, reading in enumerate(readings))


def rule_table() -> tuple[np.ndarray, np.ndarray]:
    """(codes, commands) of every situation the sensors can tell apart."""
    situations = list(product((CLEAR, FAR, NEAR), repeat=8))
    codes = np.array([situation_code(s) for s in situations], dtype=np.uint32)
    commands = np.array([int(designer_command(s)) for s in situations], dtype=np.intp)
    return codes, commands


def hand_designed_network(spec: NetworkSpec, connectivity: np.ndarray) -> np.ndarray:
    """The network bits of the hand-designed controller for this connectivity."""
    if spec.groups < HAND_DESIGNED_GROUPS:
        raise ValueError(f"the hand-designed controller needs {HAND_DESIGNED_GROUPS} "
                         f"discriminators (FF..TLS2), the network has {spec.groups}")
    codes, commands = rule_table()
    return train(spec, connectivity, np.zeros(spec.total_bits, dtype=np.uint8), codes, commands)


def hand_designed_chromosome(spec: NetworkSpec, connectivity: np.ndarray) -> np.ndarray:
    """A whole chromosome around the hand-designed network: every sensor on, full speed
    (what a robot builder exports as the designer's controller)."""
    layout = ChromosomeLayout(spec.total_bits)
    bits = layout.fixed_chromosome()
    bits[layout.region("network")] = hand_designed_network(spec, connectivity)
    return bits


def agreement(spec: NetworkSpec, connectivity: np.ndarray, network_bits: np.ndarray) -> float:
    """The share of the rule table's situations in which the network gives the rule."""
    codes, commands = rule_table()
    table = compile_tables(spec, connectivity, network_bits)
    return float(np.mean(table[codes] == commands))
