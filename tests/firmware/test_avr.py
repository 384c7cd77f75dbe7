"""The exported firmware on an ATmega328P: avr-gcc -Os builds it, the controller fits the
goal (under 1 KiB of flash and 64 B of RAM for the chapter's network), and simavr, fed
over the UART a seeded sample of 4,096 codes with no line, every single line and all
lines, gets embevo's command for each, within a control period of cycles."""

from __future__ import annotations

import numpy as np
import pytest

from embevo.firmware.bundle import write_export
from embevo.firmware.toolchain import ToolchainError, build_feeder, simulate
from embevo.firmware.verify import CLOCK_HZ, SAMPLE, avr_check, check_codes
from tests.kits.controllers import hand_designed, random_controller

CONTROL_PERIOD = 0.01

CASES = {
    "chapter network, random genes": lambda: random_controller((7, 7, 2), 11),
    "hand-designed": hand_designed,
    "most neurons": lambda: random_controller((7, 255, 2), 12),
    "longest chromosome": lambda: random_controller((2, 255, 7), 13),
}


def test_the_check_codes_hold_a_seeded_sample_and_every_edge():
    codes = check_codes(np.random.default_rng(5))
    assert len(codes) == SAMPLE + 18
    assert set(codes[SAMPLE:].tolist()) == {0, 0xFFFF, *(1 << k for k in range(16))}
    assert (codes == check_codes(np.random.default_rng(5))).all()
    assert len(set(codes[:SAMPLE].tolist())) > 0.9 * SAMPLE


@pytest.mark.parametrize("case", list(CASES))
def test_simavr_answers_embevos_command_over_the_uart(tmp_path, case):
    controller = CASES[case]()
    write_export(controller, tmp_path / "fw")
    seen = avr_check(controller, tmp_path / "fw", check_codes(np.random.default_rng(7)))
    assert seen.codes == SAMPLE + 18 and seen.wrong == 0
    assert 0 < seen.median_cycles <= seen.most_cycles < CONTROL_PERIOD * CLOCK_HZ
    f = seen.footprint
    assert f.controller_flash < f.firmware_flash < 32 * 1024
    assert f.controller_ram == 0 and f.controller_stack < 64
    assert f.firmware_ram < 64


def test_the_chapters_network_fits_in_a_kibibyte_of_flash(tmp_path):
    from embevo.firmware.toolchain import build_firmware, footprint

    write_export(hand_designed(), tmp_path / "fw")
    build_firmware(tmp_path / "fw")
    f = footprint(tmp_path / "fw")
    assert f.controller_flash < 1024 and f.controller_ram + f.controller_stack < 64


def test_a_firmware_that_does_not_answer_is_an_error_not_a_hang(tmp_path):
    """A firmware that never answers (here: the controller's main replaced by a loop)."""
    folder = tmp_path / "fw"
    write_export(random_controller((7, 7, 2), 1), folder)
    (folder / "main.c").write_text("int main(void) { for (;;) { } }\n")
    from embevo.firmware.toolchain import build_firmware

    elf = build_firmware(folder)
    with pytest.raises(ToolchainError, match="no answer"):
        simulate(build_feeder(folder), elf, np.array([1, 2], dtype=np.uint16))
