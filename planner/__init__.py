"""planner: the adaptive planner on top of the Semantic Digital Twin.

``planner.solve(task, backend, proposer="symbolic", ...) -> Episode`` runs one task;
see :mod:`planner.solve` (the function shadows the module name on the package).
"""
from __future__ import annotations

from planner.solve import solve

__all__ = ["solve"]
