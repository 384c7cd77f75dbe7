import math

import numpy as np
import pytest

from embevo.commands import Command
from embevo.genome import SPEED_LEVEL_VELOCITY
from tests.kits.world import advance, drive, open_arena, world_with

DT, L = 0.01, 0.17
CENTRE = (10.0, 10.0, 0.4)


def test_ff_for_one_second_travels_026_m():
    world = world_with(open_arena(), [CENTRE], Command.FF)
    start = world.pose[0, 0, :2].copy()
    advance(world, 100)
    travelled = np.hypot(*(world.pose[0, 0, :2] - start))
    assert travelled == pytest.approx(0.26, rel=0.01)
    assert world.pose[0, 0, 2] == pytest.approx(0.4)


def test_trs1_one_step_turns_by_2v_dt_over_l():
    world = world_with(open_arena(), [CENTRE], Command.TRS1)
    advance(world, 1)
    assert world.pose[0, 0, 2] == pytest.approx(0.4 - 2 * 0.26 * DT / L)
    assert world.pose[0, 0, :2] == pytest.approx(CENTRE[:2])


@pytest.mark.parametrize("command,sign", [(Command.TRS2, -1), (Command.TLS2, 1)])
def test_txs2_keeps_turning_for_200_ms(command, sign):
    world = world_with(open_arena(), [CENTRE], command)
    advance(world, 1)
    drive(world, Command.FF)
    advance(world, 19)
    turned = world.pose[0, 0, 2] - 0.4
    assert turned == pytest.approx(sign * 20 * 2 * 0.26 * DT / L)
    assert world.pose[0, 0, :2] == pytest.approx(CENTRE[:2])
    advance(world, 1)
    assert world.pose[0, 0, 2] == pytest.approx(0.4 + turned)
    assert not np.allclose(world.pose[0, 0, :2], CENTRE[:2])


def wheel(pose, side):
    x, y, heading = pose
    offset = -math.pi / 2 if side == "right" else math.pi / 2
    return np.array([x + L / 2 * math.cos(heading + offset),
                     y + L / 2 * math.sin(heading + offset)])


@pytest.mark.parametrize("command,braked,sign", [(Command.TRL, "right", -1),
                                                 (Command.TLL, "left", 1)])
def test_long_turns_arc_about_the_braked_wheel(command, braked, sign):
    world = world_with(open_arena(), [CENTRE], command)
    pivot = wheel(world.pose[0, 0], braked)
    advance(world, 50)
    assert wheel(world.pose[0, 0], braked) == pytest.approx(pivot, abs=1e-9)
    assert world.pose[0, 0, 2] - 0.4 == pytest.approx(sign * 50 * 0.26 * DT / L)
    assert np.hypot(*(world.pose[0, 0, :2] - pivot)) == pytest.approx(L / 2)


@pytest.mark.parametrize("level", [1, 3, 5, 8])
def test_lower_speed_levels_move_at_table1_velocities(level):
    world = world_with(open_arena(), [CENTRE], Command.FF)
    world.configure(world.tables, levels=np.array([level, min(level, 6), min(level, 3)]))
    distance = advance(world, 100)
    assert distance[0, 0] == pytest.approx(SPEED_LEVEL_VELOCITY[level], rel=0.01)
