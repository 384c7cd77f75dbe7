"""The simulated world of the working season: bodies, walls, physics. It knows no brains:
it takes each robot's network (or command table) as data and returns sensor codes,
collisions and fitness."""

from embevo.world.arena import Arena, ArenaError, load_arena
from embevo.world.batch import BatchWorld, SeasonResult
from embevo.world.body import RANGE_SETTINGS, Body, SensorModel

__all__ = [
    "RANGE_SETTINGS",
    "Arena",
    "ArenaError",
    "BatchWorld",
    "Body",
    "SeasonResult",
    "SensorModel",
    "load_arena",
]
