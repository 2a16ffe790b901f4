"""planner: the adaptive planner on top of the Semantic Digital Twin.

``planner.solve(task, backend, proposer="symbolic", ...) -> Episode`` runs one task;
it is defined in :mod:`planner.solver`, together with ``default_sdt``.
"""
from __future__ import annotations

from planner.solver import default_sdt, solve

__all__ = ["default_sdt", "solve"]
