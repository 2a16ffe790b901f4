"""Goals: the goal language (:mod:`planner.goal.language`), the readers that produce goals from words
(:mod:`planner.goal.reader`), the ALFRED oracle (:mod:`planner.goal.oracle`) and the state check
(:mod:`planner.goal.check`).

The reader's names stay importable from here (``from planner.goal import parse_goal``); they are
loaded lazily so that the pure goal language never pulls in the SDT.
"""
from __future__ import annotations

from typing import Any

from planner.goal.language import Condition, Goal, GoalError, Held, InReceptacle, Near, ObjectVar, State

_READER = {"parse_goal", "stem", "words", "Lexicon", "Mention", "GoalParse", "transform_state", "compare_goals",
           "accuracy_report", "read_goal", "ReadFailure", "UnreadableGoal", "goal_frame", "miss_class"}
_ORACLE = {"goal_from_pddl"}

__all__ = ["Condition", "Goal", "GoalError", "Held", "InReceptacle", "Near", "ObjectVar", "State", *sorted(_READER | _ORACLE)]


def __getattr__(name: str) -> Any:
    if name in _READER:
        from planner.goal import reader

        return getattr(reader, name)
    if name in _ORACLE:
        from planner.goal import oracle

        return getattr(oracle, name)
    raise AttributeError(f"module 'planner.goal' has no attribute {name!r}")
