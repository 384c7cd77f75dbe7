"""The seven motor commands the navigation control can issue (section 4.1).

The order is the chapter's and fixes the group index of each discriminator: group g of a
RAM network votes for command g, and ties go to the lowest index.
"""

from enum import IntEnum


class Command(IntEnum):
    """A motor-drive command; the value is the discriminator group that votes for it."""

    FF = 0
    TLS1 = 1
    TRS1 = 2
    TRS2 = 3
    TLS2 = 4
    TRL = 5
    TLL = 6


COMMAND_COUNT = len(Command)

SPIN_COMMANDS = frozenset({Command.TLS1, Command.TRS1, Command.TRS2, Command.TLS2})
"""Commands that turn the robot on the spot: its centre does not move."""

TRAVEL_COMMANDS = frozenset({Command.FF, Command.TRL, Command.TLL})
"""Commands that move the robot's centre (rule 4 of Experiment 1 punishes collisions here)."""

HELD_STEPS = {Command.TRS2: 20, Command.TLS2: 20}
"""Commands that hold the motors for more than one control period (200 ms at 10 ms)."""
