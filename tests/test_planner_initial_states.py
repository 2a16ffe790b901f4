"""The solver rebuilds a trajectory's initial state once for its episodes and hands each episode its own copy."""
from __future__ import annotations

from typing import Any

import pytest

import planner.solver as solver
import sim.alfred.initial_state as initial
from planner.evaluation import load_suite, make_config


def _tasks(n: int) -> list[Any]:
    out: list[Any] = []
    for item in load_suite(make_config(suite="valid_seen-chc", setups=["replanner"], limit=3 * n + 3)):
        if all(item.task is not t for t in out):
            out.append(item.task)
    return out[:n]


def test_a_trajectorys_initial_state_is_built_once_and_each_episode_gets_its_own_copy(monkeypatch: pytest.MonkeyPatch) -> None:
    task = _tasks(1)[0]
    fresh = initial.build_initial_state(task)
    builds: list[Any] = []
    real = initial.build_initial_state
    monkeypatch.setattr(initial, "build_initial_state", lambda t: builds.append(t) or real(t))
    monkeypatch.setattr(solver, "_INITIAL_STATES", {})
    first = solver.initial_state(task)
    first.metadata["objects"][0]["objectId"] = "edited by an episode"
    first.placed.clear()
    second = solver.initial_state(task)
    assert len(builds) == 1  # another annotation of the trajectory: not rebuilt
    assert second == fresh and second.metadata is not first.metadata  # and not changed by the first episode's edits


def test_remembered_initial_states_are_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(solver, "_INITIAL_STATES", {})
    tasks = _tasks(solver.INITIAL_STATE_ENTRIES + 1)
    for t in tasks:
        solver.initial_state(t)
    assert len(solver._INITIAL_STATES) == solver.INITIAL_STATE_ENTRIES
    assert all(hit[0] is not tasks[0] for hit in solver._INITIAL_STATES.values())  # the oldest went first


def test_an_episode_leaves_the_remembered_initial_state_as_built(monkeypatch: pytest.MonkeyPatch) -> None:
    # solve hands the remembered state to the backend's reset without copying it: reset must copy, not edit
    from sim.alfred.tasks import AlfredInstruction

    monkeypatch.setattr(solver, "_INITIAL_STATES", {})
    task = _tasks(1)[0]
    solver.solve(AlfredInstruction(task, 0), goal="oracle", faults="none")
    kept = solver.initial_state(task, copy=False)
    assert kept is solver.initial_state(task, copy=False)  # the remembered object itself
    assert kept == initial.build_initial_state(task)
