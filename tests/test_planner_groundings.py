"""A task compiled from a remembered grounding equals one compiled from scratch, atom numbering included."""
from __future__ import annotations

from typing import Any

import pytest

import planner.model.compile as compile_mod
from planner.model.compile import compile_task
from planner.types import Goal
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, set_state


@pytest.fixture()
def sdt() -> Any:
    from planner.solver import default_sdt

    s = default_sdt()
    s.policies = frozenset()
    s.load_scene(load_scene_metadata("FloorPlan1"), graph="groundings")
    return s


def _fresh(sdt: Any, goal: Goal) -> Any:
    compile_mod._GROUND_CACHE.clear()
    compile_mod._GROUNDED.clear()
    return compile_task(sdt, goal)


def test_a_task_from_a_remembered_grounding_equals_a_fresh_compile(sdt: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    goal, other = Goal("Apple", ["Cold"], "CounterTop"), Goal("Mug", ["Hot"], "CounterTop")
    fresh = _fresh(sdt, goal)
    compile_task(sdt, other)  # another task in between: the one-task cache of interned actions no longer has it
    calls: list[Any] = []
    real = compile_mod._ground_task
    monkeypatch.setattr(compile_mod, "_ground_task", lambda *a: calls.append(a) or real(*a))
    again = compile_task(sdt, goal)
    assert not calls  # grounded before: not grounded again
    assert again == fresh and again.atoms == fresh.atoms and list(again.init) == list(fresh.init)
    assert [a.effects for a in again.actions] == [a.effects for a in fresh.actions]


def test_a_grounding_is_not_reused_from_another_state_or_ontology(sdt: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    goal = Goal("Apple", ["Cold"], "CounterTop")
    _fresh(sdt, goal)
    md = load_scene_metadata("FloorPlan1")
    fridge = find(md, "Fridge")["objectId"]
    sdt.sync(set_state(md, fridge, isOpen=True), graph="groundings")  # relaxed reachability starts from the state
    compile_mod._GROUND_CACHE.clear()
    calls: list[Any] = []
    real = compile_mod._ground_task
    monkeypatch.setattr(compile_mod, "_ground_task", lambda *a: calls.append(a) or real(*a))
    opened = compile_task(sdt, goal)
    assert len(calls) == 1
    monkeypatch.setattr(compile_mod, "_ground_task", real)
    assert opened == _fresh(sdt, goal)
    compile_mod._GROUND_CACHE.clear()
    monkeypatch.setattr(sdt, "tbox_key", "another ontology")  # an edited ontology: its own groundings
    monkeypatch.setattr(compile_mod, "_ground_task", lambda *a: calls.append(a) or real(*a))
    compile_task(sdt, goal)
    assert len(calls) == 2


def test_remembered_groundings_are_bounded(sdt: Any) -> None:
    compile_mod._GROUNDED.clear()
    md = load_scene_metadata("FloorPlan1")
    fridge = find(md, "Fridge")["objectId"]
    for i in range(compile_mod.GROUNDED_ENTRIES + 3):
        sdt.sync(set_state(md, fridge, isOpen=bool(i % 2), openness=float(i % 2)), graph="groundings")
        compile_task(sdt, Goal("Apple", ["Cold"], "CounterTop"), history={("h", "i", i)})  # a new state each time
    assert len(compile_mod._GROUNDED) == compile_mod.GROUNDED_ENTRIES


def _counting_engine(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    import planner.model.planner as planner_mod

    calls: list[Any] = []
    real = planner_mod.get_engine
    monkeypatch.setattr(planner_mod, "get_engine", lambda name: (lambda task: calls.append(task) or real(name)(task)))
    return calls


def test_a_second_planner_asking_the_same_search_gets_the_same_plan_without_searching(
        sdt: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    import planner.model.planner as planner_mod
    from planner.model.planner import SearchPlanner

    planner_mod._SEARCHES.clear()
    goal = Goal("Apple", ["Cold"], "CounterTop")
    calls = _counting_engine(monkeypatch)
    first = SearchPlanner(sdt).plan(goal)
    again = SearchPlanner(sdt).plan(goal)  # another episode of the same trajectory, in the same state
    assert len(calls) == 1
    assert again.triplets == first.triplets and again.expanded == first.expanded
    md = load_scene_metadata("FloorPlan1")
    sdt.sync(set_state(md, find(md, "Fridge")["objectId"], isOpen=True), graph="groundings")
    opened = SearchPlanner(sdt).plan(goal)  # another state: searched again
    assert len(calls) == 2 and opened.triplets != first.triplets


def test_remembered_searches_are_bounded(sdt: Any) -> None:
    import planner.model.planner as planner_mod
    from planner.model.planner import SearchPlanner

    planner_mod._SEARCHES.clear()
    for i in range(planner_mod.SEARCH_ENTRIES + 3):
        p = SearchPlanner(sdt)
        p.history = {("h", "i", i)}  # a new initial state each time
        p.plan(Goal("Apple", ["Cold"], "CounterTop"))
    assert len(planner_mod._SEARCHES) == planner_mod.SEARCH_ENTRIES


def test_equal_action_keys_mean_equal_actions_whichever_state_grounded_them(sdt: Any) -> None:
    goal = Goal("Apple", ["Cold"], "CounterTop")
    closed = _fresh(sdt, goal)
    md = load_scene_metadata("FloorPlan1")
    sdt.sync(set_state(md, find(md, "Fridge")["objectId"], isOpen=True), graph="groundings")
    reused = compile_task(sdt, goal)  # the same objects: the grounding made from the closed fridge is reused
    assert reused.action_key == closed.action_key and reused.actions == closed.actions
    opened = _fresh(sdt, goal)  # grounded from the open fridge: its own key
    assert opened.action_key != closed.action_key


def test_a_search_is_reused_for_the_same_problem_interned_into_a_new_table(sdt: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    import planner.model.planner as planner_mod
    from planner.model.planner import SearchPlanner

    planner_mod._SEARCHES.clear()
    goal = Goal("Apple", ["Cold"], "CounterTop")
    _fresh(sdt, goal)
    calls = _counting_engine(monkeypatch)
    first = SearchPlanner(sdt).plan(goal)
    compile_mod._GROUND_CACHE.clear()  # the grounding remembered by its state comes back in a new atom table
    again = SearchPlanner(sdt).plan(goal)
    assert again.task.atoms is not first.task.atoms and again.task.atoms == first.task.atoms
    assert len(calls) == 1 and again.triplets == first.triplets


def test_the_bounded_memory_example_runs() -> None:
    import doctest

    import planner.memo

    result = doctest.testmod(planner.memo)
    assert result.attempted > 0 and result.failed == 0
