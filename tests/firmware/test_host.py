"""The exported C on the host: it compiles under gcc -std=c99 -Wall -Wextra -Werror
-pedantic, and gives embevo's own command on every one of the 65,536 sensor codes, with
the same sensor mask, speed levels and wheel speeds, for random controllers of every
network shape at the config's limits, robots evolved in a short run and the hand-designed
network."""

from __future__ import annotations

import re

import numpy as np
import pytest

from embevo.commands import Command
from embevo.firmware.bundle import write_export
from embevo.firmware.controller import Controller, ControllerError
from embevo.firmware.source import chromosome_bytes, controller_sources
from embevo.firmware.toolchain import HostController, build_host_library
from embevo.genome import ChromosomeLayout, velocity
from embevo.ramnet import NetworkSpec, connectivity_matrix
from embevo.robot.compiled_navigation import CompiledNavigation
from embevo.world.motion import wheel_speeds
from tests.kits.controllers import SHAPES, evolved, hand_designed, random_controller, short_run

RANDOM = [pytest.param(shape, seed, all_sensors, id=f"{shape}-{seed}")
          for shape in SHAPES for seed, all_sensors in ((1, True), (2, False))]


@pytest.fixture(scope="module")
def evolved_robots(tmp_path_factory):
    out = short_run(tmp_path_factory.mktemp("firmware") / "run")
    return evolved(out, 3)


def compiled(controller: Controller, folder) -> HostController:
    write_export(controller, folder, firmware=False)
    return HostController(build_host_library(folder))


def assert_same_controller(controller: Controller, library: HostController) -> None:
    want = controller.commands()
    got = library.commands()
    wrong = np.flatnonzero(got != want)
    assert wrong.size == 0, f"{wrong.size} codes differ, first {wrong[:5]}"
    assert library.sensor_mask == controller.sensor_mask
    assert library.levels() == controller.levels
    fast, medium, _ = (velocity(level) for level in controller.levels)
    for command in Command:
        left, right = wheel_speeds.py_func(int(command), fast, medium)
        assert library.wheels(int(command)) == (round(1000 * left), round(1000 * right))


@pytest.mark.parametrize(("shape", "seed", "all_sensors"), RANDOM)
def test_a_random_controller_of_each_shape_decides_as_embevo(tmp_path, shape, seed,
                                                             all_sensors):
    controller = random_controller(shape, seed, all_sensors, speeds_evolved=seed == 1)
    assert_same_controller(controller, compiled(controller, tmp_path / "c"))


def test_robots_evolved_in_a_run_decide_as_embevo(tmp_path, evolved_robots):
    assert len(evolved_robots) == 6
    assert len({r.chromosome.tobytes() for r in evolved_robots}) > 1
    for k, controller in enumerate(evolved_robots):
        assert_same_controller(controller, compiled(controller, tmp_path / str(k)))


@pytest.mark.parametrize("replicate", [0, 1])
def test_the_hand_designed_controller_decides_as_embevo(tmp_path, replicate):
    controller = hand_designed(replicate=replicate)
    library = compiled(controller, tmp_path / "c")
    assert_same_controller(controller, library)
    assert library.sensor_mask == 0xFFFF and library.levels() == (10, 10, 10)


def test_the_chromosome_is_packed_gene_b1_first_in_the_low_bit():
    bits = np.zeros(20, dtype=np.uint8)
    bits[[0, 9, 19]] = 1
    assert chromosome_bytes(bits) == bytes([0b1, 0b10, 0b1000])


def test_the_c_holds_no_float_no_allocation_and_no_command_table():
    text = "\n".join(controller_sources(random_controller((7, 7, 2), 3)).values())
    assert "embevo_decide" in text
    for word in ("float", "double", "malloc", "calloc", "65536"):
        assert re.search(rf"\b{word}\b", text) is None, word


def test_a_rebuilt_compiled_navigation_answers_with_the_new_chromosome(tmp_path):
    """A robot process reloads its C after each mating season; a library loaded once
    stays loaded, so each chromosome must answer from a build of its own."""
    first, second = random_controller((7, 7, 2), 4), random_controller((7, 7, 2), 5)
    second = Controller.checked(first.spec, first.connectivity, second.chromosome, True)
    assert (first.commands() != second.commands()).any()
    navigation = CompiledNavigation(first.spec, first.connectivity, True, tmp_path)
    for controller in (first, second, first):
        navigation.configure(controller.chromosome)
        codes = np.arange(0, 1 << 16, 97)
        assert [navigation.command(int(c)) for c in codes] == \
            controller.commands()[codes].tolist()


@pytest.mark.parametrize(("chromosome", "message"), [
    (np.zeros(10, dtype=np.uint8), "a chromosome of 10 bits"),
    (np.full(222, 2, dtype=np.uint8), "only 0 and 1"),
])
def test_a_damaged_or_foreign_chromosome_is_refused(chromosome, message):
    spec = NetworkSpec()
    connectivity = connectivity_matrix(spec, np.random.default_rng(0))
    with pytest.raises(ControllerError, match=message):
        Controller.checked(spec, connectivity, chromosome, False)
    with pytest.raises(ControllerError, match="connectivity"):
        Controller.checked(spec, connectivity[:3], ChromosomeLayout(196).fixed_chromosome(),
                           False)
