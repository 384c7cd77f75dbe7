"""The package installed from its wheel works outside the checkout: presets and arenas
ship inside it.

The wheel goes into a new virtual environment in a temporary folder. So that the test
needs no download, that environment sees the test environment's third-party packages
through a path file; embevo itself comes only from the wheel (checked)."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def run(command: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, (command, done.stdout, done.stderr)
    return done.stdout + done.stderr


def test_the_wheel_installed_elsewhere_lists_and_runs_the_presets(tmp_path):
    wheels = tmp_path / "wheels"
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
         "--wheel-dir", str(wheels), str(REPO)], cwd=tmp_path)
    (wheel,) = wheels.glob("embevo-*.whl")
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", str(venv)], cwd=tmp_path)
    python = venv / "bin" / "python"
    run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel)],
        cwd=tmp_path)
    site = run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
               cwd=tmp_path).strip()
    (Path(site) / "shared-test-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    where = run([str(python), "-c", "import embevo; print(embevo.__file__)"], cwd=work, env=env)
    assert where.strip().startswith(site), where
    embevo = str(venv / "bin" / "embevo")
    listed = run([embevo, "experiments"], cwd=work, env=env)
    names = [line.split()[0] for line in listed.splitlines() if line.strip()]
    assert {"exp1", "exp1-hand", "exp2", "exp2-hand", "exp3", "morphology", "faults"} <= set(names)
    assert "broken" not in listed
    assert "complex" in run([embevo, "arenas"], cwd=work, env=env)
    run([embevo, "run", "exp3", "--generations", "2"], cwd=work, env=env)
    out = work / "results" / "exp3"
    for name in ("records.sqlite", "config.toml", "arena.toml", "run.json",
                 "figures/fitness-robots.png"):
        assert (out / name).is_file(), name
    assert '"git_commit": null' in (out / "run.json").read_text()
    exported = run([embevo, "firmware", str(out), "--robot", "1", "--out", "fw", "--check"],
                   cwd=work, env=env)
    assert "all give embevo's command" in exported
    assert {"embevo_controller.c", "main.c", "Makefile"} <= {p.name for p in
                                                             (work / "fw").iterdir()}
