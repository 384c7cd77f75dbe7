import ast
from pathlib import Path

import numpy as np

from embevo.commands import Command
from embevo.fitness import rules_named
from embevo.genome import ChromosomeLayout
from embevo.radio.medium import MediumConfig, SimMedium
from embevo.ramnet import NetworkSpec, connectivity_matrix, evaluate, train
from embevo.robot.evolution import MatingRules
from embevo.robot.motor_drive import MotorDrive
from embevo.robot.robot import Robot
from embevo.robot.sensor_module import SensorModule
from embevo.robot.supervisor import Supervisor
from embevo.selection import make_strategy

ROBOT_PACKAGE = Path(__file__).resolve().parents[2] / "src" / "embevo" / "robot"


def imported_modules(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield node.module or ""


def test_the_robot_package_never_imports_the_world():
    files = sorted(ROBOT_PACKAGE.glob("*.py"))
    assert len(files) >= 6
    for path in files:
        for module in imported_modules(path):
            assert not module.startswith(("embevo.world", "embevo.experiment",
                                          "embevo.monitor")), f"{path.name} imports {module}"


def test_sensor_module_masks_disabled_sensors():
    layout = ChromosomeLayout(196)
    bits = layout.fixed_chromosome()
    bits[0:2] = (1, 0)   # S1 disabled
    bits[6:8] = (0, 1)   # S4 disabled
    module = SensorModule.from_chromosome(bits)
    assert module.enabled == (False, True, True, False, True, True, True, True)
    assert module.lines(0xFFFF) == 0xFFFF & ~0b11 & ~(0b11 << 6)


def test_motor_drive_levels_and_table1_parameters():
    layout = ChromosomeLayout(196)
    bits = layout.fixed_chromosome()
    assert MotorDrive.from_chromosome(bits, speeds_evolved=True).levels == (10, 6, 3)
    assert MotorDrive.from_chromosome(bits, speeds_evolved=True).parameters == (32, 20, 11)
    assert MotorDrive.from_chromosome(bits, speeds_evolved=False).velocities == (0.26,) * 3


def test_supervisor_scores_one_robot_like_the_rules():
    supervisor = Supervisor(rules_named("chapter-exp1"), 0.01)
    for _ in range(6000):
        supervisor.step(Command.FF, True, False)
    assert supervisor.fitness == 4696
    supervisor.new_season()
    assert supervisor.fitness == 4096


def test_robot_commands_follow_its_chromosome_and_reconfigure():
    spec = NetworkSpec()
    connectivity = connectivity_matrix(spec, np.random.default_rng(0))
    layout = ChromosomeLayout(spec.total_bits)
    rules = MatingRules(robots=1, strategy=make_strategy("elitist"), mutation_rate=0.0,
                        evolvable=layout.evolvable_mask(["network"]))
    chromosome = layout.fixed_chromosome()
    network = train(spec, connectivity, chromosome[26:], 0b11, int(Command.TRS2))
    chromosome[26:] = network
    medium = SimMedium(MediumConfig(), np.random.default_rng(0))
    robot = Robot(1, spec, connectivity, rules, chromosome, medium.port(1),
                  np.random.default_rng(1))
    assert robot.command(0b11) == Command.TRS2 == evaluate(spec, connectivity, network, 0b11)
    robot.evolution.chromosome[0:2] = (1, 1)  # disable S1: the robot no longer sees it
    robot.reconfigure()
    assert robot.command(0b11) == robot.command(0)


def test_a_robot_process_compiles_its_supervisor_before_it_says_it_is_ready(monkeypatch):
    """Compiled at the first scored period instead, on a cold cache and a busy machine,
    every robot of a process run went silent at once and was taken for dead."""
    import queue

    from embevo.experiment.config import load_config
    from embevo.experiment.processes.launcher import births
    from embevo.fitness import account_step
    from embevo.robot import process

    said: list[str] = []

    class Watched(Supervisor):
        def prepare(self) -> None:
            before = len(account_step.signatures)
            super().prepare()
            scored = len(account_step.signatures)
            self.step(1, True, False, 5, 0.5)  # what a period scores: nothing new to compile
            assert len(account_step.signatures) == scored >= max(before, 1)
            said.append("prepared")

    class Body:
        inbox: queue.Queue = queue.Queue()

        def report(self, **status) -> None:
            said.append(status["event"])

    Body.inbox.put(None)  # the run ends at once
    monkeypatch.setattr(process, "Supervisor", Watched)
    config = load_config("exp3")
    birth = births(config)[0]
    robot = process.robot_from_birth(birth, transport=None)
    assert process.run_robot(robot, None, Body(), birth.fitness, 0.01) == 0
    assert said == ["prepared", "ready"]
