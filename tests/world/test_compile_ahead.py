"""Compiling ahead: the second process leaves in numba's cache exactly what the arena
season would compile for its late pieces, and starts only when it can help."""

import os
import subprocess
import sys

import pytest

from embevo.world import compile_ahead
from embevo.world.compile_ahead import start_compiling_ahead

LATE = ("resolve_contacts", "end_of_step", "fits_in_circle", "enclosing_radius",
        "_circle_through", "wheel_speeds", "integrate_facing", "sector_of", "rescue_plan")

FIRST_SEASON = """
from numba.core import event
import embevo.world.season as season

season.start_compiling_ahead = lambda: None
compiled = []

class Compiles(event.Listener):
    def on_start(self, e):
        compiled.append(e.data["dispatcher"].py_func.__qualname__)

    def on_end(self, e):
        pass

event.register("numba:compile", Compiles())
from embevo.fitness import rules_named
from embevo.world import BatchWorld, load_arena

BatchWorld(load_arena("complex"), rules_named("chapter-exp1"), arenas=2, robots=6,
           seed=3).working_season(0.5)
print(" ".join(compiled))
"""


def python(code: str, cache, **environ: str) -> subprocess.CompletedProcess:
    """`code` in a new Python process with numba's cache in `cache`."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), **environ}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture
def once_again():
    start_compiling_ahead.cache_clear()
    yield
    start_compiling_ahead.cache_clear()


def test_the_season_finds_every_late_piece_in_the_cache(tmp_path):
    """After the second process, a season in a fresh process (compiling nothing ahead
    itself) compiles none of the late pieces: they were compiled for the very types the
    season calls them with. The season's other pieces it still compiles."""
    ahead = python("from embevo.world.compile_ahead import main; main()", tmp_path)
    assert ahead.returncode == 0, ahead.stderr
    season = python(FIRST_SEASON, tmp_path)
    assert season.returncode == 0, season.stderr
    compiled = season.stdout.split()
    assert "_arena_season" in compiled and "_module_code" in compiled
    again = set(LATE) & set(compiled)
    assert not again, f"compiled again by the season: {sorted(again)}"


def test_without_the_second_process_the_season_compiles_the_late_pieces(tmp_path):
    """The check above can fail: on an empty cache the season compiles them all."""
    season = python(FIRST_SEASON, tmp_path)
    assert season.returncode == 0, season.stderr
    assert set(LATE) <= set(season.stdout.split())


def test_it_starts_once_on_a_cold_cache(tmp_path, monkeypatch, once_again):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    helper = start_compiling_ahead()
    assert helper is not None
    assert start_compiling_ahead() is helper
    assert helper.wait(timeout=600) == 0
    assert any(tmp_path.rglob("contacts.resolve_contacts-*.nbi"))


def test_it_does_not_start_when_the_season_is_cached(tmp_path, monkeypatch, once_again):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    (tmp_path / "world_0123").mkdir()
    (tmp_path / "world_0123" / "season._arena_season-48.py311.nbi").write_bytes(b"")
    assert start_compiling_ahead() is None


def test_it_does_not_start_on_one_core(tmp_path, monkeypatch, once_again):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compile_ahead.os, "cpu_count", lambda: 1)
    assert start_compiling_ahead() is None


def test_a_second_process_that_cannot_start_is_left_out(tmp_path, monkeypatch,
                                                             once_again):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compile_ahead.sys, "executable", str(tmp_path / "no-python"))
    assert start_compiling_ahead() is None


def test_a_season_without_numbas_jit_starts_nothing(tmp_path):
    """NUMBA_DISABLE_JIT=1 (to step through the kernels in a debugger): the season runs as
    Python, and no second process is started."""
    code = ("from embevo.fitness import rules_named\n"
            "from embevo.world import BatchWorld, load_arena\n"
            "from embevo.world.compile_ahead import start_compiling_ahead\n"
            "world = BatchWorld(load_arena('simple'), rules_named('chapter-exp1'), arenas=1)\n"
            "print(world.working_season(0.05).fitness.shape,\n"
            "      start_compiling_ahead.cache_info().currsize)\n")
    done = python(code, tmp_path, NUMBA_DISABLE_JIT="1", PYTHONWARNINGS="ignore")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["(1,", "6)", "0"]
