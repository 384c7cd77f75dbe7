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
