"""One robot: its modules, configured by its chromosome (Figure 1)."""

from __future__ import annotations

import numpy as np

from embevo.genome import ChromosomeLayout, network_genes
from embevo.radio.transport import Transport
from embevo.ramnet import NetworkSpec
from embevo.robot.evolution import MatingRules
from embevo.robot.local_mating import mating_control
from embevo.robot.motor_drive import MotorDrive
from embevo.robot.navigation import NavigationControl
from embevo.robot.sensor_module import SensorModule


class Robot:
    """The central control module and what it configures: sensor module, motor drive,
    navigation control, and the evolutionary control that talks over the radio."""

    def __init__(self, robot_id: int, spec: NetworkSpec, connectivity: np.ndarray,
                 rules: MatingRules, chromosome: np.ndarray, transport: Transport,
                 rng: np.random.Generator, speeds_evolved: bool = False) -> None:
        self.robot_id = robot_id
        self.layout = ChromosomeLayout(spec.total_bits)
        if len(chromosome) != self.layout.length:
            raise ValueError(f"robot {robot_id}: chromosome of {len(chromosome)} bits, "
                             f"the layout needs {self.layout.length}")
        self.speeds_evolved = speeds_evolved
        self.navigation = NavigationControl(spec, connectivity)
        self.evolution = mating_control(rules, robot_id, chromosome, transport, rng)
        self.reconfigure()

    @property
    def chromosome(self) -> np.ndarray:
        return self.evolution.chromosome

    def reconfigure(self) -> None:
        """Configure every module from the current chromosome (after a mating season)."""
        chromosome = self.chromosome
        self.sensor_module = SensorModule.from_chromosome(chromosome)
        self.motor_drive = MotorDrive.from_chromosome(chromosome, self.speeds_evolved)
        self.navigation.reconfigure(network_genes(chromosome, self.layout))

    def command(self, raw_code: int) -> int:
        """The navigation control's command for a raw sensor reading."""
        return self.navigation.command(self.sensor_module.lines(raw_code))
