"""Conventions of the compiled code that keep a cold numba cache short (see
`world.kernel_data.kernel_part`)."""

import ast
import importlib
import inspect

import pytest

COMPILED_MODULES = ["embevo.fitness", "embevo.ramnet"] + [
    f"embevo.world.{name}" for name in ("clearance", "contacts", "exploration", "geometry",
                                         "kernel_data", "motion", "neighbours", "noise",
                                         "rescue", "season", "sensors", "walk")]
COMPILED_DECORATORS = {"njit", "kernel", "kernel_part"}
BUILTINS_COMPILED_APART = {"min", "max", "int"}


def decorator_names(function: ast.FunctionDef) -> set[str]:
    return {n.attr if isinstance(n, ast.Attribute) else n.id
            for d in function.decorator_list for n in ast.walk(d)
            if isinstance(n, ast.Attribute | ast.Name)}


def compiled_functions(module):
    for node in ast.walk(ast.parse(inspect.getsource(module))):
        if isinstance(node, ast.FunctionDef) and COMPILED_DECORATORS & decorator_names(node):
            yield node


def test_the_convention_check_sees_the_kernels():
    names = {f.name for m in COMPILED_MODULES
             for f in compiled_functions(importlib.import_module(m))}
    assert {"_arena_season", "resolve_contacts", "_module_code", "cell_of",
            "account_step", "network_command"} <= names


@pytest.mark.parametrize("name", COMPILED_MODULES)
def test_compiled_code_calls_no_builtin_that_numba_compiles_apart(name):
    """numba compiles the builtins min, max and int as functions of their own, one for
    each pair of argument types: a quarter of a second of a cold first season. Kernels
    write a conditional and cast with np.int64 instead, which give the same numbers."""
    calls = [f"{f.name}, line {c.lineno}: {c.func.id}()"
             for f in compiled_functions(importlib.import_module(name)) for c in ast.walk(f)
             if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)
             and c.func.id in BUILTINS_COMPILED_APART]
    assert calls == []
