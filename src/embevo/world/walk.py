"""The sensor-blind random walk: a reference controller that reads no sensor.

It drives straight (FF) for a time drawn from an exponential distribution (mean
`RUN_SECONDS`), then spins on the spot (TLS1 or TRS1, either with even odds) for a time
drawn uniformly from `TURN_SECONDS`, and so on; a collision hands the motors to the
rescue routine, after which the walk turns. It shows what a robot that drives but never
looks gets from an arena: the floor between a good navigator and a robot that circles.
Its draws are keyed like the sensor noise (arena seed, clock, robot, channel), so one
seed fixes it, whatever the batch. It runs where the commands are chosen, in the world's
kernel; it is no embedded controller and has no robot process.
"""

from __future__ import annotations

import math

import numpy as np

from embevo.commands import Command
from embevo.world.kernel_data import kernel_part
from embevo.world.noise import keyed_uniform

RUN_SECONDS = 2.0
"""Mean length of a straight run (s)."""
TURN_SECONDS = (0.1, 1.0)
"""Shortest and longest spin (s): up to about half a turn at the spin speed."""
CHANNEL = 56
"""The noise channels of the walk's draws (56 and 57; the sensors use 0..55)."""
FF, TLS1, TRS1 = int(Command.FF), int(Command.TLS1), int(Command.TRS1)


@kernel_part()
def next_leg(key: np.uint64, robot: np.int64, previous: np.int64, dt: float):
    """(command, control periods) of the walk's next leg after a leg under `previous`:
    a spin after a run, a run after anything else."""
    u = keyed_uniform(key, robot, CHANNEL)
    v = keyed_uniform(key, robot, CHANNEL + 1)
    if previous == FF:
        seconds = TURN_SECONDS[0] + v * (TURN_SECONDS[1] - TURN_SECONDS[0])
        command = TLS1 if u < 0.5 else TRS1
    else:
        seconds = -RUN_SECONDS * math.log(1.0 - v)
        command = FF
    steps = np.int64(seconds / dt + 0.5)
    return command, (steps if steps > 1 else np.int64(1))
