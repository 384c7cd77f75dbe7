"""Experiments: validated configs, the runner that wires robots, world, radio and
monitor, the run folder it writes, its checkpoints, and the hand-designed controller."""
