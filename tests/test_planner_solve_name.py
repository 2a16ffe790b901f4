"""``planner.solve`` is the function, whatever was imported before."""
from __future__ import annotations

import subprocess
import sys
import types

import pytest

_ORDERS = [
    "import planner.evaluation",
    "import planner.solver",
    "from planner.solver import solve, default_sdt",
    "import planner",
]


@pytest.mark.parametrize("first", _ORDERS)
def test_from_planner_import_solve_gives_the_function_after_any_import(first: str) -> None:
    code = (f"{first}\n"
            "import planner, planner.solver\n"
            "from planner import solve, default_sdt\n"
            "assert isinstance(solve, type(lambda: 0)), type(solve)\n"
            "assert solve is planner.solve is planner.solver.solve\n"
            "assert default_sdt is planner.solver.default_sdt\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_the_solver_module_is_a_module_and_exports_solve() -> None:
    import planner.solver

    assert isinstance(planner.solver, types.ModuleType)
    assert callable(planner.solver.solve) and planner.solver.solve.__module__ == "planner.solver"
