"""embevo: embodied evolution of RAM-network controllers for a population of robots.

A rebuild of the system of do Valle Simoes, "An Embedded Evolutionary Controller to
Navigate a Population of Autonomous Robots" (Frontiers in Evolutionary Robotics, 2008).
"""

from embevo._numba_cache import use_source_keyed_cache

__version__ = "0.1.0"

use_source_keyed_cache()
