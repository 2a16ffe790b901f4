"""planner: the adaptive planner on top of the Semantic Digital Twin.

``planner.solve(task, backend, proposer="symbolic", ...) -> Episode`` runs one task;
see :mod:`planner.solve`.
"""
from __future__ import annotations

from typing import Any


def solve(*args: Any, **kwargs: Any) -> Any:
    """Solve one task; see :func:`planner.solve.solve` (imported lazily to keep ``import planner`` light)."""
    from planner.solve import solve as _solve

    return _solve(*args, **kwargs)


__all__ = ["solve"]
