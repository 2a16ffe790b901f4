"""Planning engines behind one interface: ``engine(task) -> SearchResult``.

Like Unified Planning's factory, engines are looked up by name; ``gbfs`` is the in-process
engine (the default, for the hot path) and ``fast-downward`` runs Fast Downward through
Unified Planning on the same task. Register another with :func:`register_engine`.
"""
from __future__ import annotations

from typing import Any, Callable

from planner.model.compile import Task

Engine = Callable[[Task], Any]
_ENGINES: dict[str, Engine] = {}


def register_engine(name: str, engine: Engine) -> None:
    _ENGINES[name] = engine


def engine_names() -> list[str]:
    _builtin()
    return sorted(_ENGINES)


def get_engine(name: str) -> Engine:
    _builtin()
    try:
        return _ENGINES[name]
    except KeyError:
        raise ValueError(f"unknown planning engine {name!r}; known: {', '.join(sorted(_ENGINES))}") from None


def _builtin() -> None:
    if "gbfs" not in _ENGINES:
        from planner.model.search import search

        _ENGINES["gbfs"] = search
    if "fast-downward" not in _ENGINES:
        def fast_downward(task: Task) -> Any:
            from planner.model.up import solve_with_up

            return solve_with_up(task, "fast-downward")

        _ENGINES["fast-downward"] = fast_downward
