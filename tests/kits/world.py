"""Helpers for world tests: small arenas and robots driving one command."""

from __future__ import annotations

import numpy as np

from embevo.fitness import new_state, rules_named
from embevo.ramnet import CODE_COUNT, NetworkSpec, compile_tables, connectivity_matrix
from embevo.world import BatchWorld, SensorModel
from embevo.world.arena import build_arena

EXP1 = rules_named("chapter-exp1")


def open_arena(size: float = 20.0, cylinders=(), walls=()):
    data = {"name": "open", "width": size, "height": size,
            "cylinders": [{"centre": c, "radius": r} for c, r in cylinders],
            "walls": [{"start": s, "end": e} for s, e in walls]}
    return build_arena(data, robots=1)


def world_with(arena, poses, command=0, sensors=None, seed=0):
    sensors = sensors or SensorModel()
    world = BatchWorld(arena, EXP1, arenas=1, robots=len(poses), seed=seed, sensors=sensors)
    world.pose[0] = np.asarray(poses, dtype=float)
    drive(world, command)
    return world


def drive(world, command):
    world.configure(np.full((world.robots, CODE_COUNT), int(command), dtype=np.uint8))


def advance(world, steps):
    score = new_state(world.arenas * world.robots, world.rules.params(world.step_seconds)
                      ).reshape(world.arenas, world.robots, -1)
    distance = np.zeros((world.arenas, world.robots))
    world.step(steps, score, distance)
    return distance


TILED_ARENAS = {"complex-x4": 24, "complex-x16": 96, "complex-x64": 384, "complex-x169": 1014,
                "complex-x1681": 10086}
"""The shipped tilings of the complex arena and the population each holds."""
SPEC = NetworkSpec()


def random_tables(rng, count):
    """`count` random Experiment 1 networks' command tables, on one random connectivity."""
    connectivity = connectivity_matrix(SPEC, rng)
    bits = rng.integers(0, 2, size=(count, SPEC.total_bits), dtype=np.uint8)
    return compile_tables(SPEC, connectivity, bits)
