"""The arena as a PettingZoo ParallelEnv and as a Gymnasium vector: PettingZoo's own API
and seed tests, an episode driven by the robots' own networks that records what
`embevo run` records for the same season, and refusals of what is not an action."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from pettingzoo.test import parallel_api_test, parallel_seed_test

from embevo.env.arena_env import ArenaEnv, agent_name
from embevo.env.season import sensor_lines
from embevo.env.vector import ArenaVectorEnv
from embevo.experiment.builders import new_robots
from embevo.experiment.config import load_config, parse_config
from embevo.monitor.store import STORE_NAME, Store
from tests.kits.runs import run_to_end

LINE_WEIGHTS = 1 << np.arange(16)


def short(seconds: float = 2.0, **experiment):
    data = load_config("exp3").model_dump(mode="json")
    data["season"]["seconds"] = seconds
    data["experiment"].update(experiment)
    return parse_config(data)


def code_of(lines: np.ndarray) -> int:
    return int((np.asarray(lines, dtype=np.int64) * LINE_WEIGHTS).sum())


def test_pettingzoos_api_test_passes():
    parallel_api_test(ArenaEnv(short()), num_cycles=250)


def test_pettingzoos_seed_test_passes():
    parallel_seed_test(lambda: ArenaEnv(short()), num_cycles=250)


def test_an_episode_driven_by_the_robots_networks_records_what_embevo_run_does(tmp_path):
    """Same seed: the env's first season, each robot commanded by its own network from
    the lines it observes, gives the fitness, collisions and distance that `embevo run`
    records for generation 1."""
    config = short(5.0, generations=1, seed=31)
    run_to_end(config, tmp_path / "run")
    store = Store.open_readonly(tmp_path / "run" / STORE_NAME)
    recorded = store.query("SELECT fitness, collisions, distance FROM robots WHERE "
                           "replicate = 0 AND generation = 0 ORDER BY robot")
    store.close()
    robots = new_robots(config, 0, [None] * config.population.robots)
    env = ArenaEnv(config)
    observations, _ = env.reset(seed=31, options={
        "enabled": [r.sensor_module.enabled for r in robots],
        "levels": [r.motor_drive.levels for r in robots]})
    rewards = dict.fromkeys(env.possible_agents, 0.0)
    steps = 0
    while env.agents:
        actions = {agent_name(r.robot_id): r.command(code_of(observations[agent_name(
            r.robot_id)])) for r in robots}
        observations, reward, _, truncated, infos = env.step(actions)
        for agent, value in reward.items():
            rewards[agent] += value
        steps += 1
    assert steps == config.season_steps and all(truncated.values())
    got = [(int(rewards[a]) + config.fitness.resolved().initial, infos[a]["collisions"],
            round(infos[a]["distance"], 9)) for a in env.possible_agents]
    assert got == [(f, c, round(d, 9)) for f, c, d in recorded]
    assert [infos[a]["fitness"] for a in env.possible_agents] == [f for f, _, _ in recorded]
    assert sum(c for _, c, _ in recorded) > 0 or sum(d for _, _, d in recorded) > 1.0


def test_each_reset_without_a_seed_is_the_next_replicate():
    env = ArenaEnv(short())
    first, _ = env.reset(seed=5)
    second, _ = env.reset()
    again, _ = env.reset(seed=5)
    assert all(np.array_equal(first[a], again[a]) for a in env.possible_agents)
    vector = ArenaVectorEnv(short(), arenas=2)
    both, _ = vector.reset(seed=5)
    assert np.array_equal(both[:6], np.stack([first[a] for a in env.possible_agents]))
    assert np.array_equal(both[6:], np.stack([second[a] for a in env.possible_agents]))


def test_the_vector_steps_its_arenas_as_the_parallel_env_steps_each(tmp_path):
    """Arena k of the vector is replicate k: stepped with the same commands, the same
    observations, rewards and, at the season's end, the same infos, then a next-step
    autoreset to the following replicates."""
    config = short(1.0)
    vector = ArenaVectorEnv(config, arenas=2)
    assert vector.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    envs = [ArenaEnv(config), ArenaEnv(config)]
    obs, _ = vector.reset(seed=9)
    singles = [envs[0].reset(seed=9)[0], None]
    envs[1].reset(seed=9)
    singles[1] = envs[1].reset()[0]
    rng = np.random.default_rng(3)
    for _ in range(config.season_steps):
        actions = rng.integers(0, 7, vector.num_envs)
        obs, rewards, terminated, truncated, infos = vector.step(actions)
        for k, env in enumerate(envs):
            o, r, _, t, i = env.step({a: int(actions[6 * k + j])
                                      for j, a in enumerate(env.possible_agents)})
            assert np.array_equal(obs[6 * k:6 * k + 6], np.stack(list(o.values())))
            assert np.array_equal(rewards[6 * k:6 * k + 6], list(r.values()))
            assert list(truncated[6 * k:6 * k + 6]) == list(t.values())
    assert truncated.all() and not terminated.any()
    assert list(infos["coverage"][6:]) == [i[a]["coverage"] for a in i]
    assert np.array_equal(infos["collisions"][6:], [i[a]["collisions"] for a in i])
    reset_obs, rewards, terminated, truncated, _ = vector.step(np.zeros(12, dtype=int))
    assert not truncated.any() and not rewards.any()
    third = envs[1].reset()[0]  # replicate 2, what arena 0 moved on to
    assert np.array_equal(reset_obs[:6], np.stack(list(third.values())))


@pytest.mark.parametrize(("actions", "message"), [
    ({"robot_1": 0}, "actions must name every agent"),
    ({f"robot_{i}": 7 for i in range(1, 7)}, "is not a command"),
    ({f"robot_{i}": -1 for i in range(1, 7)}, "is not a command"),
])
def test_what_is_not_an_action_is_refused(actions, message):
    env = ArenaEnv(short())
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(actions)


def test_bodies_of_the_wrong_shape_are_refused():
    env = ArenaEnv(short())
    with pytest.raises(ValueError, match="enabled must be"):
        env.reset(seed=0, options={"enabled": np.ones((3, 8), dtype=bool)})
    with pytest.raises(ValueError, match="levels are speed levels"):
        env.reset(seed=0, options={"levels": np.full((6, 3), 11)})


def test_disabled_sensors_are_not_observed():
    env = ArenaEnv(short())
    enabled = np.zeros((6, 8), dtype=bool)
    observations, _ = env.reset(seed=0, options={"enabled": enabled})
    for _ in range(50):
        observations, *_ = env.step(dict.fromkeys(env.possible_agents, 0))
        assert not any(o.any() for o in observations.values())
    assert sensor_lines(np.array([0b101])).tolist() == [[1, 0, 1] + [0] * 13]
