"""How many robots one world holds: a run steps all its replicates side by side in one
batch world, and a sweep's task the replicates it was given. Each robot has a 64 kB
command table, so a world is bounded by robots, not by replicates."""

from __future__ import annotations

from embevo.ramnet import CODE_COUNT

MAX_COMMAND_TABLES = 16_384
"""Most robots in one batch (replicates x robots): each has a 64 kB command table."""


def most_replicates(robots: int) -> int:
    """How many replicates of `robots` robots one world holds (at least one: a single
    replicate too large is the config's to refuse)."""
    return max(1, MAX_COMMAND_TABLES // robots)


def one_world_problem(field: str, replicates: int, robots: int) -> str | None:
    """Why one world cannot hold `replicates` replicates of `robots` robots, naming
    `field`; or None."""
    if replicates * robots <= MAX_COMMAND_TABLES:
        return None
    fewer = (f": run fewer replicates at once, or sweep them (a sweep runs "
             f"{most_replicates(robots)} at a time)" if robots <= MAX_COMMAND_TABLES else "")
    return (f"{field} = {replicates * robots}; at most {MAX_COMMAND_TABLES} robots in one "
            f"run ({CODE_COUNT // 1024} kB of command table each){fewer}")
