"""Helpers for mating-season tests: a population of robots on a simulated medium."""

from __future__ import annotations

import numpy as np

from embevo.experiment.mating import run_mating_season
from embevo.genome import ChromosomeLayout
from embevo.monitor.listener import Listener
from embevo.radio.medium import MediumConfig, SimMedium
from embevo.robot.evolution import MatingRules
from embevo.robot.local_mating import mating_control
from embevo.selection import make_strategy

LAYOUT = ChromosomeLayout(196)
EVOLVABLE = LAYOUT.evolvable_mask(["network"])


class Population:
    def __init__(self, strategy="elitist", seed=0, robots=6, medium=MediumConfig(), **rules):
        self.rng = np.random.default_rng(seed)
        self.rules = MatingRules(robots=robots, strategy=make_strategy(strategy),
                                 mutation_rate=0.03, evolvable=EVOLVABLE, shared_seed=seed,
                                 **rules)
        self.medium = SimMedium(medium, np.random.default_rng([seed, 1]))
        self.monitor = Listener()
        self.medium.listen(self.monitor)
        self.controls = [
            mating_control(self.rules, i, LAYOUT.random_chromosome(["network"], self.rng),
                           self.medium.port(i), np.random.default_rng([seed, 2, i]))
            for i in range(1, robots + 1)]
        for control in self.controls:
            self.medium.attach(control)
        self.generation = 0

    def season(self, fitness=None):
        fitness = fitness or {c.node_id: int(self.rng.integers(3900, 4700))
                              for c in self.controls}
        length = run_mating_season(self.controls, self.medium, self.generation, fitness)
        self.generation += 1
        self.medium.advance(60.0)
        return fitness, length
