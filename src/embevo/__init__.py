"""embevo: embodied evolution of RAM-network controllers for a population of robots.

A rebuild of the system of do Valle Simoes, "An Embedded Evolutionary Controller to
Navigate a Population of Autonomous Robots" (Frontiers in Evolutionary Robotics, 2008).
"""

__version__ = "0.1.0"
