"""Benchmark of the exported controller on an ATmega328P at 16 MHz (simavr): footprint and
cycles per decision, for the chapter's network and for larger ones.

For each network: the hand-designed controller (the chapter's 7 x 7 x 2 network) and
random controllers of larger shapes with every sensor on. Prints avr-size's flash and RAM
of the controller alone (embevo_controller.o, with its deepest stack from -fstack-usage)
and of the whole firmware (main.c: UART and Timer1 around it), and the cycles a decision
takes as Timer1 counts them inside the firmware over 4,114 codes sent over the simulated
UART (a seeded sample of 4,096, no line, every single line, all lines), in microseconds
and as a share of the 10 ms control period. Also: how long gcc takes to rebuild the host
library (what a robot process with --controller c does after every mating season).
Run: .venv/bin/python benchmarks/firmware.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from embevo.experiment.builders import network_spec, replicate_connectivity
from embevo.experiment.config import load_config
from embevo.experiment.handdesigned import hand_designed_chromosome
from embevo.firmware.bundle import write_export
from embevo.firmware.controller import Controller
from embevo.firmware.toolchain import build_host_library
from embevo.firmware.verify import CLOCK_HZ, avr_check, check_codes
from embevo.genome import ChromosomeLayout
from embevo.ramnet import NetworkSpec, connectivity_matrix

PERIOD_S = 0.01


def hand_designed() -> Controller:
    """Experiment 1's hand-designed controller, replicate 0's connectivity."""
    config = load_config("exp1-hand")
    spec, connectivity = network_spec(config), replicate_connectivity(config, 0)
    return Controller.checked(spec, connectivity, hand_designed_chromosome(spec, connectivity),
                              False)


def random_controller(shape: tuple[int, int, int], seed: int) -> Controller:
    """Random network and speed genes, every sensor on."""
    rng = np.random.default_rng(seed)
    spec = NetworkSpec(*shape)
    layout = ChromosomeLayout(spec.total_bits)
    bits = layout.random_chromosome(("speeds", "network"), rng)
    return Controller.checked(spec, connectivity_matrix(spec, rng), bits, True)

CASES = (("hand-designed 7x7x2", hand_designed),
         ("random 7x7x2", lambda: random_controller((7, 7, 2), 1)),
         ("random 7x32x4", lambda: random_controller((7, 32, 4), 2)),
         ("random 7x255x2", lambda: random_controller((7, 255, 2), 3)),
         ("random 2x255x7", lambda: random_controller((2, 255, 7), 4)))


def main() -> None:
    print(f"{'network':22} {'ctrl flash':>10} {'ctrl RAM+stack':>14} {'fw flash':>8} "
          f"{'fw RAM':>6} {'cycles med':>10} {'max':>7} {'us max':>7} {'of 10 ms':>8}")
    with tempfile.TemporaryDirectory() as scratch:
        for k, (name, make) in enumerate(CASES):
            controller = make()
            folder = Path(scratch) / str(k)
            write_export(controller, folder)
            seen = avr_check(controller, folder, check_codes(np.random.default_rng(2008)))
            if seen.wrong:
                raise SystemExit(f"{name}: {seen.wrong} answers differ from embevo's")
            f = seen.footprint
            print(f"{name:22} {f.controller_flash:>8} B {f.controller_ram:>6} B "
                  f"+{f.controller_stack:>3} B {f.firmware_flash:>6} B {f.firmware_ram:>4} B "
                  f"{seen.median_cycles:>10.0f} "
                  f"{seen.most_cycles:>7} {1e6 * seen.most_cycles / CLOCK_HZ:>7.0f} "
                  f"{100 * seen.share_of_period(PERIOD_S):>7.2f}%")
        controller = hand_designed()
        times = []
        for k in range(10):
            folder = Path(scratch) / f"host{k}"
            write_export(controller, folder, firmware=False)
            started = time.perf_counter()
            build_host_library(folder)
            times.append(time.perf_counter() - started)
        print(f"host rebuild (gcc -O2 -shared, 7x7x2): median {np.median(times):.3f} s "
              f"over {len(times)} builds")


if __name__ == "__main__":
    main()
