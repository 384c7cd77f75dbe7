"""The fixed reference controllers: networks that always give one command, the
sensor-blind random walk, and presets whose robots never change."""

import numpy as np
import pytest

from embevo.commands import Command
from embevo.experiment.config import load_config, parse_config
from embevo.experiment.processes import ProcessError
from embevo.experiment.processes.launcher import run_processes
from embevo.experiment.references import constant_network
from embevo.experiment.runner import Run
from embevo.fitness import COMMAND_NAMES
from embevo.ramnet import NetworkSpec, compile_tables, connectivity_matrix
from embevo.world import BatchWorld, SensorModel, load_arena
from embevo.world.recording import Recording
from embevo.world.walk import RUN_SECONDS, TURN_SECONDS
from tests.kits.world import EXP1, open_arena, random_tables

RESCUE = len(Command)


@pytest.mark.parametrize("command", [Command.FF, Command.TRL, Command.TLS2])
def test_a_constant_network_gives_its_command_for_every_code(command):
    spec = NetworkSpec()
    rng = np.random.default_rng(3)
    table = compile_tables(spec, connectivity_matrix(spec, rng), constant_network(spec, command))
    assert set(np.unique(table)) == {int(command)}
    with pytest.raises(ValueError, match="discriminators"):
        constant_network(NetworkSpec(groups=5), Command.TRL)


def short(name: str, **sections) -> object:
    data = load_config(name).model_dump(mode="json")
    data["experiment"].update(generations=3, replicates=2)
    data["season"]["seconds"] = 10.0
    for section, values in sections.items():
        data[section].update(values)
    return parse_config(data)


def test_the_circling_reference_keeps_its_robots_and_circles(tmp_path):
    run = Run.start(short("reference-trl"), tmp_path / "trl")
    run.run()
    rows = run.store.query("SELECT replicate, robot, chromosome, loop_share, steps_TRL, "
                           "steps_RESCUE FROM robots ORDER BY generation")
    run.close()
    first = {(b, r): bytes(c) for b, r, c, *_ in rows[:12]}
    assert all(bytes(c) == first[(b, r)] for b, r, c, *_ in rows)  # nothing ever changes
    assert all(trl + rescue == 1000 for *_, trl, rescue in rows)
    assert np.median([loops for *_, loops, _, _ in rows]) == 1.0


def test_the_random_walk_drives_blind_runs_and_spins_of_the_set_lengths():
    """20 walkers in an open 20 m arena for 2 minutes: about 600 runs and as many spins.
    Run lengths are exponential with a mean of 2 s (standard error about 0.08 s), spins
    uniform over 0.1 .. 1 s (mean 0.55 s), left and right alike."""
    arena = open_arena()
    world = BatchWorld(arena, EXP1, robots=20, seed=4, sensors=SensorModel(noise_sd=0.0))
    world.configure(walkers=True)
    commands = []
    for _ in range(2):
        season = world.working_season(60.0, Recording(every=1, arenas=(0,)))
        commands.append(season.trajectory.command[0])
    runs, spins, lefts = [], [], 0
    for robot in (r for season in commands for r in season.T):
        legs = np.split(robot, np.flatnonzero(np.diff(robot)) + 1)
        for before, leg, after in zip(legs, legs[1:], legs[2:], strict=False):
            if RESCUE in (before[0], after[0]):  # a leg a collision cut short
                continue
            if leg[0] == Command.FF:
                runs.append(len(leg) * 0.01)
            elif leg[0] in (Command.TLS1, Command.TRS1):
                spins.append(len(leg) * 0.01)
                lefts += leg[0] == Command.TLS1
    assert set(np.unique(np.concatenate(commands))) <= {int(Command.FF), int(Command.TLS1),
                                                         int(Command.TRS1), RESCUE}
    assert len(runs) > 400 and len(spins) > 400
    assert 0.85 * RUN_SECONDS < np.mean(runs) < 1.15 * RUN_SECONDS
    assert TURN_SECONDS[0] - 0.005 <= min(spins) and max(spins) <= TURN_SECONDS[1] + 0.005
    assert 0.5 < np.mean(spins) < 0.6
    assert 0.4 < lefts / len(spins) < 0.6


def test_the_random_walk_never_asks_the_network_and_one_seed_fixes_it():
    arena = load_arena("complex")
    rng = np.random.default_rng(8)
    seasons = []
    for tables in (random_tables(rng, 6), random_tables(rng, 6)):
        world = BatchWorld(arena, EXP1, seed=2, sensors=SensorModel(noise_sd=0.005))
        world.configure(tables, walkers=True)
        seasons.append(world.working_season(20.0))
    np.testing.assert_array_equal(seasons[0].distance, seasons[1].distance)
    np.testing.assert_array_equal(seasons[0].command_steps, seasons[1].command_steps)
    steps = seasons[0].command_steps[0]
    used = {COMMAND_NAMES[c] for c in np.flatnonzero(steps.sum(axis=0))}
    assert used <= {"FF", "TLS1", "TRS1", "RESCUE"} and "FF" in used


def test_the_random_walk_has_no_robot_process(tmp_path):
    config = load_config("reference-walk")
    with pytest.raises(ProcessError, match="one process only"):
        run_processes(config, tmp_path / "walk")
    assert not (tmp_path / "walk").exists()
