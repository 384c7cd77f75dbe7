"""What every robot of a population agrees on before the experiment starts: team size,
selection strategy, mutation, the radio channel and the mating season's timing."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from embevo.radio.frames import NARROW_ROBOT_ID, Channel, FrameType, frame_size
from embevo.selection import Strategy


@dataclass(frozen=True)
class MatingRules:
    """What every robot of a population agrees on before the experiment starts."""

    robots: int
    strategy: Strategy
    mutation_rate: float
    evolvable: np.ndarray
    back_mutation: bool = False
    back_mutation_keeps_rate: bool = False
    shared_seed: int = 0
    channel: Channel = Channel()
    turnaround: float = 0.02
    margin: float = 0.1
    backup_delay: float = 1.0
    protocol: str = "chapter"
    window: float = 2.0
    hops: int = 1

    def _slot(self, kind: FrameType) -> float:
        size = frame_size(kind, len(self.evolvable), wide=self.robots > NARROW_ROBOT_ID)
        return self.turnaround + self.channel.airtime(size) + self.margin

    @cached_property
    def call_timeout(self) -> float:
        """How long a slot of the call round is waited for."""
        return self._slot(FrameType.MATING_CALL)

    @cached_property
    def done_timeout(self) -> float:
        return self._slot(FrameType.DONE)

    @cached_property
    def start_timeout(self) -> float:
        return self._slot(FrameType.START)

    def longest_season(self) -> float:
        """An upper bound on a mating season's length, every slot timing out (a local
        protocol's season has a fixed length, `robot.local_mating`)."""
        if self.protocol != "chapter":
            return self.hops * self.window + self.margin
        return (self.robots * self.backup_delay + (self.robots + 1) * self.call_timeout
                + (self.robots + 1) * self.done_timeout + 2 * self.start_timeout)
