"""Any config the validation accepts runs: hypothesis draws configs over the whole schema,
and each runs one short generation through the command line, ending either with exit 0
and its records, or (when the arena has no room for the team) with exit 2 and one line;
never a traceback."""

from __future__ import annotations

import itertools

import tomli_w
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from embevo.experiment.config import ConfigError, parse_config
from embevo.fitness import FITNESS_PRESETS
from embevo.monitor.store import STORE_NAME, Store
from embevo.selection import STRATEGIES
from embevo.world.body import RANGE_SETTINGS
from tests.kits.commands import embevo

COUNTER = itertools.count()


@st.composite
def configs(draw) -> dict:
    replicates = draw(st.integers(1, 3))
    robots = draw(st.integers(2, 16))
    dead = draw(st.lists(st.integers(1, robots), max_size=3, unique=True))
    step = draw(st.sampled_from([0.005, 0.01, 0.02, 0.05]))
    unit = st.floats(0.0, 1.0, allow_nan=False)
    return {
        "experiment": {"name": "drawn", "seed": draw(st.integers(0, 2**32)),
                       "generations": 1, "replicates": replicates},
        "population": {"robots": robots,
                       "init": draw(st.sampled_from(["random", "hand-designed"]))},
        "network": {"groups": draw(st.integers(2, 7)), "neurons": draw(st.integers(1, 12)),
                    "inputs": draw(st.integers(1, 14))},
        "evolution": {
            "regions": draw(st.lists(st.sampled_from(["sensors", "speeds", "network"]),
                                     min_size=1, max_size=3, unique=True)),
            "selection": draw(st.sampled_from(sorted(STRATEGIES))),
            "window": draw(st.integers(1, 5)), "tournament_size": draw(st.integers(1, 5)),
            "mutation_rate": draw(unit), "back_mutation": draw(st.booleans())},
        "season": {"seconds": draw(st.integers(1, 40)) * step * 5, "step": step},
        "fitness": {"rules": draw(st.sampled_from(sorted(FITNESS_PRESETS)))},
        "world": {"arena": draw(st.sampled_from(["simple", "complex"])),
                  "range": draw(st.sampled_from(sorted(RANGE_SETTINGS))),
                  "noise_sd": draw(st.floats(0.0, 0.1)), "false_rate": draw(unit)},
        "radio": {"bit_rate": draw(st.floats(300.0, 1e6)), "loss": draw(unit),
                  "corruption": draw(unit), "duplication": draw(unit)},
        "faults": {"dead": [{"robot": r, "generation": 0} for r in dead]},
        "record": {"trajectory_every": draw(st.integers(1, 50)),
                   "trajectory_replicates": draw(st.lists(st.integers(0, replicates - 1),
                                                          max_size=2, unique=True))},
    }


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=configs())
def test_every_valid_config_runs_a_generation_without_a_traceback(tmp_path, data):
    try:
        parse_config(data)
    except ConfigError:
        assume(False)
    n = next(COUNTER)
    path = tmp_path / f"drawn-{n}.toml"
    path.write_text(tomli_w.dumps(data))
    out = tmp_path / f"out-{n}"
    outcome = embevo("run", path, "--out", out)
    assert "Traceback" not in outcome.err + outcome.out
    if outcome.code == 2:
        assert len(outcome.err_lines) == 1 and "no room" in outcome.err, outcome.err
        return
    assert outcome.code == 0, outcome.err
    store = Store.open_readonly(out / STORE_NAME)
    rows = store.robot_rows()
    store.close()
    robots, replicates = data["population"]["robots"], data["experiment"]["replicates"]
    assert len(rows) == robots * replicates
    dead = {d["robot"] for d in data["faults"]["dead"]}
    assert {r[2] for r in rows if r[5] == "dead"} == dead
