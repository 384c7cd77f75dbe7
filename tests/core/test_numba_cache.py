import os
import subprocess
import sys
from pathlib import Path

from embevo import _numba_cache


def test_the_cache_folder_follows_the_source(tmp_path, monkeypatch):
    (tmp_path / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(_numba_cache, "PACKAGE", tmp_path)
    environ = {"XDG_CACHE_HOME": str(tmp_path / "cache")}
    first = _numba_cache.cache_dir(environ)
    assert first.parent == tmp_path / "cache" / "embevo"
    (tmp_path / "a.py").write_text("x = 2\n")
    assert _numba_cache.cache_dir(environ) != first


def test_an_explicit_numba_cache_dir_is_respected(tmp_path):
    assert _numba_cache.cache_dir({"NUMBA_CACHE_DIR": str(tmp_path)}) == Path(tmp_path)


def test_an_unwritable_cache_location_falls_back_with_one_warning(tmp_path):
    """XDG_CACHE_HOME under a file: the cache cannot be made there. embevo still compiles
    and runs a kernel, with one warning line, and leaves no cache behind."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(blocker / "cache")
    code = ("import numpy as np; from embevo.ramnet import NetworkSpec, compile_tables, "
            "connectivity_matrix; spec = NetworkSpec(7, 7, 2); "
            "c = connectivity_matrix(spec, np.random.default_rng(0)); "
            "t = compile_tables(spec, c, np.zeros(spec.total_bits, np.uint8)); "
            "print(int(t.max()))")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "0"
    warnings = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(warnings) == 1 and warnings[0].startswith("warning: cannot write the numba cache")


def test_an_unwritable_explicit_cache_dir_falls_back_too(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(blocker / "numba")}
    done = subprocess.run([sys.executable, "-c", "import embevo, os; "
                           "print(os.environ['NUMBA_CACHE_DIR'])"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "embevo-numba-" in done.stdout and "warning" in done.stderr


def test_the_run_knows_whether_the_season_still_has_to_compile(tmp_path):
    """`embevo run` says that the first season waits for numba when the cache for this
    source does not hold the season yet; after one season it does."""
    from embevo.fitness import rules_named
    from embevo.world import BatchWorld, load_arena

    assert not _numba_cache.season_compiled({"NUMBA_CACHE_DIR": str(tmp_path)})
    BatchWorld(load_arena("simple"), rules_named("chapter-exp1"), arenas=1).working_season(0.05)
    assert _numba_cache.season_compiled(dict(os.environ))


def test_two_installs_of_the_same_source_never_share_a_cache_folder(tmp_path, monkeypatch):
    """numba keys its index files by the source file's path: another install's files in
    our folder would have the same names and pass for a warm cache (the compile notice
    then did not fire on a fresh wheel install). Each install has a folder of its own."""
    environ = {"XDG_CACHE_HOME": str(tmp_path / "cache")}
    folders = []
    for place in ("site-packages", "checkout"):
        package = tmp_path / place / "embevo"
        package.mkdir(parents=True)
        (package / "a.py").write_text("x = 1\n")
        monkeypatch.setattr(_numba_cache, "PACKAGE", package)
        folders.append(_numba_cache.cache_dir(environ))
    assert folders[0] != folders[1]
    (folders[0] / "world").mkdir(parents=True)  # the other install compiled its season
    (folders[0] / "world" / "season._arena_season-120.py311.nbi").write_bytes(b"other")
    assert not _numba_cache.season_compiled(environ)  # ours (the checkout's) has not
