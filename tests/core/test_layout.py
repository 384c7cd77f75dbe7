"""The house rules of the source tree (docs/architecture.md, "Who imports whom"): every
import points down the house, no module outgrows one idea, no function outgrows a
screen. Read from the source with `ast`, so a rule broken anywhere fails here."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "embevo"
MAY_IMPORT = {
    "core": set(),
    "radio": {"core"},
    "firmware": {"core"},
    "robot": {"core", "radio", "firmware"},
    "world": {"core"},
    "monitor": {"core", "world", "radio"},
    "experiment": {"core", "world", "radio", "robot", "monitor", "firmware"},
    "env": {"core", "world", "experiment", "monitor"},
    "cli": {"core", "world", "radio", "robot", "monitor", "experiment", "firmware"},
}
"""Each part of the house and the parts below it that it may import ("core": the pure
modules at the package's top, which import only each other)."""
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
COMPILED = {"kernel", "kernel_part", "njit", "jit"}
"""Decorators of the compiled kernels, whose bodies stay whole for numba (exempt from the
function length)."""


def sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def part_of(path: Path) -> str:
    inside = path.relative_to(PACKAGE).parts
    return inside[0] if len(inside) > 1 else "core"


def part_named(module: str) -> str | None:
    """The part of the house a module of embevo belongs to (None for other packages)."""
    parts = module.split(".")
    if parts[0] != "embevo":
        return None
    if len(parts) == 1:
        return "core"
    return parts[1] if (PACKAGE / parts[1]).is_dir() else "core"


def imports(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append(node.module)
    return found


def test_the_rules_see_every_part_of_the_house():
    parts = {part_of(path) for path in sources()}
    assert parts == set(MAY_IMPORT), parts


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_import_points_down_the_house(path):
    if path.name == "__main__.py":
        return  # `python -m embevo` is the command line's own door
    me = part_of(path)
    for module in imports(path):
        part = part_named(module)
        assert part is None or part == me or part in MAY_IMPORT[me], (
            f"{path.relative_to(PACKAGE)} ({me}) imports {module} ({part})")


def test_no_module_outgrows_one_idea():
    long = {str(p.relative_to(PACKAGE)): n for p in sources()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, long


def compiled(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    for decorator in node.decorator_list:
        target = decorator.func if isinstance(decorator, ast.Call) else decorator
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in COMPILED:
            return True
    return False


def test_no_function_outgrows_a_screen():
    long = {}
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) or compiled(node):
                continue
            if (n := node.end_lineno - node.lineno + 1) > MAX_FUNCTION_LINES:
                long[f"{path.relative_to(PACKAGE)}:{node.name}"] = n
    assert not long, long


def test_the_rules_catch_an_upward_import(tmp_path):
    """The checker itself: a monitor module importing the experiment is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("from embevo.experiment.runner import Run\nimport numpy\n")
    assert [part_named(m) for m in imports(bad)] == ["experiment", None]
    assert "experiment" not in MAY_IMPORT["monitor"]
