"""The supervisor's rescue routine (section 2.4): a built-in manoeuvre away from a
collision, after which control returns to the network.

From the bumper bearing b of the contact the routine first drives straight away for a
fixed time (reversing when the contact is in the front half, forwards when it is in the
rear half), then spins away from the contact side until the contact lies 135 degrees
off the heading, so the robot leaves heading away from what it hit.

If that drive itself runs into something (the robot is wedged, say between a wall ahead
and a box behind), driving again would only bounce it back: the new rescue spins on the
spot, at least a quarter turn, which a disc robot can always do.
"""

from __future__ import annotations

import math

from embevo.world.kernel_data import kernel_part

BACK_OFF_SECONDS = 0.3
CLEAR_BEARING = 0.75 * math.pi


@kernel_part()
def rescue_plan(bearing: float, speed: float, wheel_base: float, dt: float, back_steps: int,
                blocked: bool = False):
    """(drive direction, steps driving, turn direction, steps spinning) for a contact;
    `blocked` when the contact interrupted a rescue's drive."""
    if speed <= 0.0:
        return 1, 0, 1, 0
    drive = -1 if abs(bearing) < 0.5 * math.pi else 1
    turn = -1 if bearing > 0.0 else 1
    angle = CLEAR_BEARING - abs(bearing)
    angle = angle if angle > 0.0 else 0.0
    if blocked:
        back_steps, angle = 0, angle if angle > 0.5 * math.pi else 0.5 * math.pi
    spin_rate = 2.0 * speed / wheel_base
    return drive, back_steps, turn, math.ceil(angle / (spin_rate * dt) - 1e-9)
