"""Experiments: validated configs, the runner that wires robots, world, radio and
monitor, sweeps, and the hand-designed controller."""
