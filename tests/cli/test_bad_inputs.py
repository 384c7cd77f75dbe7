"""The README's promise, over a corpus of bad inputs: every config, arena, command line and
damaged store that cannot be used is refused with exit code 2 and one line naming what is
wrong, with no traceback, and nothing on disk is written or changed (an existing run under
`--force` included)."""

from __future__ import annotations

import json
import pickle
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from embevo.experiment.checkpoint import FORMAT
from embevo.monitor.store import STORE_NAME
from tests.kits.commands import assert_refused, embevo, snapshot
from tests.kits.damage import overwrite_pages, root_pages

SMALL = ('[experiment]\nname = "small"\ngenerations = 2\n'
         '[season]\nseconds = 5.0\n')


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A finished two-generation run, closed cleanly; cases work on copies of it."""
    folder = tmp_path_factory.mktemp("finished")
    (folder / "small.toml").write_text(SMALL)
    outcome = embevo("run", folder / "small.toml", "--out", folder / "run")
    assert outcome.code == 0, outcome.err
    return folder / "run"


def copy_run(finished_run: Path, where: Path) -> Path:
    target = where / "existing"
    shutil.copytree(finished_run, target)
    return target


# -- configs -------------------------------------------------------------------------

BAD_VALUES = [
    ("experiment", "generations", "true"), ("experiment", "generations", '"abc"'),
    ("experiment", "generations", "1.5"), ("experiment", "generations", "0"),
    ("experiment", "generations", "100001"), ("experiment", "replicates", "0"),
    ("experiment", "replicates", "2000"), ("experiment", "seed", "-1"),
    ("experiment", "seed", "true"), ("experiment", "name", '""'),
    ("experiment", "name", '"../../elsewhere"'), ("experiment", "name", "[1, 2]"),
    ("population", "robots", "1"), ("population", "robots", "256"),
    ("population", "init", '"clever"'), ("network", "groups", "1"),
    ("network", "groups", "8"), ("network", "neurons", "0"), ("network", "neurons", "256"),
    ("network", "inputs", "0"), ("network", "inputs", "17"), ("network", "inputs", "11"),
    ("evolution", "regions", "[]"), ("evolution", "regions", '["brain"]'),
    ("evolution", "selection", '"lottery"'), ("evolution", "window", "0"),
    ("evolution", "tournament_size", "0"), ("evolution", "mutation_rate", "1.5"),
    ("evolution", "mutation_rate", "-0.1"), ("evolution", "mutation_rate", "nan"),
    ("evolution", "back_mutation", '"yes"'), ("season", "seconds", "0"),
    ("season", "seconds", "-1.0"), ("season", "seconds", "inf"), ("season", "step", "0"),
    ("season", "step", "0.007"), ("season", "step", "0.5"), ("fitness", "rules", '"kind"'),
    ("world", "arena", '"nowhere"'), ("world", "arena", '"missing.toml"'),
    ("world", "arena", "1"), ("world", "range", '"far"'), ("world", "noise_sd", "-1.0"),
    ("world", "noise_sd", "1.0"), ("world", "false_rate", "2.0"),
    ("radio", "bit_rate", "inf"), ("radio", "bit_rate", "0"), ("radio", "bit_rate", "nan"),
    ("radio", "bit_rate", "true"), ("radio", "loss", "2.0"), ("radio", "corruption", "-1.0"),
    ("radio", "duplication", "1.5"), ("record", "trajectory_every", "0"),
    ("record", "trajectory_replicates", "[1]"), ("record", "trajectory_replicates", "[-1]"),
    ("record", "trajectory_replicates", '"all"'),
    ("population", "controller", '"joystick"'), ("population", "init", '"always-TLS9"'),
    ("fitness", "turn_commands", '["SPIN"]'), ("fitness", "turn_seconds", "-1.0"),
    ("fitness", "turn_penalty", "1.5"), ("fitness", "cruise_reward", "true"),
    ("navigation", "coverage", "1.5"), ("navigation", "loop_share", "-0.1"),
    ("navigation", "joint_coverage", "nan"), ("navigation", "collisions_per_minute", "-2.0"),
    ("navigation", "metres_per_minute", '"fast"'), ("navigation", "speed", "3.0"),
    ("fitness", "initial", "9223372036854775807"),
    ("fitness", "collision_penalty", "-9223372036854775808"),
    ("fitness", "clear_second_reward", "4611686018427387904"),
    ("fitness", "initial", "99999999999999999999"), ("fitness", "turn_penalty", "1000001"),
    ("fitness", "cruise_reward", "1.5"),
]

CONFIGS: dict[str, str | bytes] = {
    f"{section}.{key}={value}": f"[{section}]\n{key} = {value}\n"
    for section, key, value in BAD_VALUES
}
CONFIGS.update({
    "unknown-section": "[experimnt]\nname = 'x'\n",
    "unknown-key": "[evolution]\nmutaton_rate = 0.01\n",
    "section-not-a-table": "experiment = 3\n",
    "dead-robot-beyond-team": "[[faults.dead]]\nrobot = 7\n",
    "dead-robot-zero": "[[faults.dead]]\nrobot = 0\n",
    "dead-not-a-list": "[faults]\ndead = 'robot 1'\n",
    "network-cannot-read-every-sensor": "[network]\nneurons = 1\ninputs = 1\n",
    "hand-designed-with-3-groups": "[population]\ninit = 'hand-designed'\n"
                                   "[network]\ngroups = 3\n",
    "observer-windows-too-large": "[experiment]\nreplicates = 1024\n[season]\n"
                                  "seconds = 1.0\nstep = 0.0001\n",
    "always-trl-with-5-groups": "[population]\ninit = 'always-TRL'\n[network]\ngroups = 5\n",
    "season-too-long-for-memory": "[season]\nseconds = 3600.0\nstep = 1e-7\n",
    "seconds-not-whole-steps": "[season]\nseconds = 60.005\nstep = 0.01\n",
    "trajectories-too-large": "[experiment]\nreplicates = 64\n[season]\nseconds = 10000.0\n"
                              "[record]\ntrajectory_every = 1\ntrajectory_replicates = "
                              f"{list(range(64))}\n",
    "bad-toml": "[experiment\nname = 'x'\n",
    "duplicate-key": "[experiment]\nseed = 1\nseed = 2\n",
    "not-utf8": b"[experiment]\nname = '\xff\xfe'\n",
    "binary": bytes(np.random.default_rng(3).integers(0, 256, 4000, dtype=np.uint8)),
    "deep-nesting-array": "a = " + "[" * 5000 + "]" * 5000 + "\n",
    "deep-nesting-table": "a = " + "{b = " * 2000 + "1" + "}" * 2000 + "\n",
    "too-large-file": "# " + "x" * (5 * 1024 * 1024) + "\n",
    "fitness-beyond-a-mating-call": "[fitness]\ncollision_penalty = 1000000\n"
                                    "[season]\nseconds = 10000.0\n",
})


def _write(path: Path, content: str | bytes) -> None:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)


@pytest.mark.parametrize("content", CONFIGS.values(), ids=CONFIGS.keys())
def test_a_bad_config_is_refused_and_an_existing_run_is_untouched(
        tmp_path, finished_run, content):
    _write(tmp_path / "bad.toml", content)
    existing = copy_run(finished_run, tmp_path)
    before = snapshot(tmp_path)
    assert_refused(embevo("run", tmp_path / "bad.toml", "--out", existing, "--force"))
    assert_refused(embevo("run", tmp_path / "bad.toml", "--out", tmp_path / "new"))
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("as_base", [False, True])
def test_a_huge_sparse_config_is_refused_unread(tmp_path, as_base):
    """A 7 GB file (sparse: no disk used) as the config or as its `extends` base, under a
    2 GB memory cap: refused from its first 4 MiB, never read whole."""
    import resource
    import subprocess
    import sys

    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as file:
        file.truncate(7 * 1024**3)
    config = huge
    if as_base:
        config = tmp_path / "child.toml"
        config.write_text(f'extends = "{huge}"\n')

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (3 * 1024**3, 3 * 1024**3))

    done = subprocess.run([sys.executable, "-m", "embevo", "run", str(config), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True,
                          timeout=300, preexec_fn=cap)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "more than 4194304 bytes" in lines[0]
    assert not (tmp_path / "out").exists()


def test_the_corpus_of_configs_is_large():
    assert len(CONFIGS) >= 70


# -- arenas --------------------------------------------------------------------------

ARENA_HEAD = 'name = "bad"\n'
ARENAS: dict[str, str | bytes] = {
    "width-inf": ARENA_HEAD + "width = inf\n",
    "width-nan": ARENA_HEAD + "width = nan\n",
    "width-zero": ARENA_HEAD + "width = 0.0\n",
    "width-negative": ARENA_HEAD + "width = -2.5\n",
    "width-huge": ARENA_HEAD + "width = 1e6\n",
    "height-inf": ARENA_HEAD + "height = inf\n",
    "width-bool": ARENA_HEAD + "width = true\n",
    "width-string": ARENA_HEAD + "width = '2.5'\n",
    "no-name": "width = 2.5\n",
    "name-number": "name = 5\n",
    "unknown-key": ARENA_HEAD + "colour = 'red'\n",
    "walls-not-a-list": ARENA_HEAD + "walls = 'x'\n",
    "wall-outside": ARENA_HEAD + "[[walls]]\nstart = [0.5, 0.5]\nend = [3.0, 0.5]\n",
    "wall-zero-length": ARENA_HEAD + "[[walls]]\nstart = [0.5, 0.5]\nend = [0.5, 0.5]\n",
    "wall-nan": ARENA_HEAD + "[[walls]]\nstart = [nan, 0.5]\nend = [1.0, 0.5]\n",
    "wall-one-coordinate": ARENA_HEAD + "[[walls]]\nstart = [0.5]\nend = [1.0, 0.5]\n",
    "wall-three-coordinates": ARENA_HEAD + "[[walls]]\nstart = [0.5, 0.5, 1]\nend = [1, 1]\n",
    "box-centre-inf": ARENA_HEAD + "[[boxes]]\ncentre = [inf, 1.0]\nsize = [0.2, 0.2]\n",
    "box-size-negative": ARENA_HEAD + "[[boxes]]\ncentre = [1.0, 1.0]\nsize = [-0.2, 0.2]\n",
    "box-angle-nan": ARENA_HEAD + "[[boxes]]\ncentre = [1.0, 1.0]\nsize = [0.2, 0.2]\n"
                                  "angle = nan\n",
    "box-outside": ARENA_HEAD + "[[boxes]]\ncentre = [2.45, 1.0]\nsize = [0.3, 0.2]\n",
    "cylinder-radius-zero": ARENA_HEAD + "[[cylinders]]\ncentre = [1.0, 1.0]\nradius = 0.0\n",
    "cylinder-radius-inf": ARENA_HEAD + "[[cylinders]]\ncentre = [1.0, 1.0]\nradius = inf\n",
    "cylinder-outside": ARENA_HEAD + "[[cylinders]]\ncentre = [0.05, 1.0]\nradius = 0.1\n",
    "too-many-obstacles": ARENA_HEAD + "width = 160.0\nheight = 160.0\n" + "".join(
        f"[[cylinders]]\ncentre = [{1 + (i % 158)}.0, {1 + 0.5 * (i // 158)}]\nradius = 0.1\n"
        for i in range(25001)),
    "no-room-small": ARENA_HEAD + "width = 0.4\nheight = 0.4\n",
    "no-room-crowded": ARENA_HEAD + "".join(
        f"[[boxes]]\ncentre = [{0.25 + 0.5 * (i % 5)}, {0.25 + 0.5 * (i // 5)}]\n"
        "size = [0.45, 0.45]\n" for i in range(25)),
    "bad-toml": ARENA_HEAD + "[[walls]\n",
    "not-utf8": b'name = "\xc3\x28"\n',
    "binary": bytes(np.random.default_rng(4).integers(0, 256, 3000, dtype=np.uint8)),
    "deep-nesting": ARENA_HEAD + "walls = " + "[" * 3000 + "]" * 3000 + "\n",
    "nested-500": ARENA_HEAD + "walls = " + "[" * 500 + "]" * 500 + "\n",
}


@pytest.mark.parametrize("content", ARENAS.values(), ids=ARENAS.keys())
def test_a_bad_arena_is_refused_and_an_existing_run_is_untouched(
        tmp_path, finished_run, content):
    (tmp_path / "conf").mkdir()
    _write(tmp_path / "conf" / "arena.toml", content)
    (tmp_path / "conf" / "exp.toml").write_text(SMALL + '[world]\narena = "arena.toml"\n')
    existing = copy_run(finished_run, tmp_path)
    before = snapshot(tmp_path)
    assert_refused(embevo("run", tmp_path / "conf" / "exp.toml", "--out", existing, "--force"),
                   contains="arena.toml")
    assert snapshot(tmp_path) == before


# -- command lines -------------------------------------------------------------------

COMMAND_LINES = [
    "run exp1 --generations abc", "run exp1 --generations 0", "run exp1 --generations -3",
    "run exp1 --generations 100001", "run exp1 --replicates 0", "run exp1 --replicates x",
    "run exp1 --replicates 5000", "run exp1 --seed -1", "run exp1 --seed 1.5",
    "run exp1 --frobnicate", "frobnicate", "run", "run exp1 --out ''",
    "run exp1 --out {file}", "run exp1 --out {file}/sub", "run exp1 --out {run}",
    "run exp9", "run {tmp}/missing.toml", "run {tmp}", "run {tmp}/folder.toml",
    "animate {run} --generation 1 --speed 0", "animate {run} --generation 1 --speed -2",
    "animate {run} --generation 0", "animate {run} --generation 99", "animate {run}",
    "animate {run} --generation 1 --replicate 5", "animate {run} --generation x",
    "animate {run} --generation 1 --figures {file}", "report {tmp}/empty",
    "plot {tmp}/nowhere", "resume {tmp}/nowhere", "resume {file}", "report",
    "report {run} --threshold abc", "plot {run} --figures {file}", "resume {run} --force",
    "report {tmp}/empty {run}", "animate {tmp}/empty --generation 1",
]


@pytest.mark.parametrize("line", COMMAND_LINES)
def test_a_bad_command_line_is_refused(tmp_path, finished_run, monkeypatch, line):
    monkeypatch.chdir(tmp_path)
    run = copy_run(finished_run, tmp_path)
    (tmp_path / "empty").mkdir()
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "a-file").write_text("not a folder\n")
    words = [w.format(run=run, tmp=tmp_path, file=tmp_path / "a-file") for w in line.split()]
    words = ["" if w == "''" else w for w in words]
    before = snapshot(tmp_path)
    assert_refused(embevo(*words))
    assert snapshot(tmp_path) == before


# -- damaged stores ------------------------------------------------------------------

def _set(path: Path, sql: str, *args: object) -> None:
    db = sqlite3.connect(path)
    with db:
        db.execute(sql, args)
    db.execute("PRAGMA journal_mode=DELETE")
    db.close()


def _fresh_sqlite(path: Path, schema: str) -> None:
    path.unlink()
    db = sqlite3.connect(path)
    db.executescript(schema)
    db.close()


def _npz(**arrays: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


DAMAGES = {
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 3]),
    "zero-length": lambda p: p.write_bytes(b""),
    "garbage": lambda p: p.write_bytes(bytes(np.random.default_rng(6).integers(
        0, 256, p.stat().st_size, dtype=np.uint8))),
    "header-zeroed": lambda p: p.write_bytes(bytes(100) + p.read_bytes()[100:]),
    "corrupted-pages": lambda p: overwrite_pages(p, root_pages(p, ("robots", "trajectories"))),
    "not-embevo": lambda p: _fresh_sqlite(p, "CREATE TABLE notes (x);"),
    "no-meta": lambda p: _set(p, "DELETE FROM meta"),
    "meta-not-json": lambda p: _set(p, "UPDATE meta SET value = '{oops' WHERE key = 'config'"),
    "stored-config-invalid": lambda p: _set(
        p, "UPDATE meta SET value = ? WHERE key = 'config'",
        json.dumps({"experiment": {"generations": "many"}})),
    "tables-missing": lambda p: _set(p, "DROP TABLE frames"),
}
READERS = ["report {run}", "plot {run}", "animate {run} --generation 1"]
CHECKPOINT_DAMAGES = {
    "pickle": lambda p: _set(p, "UPDATE checkpoint SET state = ?",
                             pickle.dumps({"world": {}, "replicates": []})),
    "garbage": lambda p: _set(p, "UPDATE checkpoint SET state = ?", b"\x00" * 100),
    "other-format": lambda p: _set(p, "UPDATE checkpoint SET state = ?", _npz(
        state=np.frombuffer(json.dumps({"format": FORMAT + 98}).encode(), np.uint8))),
    "incomplete": lambda p: _set(p, "UPDATE checkpoint SET state = ?", _npz(
        state=np.frombuffer(json.dumps({"format": FORMAT}).encode(), np.uint8))),
    "wrong-shapes": lambda p: _set(p, "UPDATE checkpoint SET state = ?", _npz(
        **{"world/pose": np.zeros((1, 2, 3)), "world/status": np.zeros(3),
           "world/clock": np.zeros(1)},
        state=np.frombuffer(json.dumps({"format": FORMAT, "world": ["clock", "pose", "status"],
                                        "replicates": [{"medium": {}, "robots": []}]}).encode(),
                            np.uint8))),
}


@pytest.mark.parametrize("command", ["resume {run}", *READERS])
@pytest.mark.parametrize("damage", DAMAGES.values(), ids=DAMAGES.keys())
def test_every_command_refuses_a_damaged_store(tmp_path, finished_run, damage, command):
    run = copy_run(finished_run, tmp_path)
    damage(run / STORE_NAME)
    before = snapshot(tmp_path)
    assert_refused(embevo(*command.format(run=run).split()))
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("damage", CHECKPOINT_DAMAGES.values(), ids=CHECKPOINT_DAMAGES.keys())
def test_resume_refuses_a_damaged_or_foreign_checkpoint(tmp_path, finished_run, damage):
    run = copy_run(finished_run, tmp_path)
    _set(run / STORE_NAME, "UPDATE checkpoint SET generation = 1")
    damage(run / STORE_NAME)
    before = snapshot(tmp_path)
    assert_refused(embevo("resume", run), contains="checkpoint")
    assert snapshot(tmp_path) == before


def test_animate_refuses_a_damaged_trajectory(tmp_path, finished_run):
    run = copy_run(finished_run, tmp_path)
    _set(run / STORE_NAME, "UPDATE trajectories SET data = ?", b"PK\x03\x04 not a zip")
    before = snapshot(tmp_path)
    assert_refused(embevo("animate", run, "--generation", "1"), contains="damaged")
    assert snapshot(tmp_path) == before


def test_the_whole_corpus_has_at_least_200_inputs():
    """211 when written: 95 configs, 32 arenas, 38 command lines, 46 damaged stores (the
    sweep's, the dashboard's and the broker's bad inputs are in their own test files)."""
    stores = len(DAMAGES) * (1 + len(READERS)) + len(CHECKPOINT_DAMAGES) + 1
    assert len(CONFIGS) + len(ARENAS) + len(COMMAND_LINES) + stores >= 200


def test_the_largest_arena_the_limits_allow_is_built_and_filled():
    """At the limits (160 m a side, 25,000 obstacles, 64 robots) an arena still builds,
    places its robots and grids itself: the limits refuse only what would not finish."""
    from embevo.world.arena import MAX_OBSTACLES, MAX_SIDE, build_arena
    from embevo.world.grid import build_grid

    half = MAX_OBSTACLES // 2
    layout = {"name": "largest", "width": MAX_SIDE, "height": MAX_SIDE,
              "cylinders": [{"centre": [1 + (i % 131) * 1.2, 1 + (i // 131) * 1.2],
                             "radius": 0.1} for i in range(half)],
              "boxes": [{"centre": [1.6 + (i % 131) * 1.2, 1.6 + (i // 131) * 1.2],
                         "size": [0.3, 0.2], "angle": 10.0} for i in range(half)]}
    arena = build_arena(layout, "largest", robots=64)
    grid = build_grid(arena, 0.36)
    assert grid.nx == grid.ny == 640
    assert len(arena.segments) == 4 + 4 * half and len(arena.discs) == half
