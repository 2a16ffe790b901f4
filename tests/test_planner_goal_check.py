"""The planner's own goal check: a state reached earlier counts only where the destination overrides it."""
from __future__ import annotations

import pytest

from planner.knowledge import Knowledge, ObjState, SceneState
from planner.replanner import check_goal
from planner.solver import default_sdt
from planner.types import Goal


@pytest.fixture(scope="module")
def knowledge():
    return Knowledge.of(default_sdt())


def _scene(apple_temp: str, parent_type: str) -> SceneState:
    parent = ObjState(f"{parent_type}|1", parent_type, contains=["Apple|1"])
    apple = ObjState("Apple|1", "Apple", {"temperature": apple_temp}, parents=[parent.object_id])
    return SceneState({o.object_id: o for o in (apple, parent)})


def test_heated_then_put_in_a_cooling_container_meets_hot(knowledge):
    goal = Goal("Apple", ["Hot"], "Fridge")
    scene = _scene("Cold", "Fridge")
    assert not check_goal(goal, scene, knowledge).satisfied  # no history: Cold is not Hot
    st = check_goal(goal, scene, knowledge, reached={"Apple|1": {"Hot"}})
    assert st.satisfied and any("was Hot" in m for m in st.met)


def test_a_state_lost_on_a_neutral_receptacle_stays_unmet(knowledge):
    goal = Goal("Apple", ["Hot"], "DiningTable")
    st = check_goal(goal, _scene("RoomTemp", "DiningTable"), knowledge, reached={"Apple|1": {"Hot"}})
    assert not st.satisfied and st.unmet


def test_a_state_never_reached_is_unmet_even_in_an_overriding_container(knowledge):
    goal = Goal("Apple", ["Hot"], "Fridge")
    st = check_goal(goal, _scene("Cold", "Fridge"), knowledge, reached={"Apple|1": {"Cold"}})
    assert not st.satisfied
