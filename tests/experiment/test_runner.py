import signal
import subprocess
import sys

import numpy as np
import pytest

from embevo.experiment.config import load_config, parse_config, preset_files
from embevo.experiment.runner import Run, RunError
from embevo.experiment.runs import start_run
from tests.kits.commands import generations_done, run_in_background
from tests.kits.runs import records, run_to_end


def small(name="exp3", **experiment):
    data = load_config(name).model_dump(mode="json")
    data["experiment"].update({"generations": 6, **experiment})
    data["season"]["seconds"] = 20.0
    return parse_config(data)


@pytest.mark.parametrize("name", sorted(preset_files()))
def test_every_preset_runs(tmp_path, name):
    data = load_config(name).model_dump(mode="json")
    data["experiment"]["generations"] = 2
    data["experiment"]["replicates"] = min(3, data["experiment"]["replicates"])
    data["season"]["seconds"] = 5.0
    config = parse_config(data)
    run = start_run(config, tmp_path)
    run.run()
    rows = run.store.robot_rows()
    run.close()
    assert len(rows) == 2 * config.individuals * data["experiment"]["replicates"]
    assert {row[5] for row in rows} <= {"survive", "mate", "copy", "keep", "dead"}


def test_a_dead_robot_is_survived(tmp_path):
    data = load_config("faults").model_dump(mode="json")
    data["experiment"]["generations"] = 6
    data["faults"]["dead"] = [{"robot": 1, "generation": 2}]
    data["radio"].update(loss=0.0, corruption=0.0, duplication=0.0)
    run = Run.start(parse_config(data), tmp_path)
    run.run()
    roles = {(g, robot): role for _, g, robot, _, _, role, *_ in run.store.robot_rows()}
    stops = [row for row in run.store.frame_rows() if row[5] == "STOP"]
    run.close()
    assert all(roles[(g, 1)] == "dead" for g in range(2, 6))
    assert roles[(1, 1)] != "dead"
    assert all(roles[(2, r)] == "keep" for r in range(2, 7))      # robot 1 was expected
    assert any(roles[(g, r)] == "mate" for g in (3, 4, 5) for r in range(2, 7))
    assert {row[4] for row in stops if row[1] >= 2} == {2}          # robot 2 keeps the time


def test_same_seed_same_records(tmp_path):
    config = small(replicates=2)
    run_to_end(config, tmp_path / "a")
    run_to_end(config, tmp_path / "b")
    a, b = records(tmp_path / "a"), records(tmp_path / "b")
    assert len(a[0]) == 6 * 6 * 2 and len(a[1]) > 6 * 14
    assert a == b
    run_to_end(small(replicates=2, seed=2), tmp_path / "c")
    assert records(tmp_path / "c")[0] != a[0]


def test_replicate_b_does_not_depend_on_how_many_run(tmp_path):
    one = Run.start(small(replicates=1), tmp_path / "one")
    three = Run.start(small(replicates=3), tmp_path / "three")
    for run in (one, three):
        run.run()
    assert one.store.robot_rows(0) == three.store.robot_rows(0)
    for run in (one, three):
        run.close()


def test_the_records_do_not_depend_on_how_many_threads_run_the_arenas(tmp_path):
    """Arenas run in runs of consecutive arenas, one run per thread: on one thread or two
    the records of a run of five replicates are the same."""
    import numba

    config = small(replicates=5)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        run_to_end(config, tmp_path / "one")
        numba.set_num_threads(2)
        run_to_end(config, tmp_path / "two")
    finally:
        numba.set_num_threads(threads)
    assert records(tmp_path / "one") == records(tmp_path / "two")


def test_resume_in_process_after_any_generation_matches(tmp_path):
    config = small()
    run_to_end(config, tmp_path / "whole")
    run = Run.start(config, tmp_path / "split")
    for _ in range(3):
        run.step()
    run.close()
    resumed = Run.resume(tmp_path / "split")
    assert resumed.generation == 3
    resumed.run()
    resumed.close()
    assert records(tmp_path / "split") == records(tmp_path / "whole")


def test_resuming_a_finished_or_missing_run(tmp_path):
    with pytest.raises(RunError, match="holds no run"):
        Run.resume(tmp_path)
    config = small(generations=1)
    run_to_end(config, tmp_path / "done")
    assert Run.resume(tmp_path / "done").finished


def test_sigkill_at_a_random_generation_then_resume_gives_the_same_records(tmp_path):
    config_file = tmp_path / "exp.toml"
    config_file.write_text(
        '[experiment]\nname = "killed"\nseed = 4\ngenerations = 40\n'
        '[evolution]\nselection = "inheritance"\nback_mutation = true\n')
    whole = tmp_path / "whole"
    run_to_end(load_config(config_file), whole)
    kill_after = int(np.random.default_rng(12).integers(3, 30))
    out = tmp_path / "killed"
    process = run_in_background(config_file, out, kill_after)
    process.send_signal(signal.SIGKILL)
    process.wait()
    killed_at = generations_done(out)
    assert kill_after <= killed_at < 40, "the run finished before it could be killed"
    subprocess.run([sys.executable, "-m", "embevo", "resume", str(out)], check=True,
                   capture_output=True)
    assert records(out) == records(whole)
