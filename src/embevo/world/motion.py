"""The motor drive (Figure 7) and the kinematics of a two-wheeled disc robot."""

from __future__ import annotations

import math

import numba

from embevo.commands import Command
from embevo.world.kernel_data import kernel_part

FF, TLS1, TRS1, TRS2, TLS2, TRL, TLL = (int(c) for c in Command)


@kernel_part()
def wheel_speeds(command: int, fast: float, medium: float):
    """(left, right) wheel velocities in m/s for a command.

    FF drives both wheels at Fast; spins turn on the spot at Medium; TRL / TLL brake one
    wheel and drive the other at Fast, an arc about the braked wheel.
    """
    if command == FF:
        return fast, fast
    if command == TLS1 or command == TLS2:
        return -medium, medium
    if command == TRS1 or command == TRS2:
        return medium, -medium
    if command == TRL:
        return fast, 0.0
    if command == TLL:
        return 0.0, fast
    return 0.0, 0.0


@numba.njit(cache=True, error_model="numpy")
def integrate(x: float, y: float, heading: float, left: float, right: float,
              wheel_base: float, dt: float):
    """The pose after dt s at constant wheel speeds (exact arc integration)."""
    x, y, heading, _, _, _ = integrate_facing(x, y, heading, math.cos(heading),
                                              math.sin(heading), left, right, wheel_base, dt)
    return x, y, heading


@kernel_part()
def integrate_facing(x: float, y: float, heading: float, cos_heading: float,
                     sin_heading: float, left: float, right: float, wheel_base: float,
                     dt: float):
    """`integrate`, given the cosine and sine of the heading (which the sensors, aiming
    their rays, have worked out already this step); after the pose, the heading the robot
    turned to before it is wrapped into (-pi, pi], with its cosine and sine: when the
    wrapped heading is that same number, as it mostly is, the next step need not work
    them out again."""
    v = 0.5 * (left + right)
    omega = (right - left) / wheel_base
    if abs(omega) < 1e-12:
        return (x + v * cos_heading * dt, y + v * sin_heading * dt, heading, heading,
                cos_heading, sin_heading)
    turned = heading + omega * dt
    cos_turned, sin_turned = math.cos(turned), math.sin(turned)
    radius = v / omega
    x += radius * (sin_turned - sin_heading)
    y -= radius * (cos_turned - cos_heading)
    return x, y, math.atan2(sin_turned, cos_turned), turned, cos_turned, sin_turned
