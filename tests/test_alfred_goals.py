"""Both goal checks on constructed metadata, and ALFRED's ThorEnv bookkeeping."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest

from sim.goals import (
    AlfredActionError,
    AlfredTracker,
    ThorEnvLike,
    alfred_goal_conditions,
    state_goal_check,
)


def obj(oid: str, **kw: Any) -> dict[str, Any]:
    typ = oid.split("|")[-1].split("_")[0] if oid.count("|") > 3 else oid.split("|")[0]
    base = {
        "objectId": oid, "objectType": kw.pop("objectType", typ), "pickupable": False, "receptacle": False,
        "toggleable": False, "isToggled": False, "visible": False, "isDirty": False, "dirtyable": False,
        "temperature": "RoomTemp", "receptacleObjectIds": None, "parentReceptacles": None, "position": {"x": 0, "y": 0, "z": 0},
    }
    base.update(kw)
    return base


def md(*objects: dict[str, Any], inventory: list[dict[str, str]] | None = None, success: bool = True) -> dict[str, Any]:
    return {"objects": list(objects), "inventoryObjects": inventory or [], "lastActionSuccess": success}


def in_(child: dict[str, Any], recep: dict[str, Any]) -> None:
    recep["receptacleObjectIds"] = (recep["receptacleObjectIds"] or []) + [child["objectId"]]
    child["parentReceptacles"] = [recep["objectId"]]


PLACE = {"object_target": "Knife", "parent_target": "Drawer", "object_sliced": False, "mrecep_target": "", "toggle_target": ""}


def test_knife_target_matches_a_butterknife_in_alfreds_check_only() -> None:
    knife, drawer = obj("ButterKnife|1|1|1", pickupable=True), obj("Drawer|2|2|2", receptacle=True, receptacleObjectIds=[])
    in_(knife, drawer)
    m = md(knife, drawer)
    assert alfred_goal_conditions("pick_and_place_simple", PLACE, m) == (1, 1)
    assert not state_goal_check("pick_and_place_simple", PLACE, m).satisfied


def test_pot_receptacle_target_matches_a_potato_pickupable() -> None:
    """'Pot' as the movable receptacle (pickupable prop) also selects Potato objects."""
    params = {"object_target": "Spoon", "mrecep_target": "Pot", "parent_target": "CounterTop", "object_sliced": False}
    spoon = obj("Spoon|1|1|1", pickupable=True)
    potato = obj("Potato|3|3|3", pickupable=True, receptacleObjectIds=[])
    counter = obj("CounterTop|4|4|4", receptacle=True, receptacleObjectIds=[])
    in_(spoon, potato)  # an impossible world: the spoon "in" a potato
    in_(potato, counter)
    assert alfred_goal_conditions("pick_and_place_with_movable_recep", params, md(spoon, potato, counter)) == (3, 3)
    assert state_goal_check("pick_and_place_with_movable_recep", params, md(spoon, potato, counter)).conditions_met == 0


def test_sliced_target_adds_a_condition_met_by_any_slice_id() -> None:
    params = {"object_target": "Apple", "parent_target": "CounterTop", "object_sliced": True}
    piece = obj("Apple|1|1|1|AppleSliced_0", objectType="AppleSliced", pickupable=True)
    counter = obj("CounterTop|4|4|4", receptacle=True, receptacleObjectIds=[])
    assert alfred_goal_conditions("pick_and_place_simple", params, md(piece, counter)) == (1, 2)
    in_(piece, counter)
    assert alfred_goal_conditions("pick_and_place_simple", params, md(piece, counter)) == (2, 2)
    assert state_goal_check("pick_and_place_simple", params, md(piece, counter)).satisfied


def test_cool_goal_reads_the_tracker_not_the_temperature() -> None:
    params = {"object_target": "Apple", "parent_target": "CounterTop", "object_sliced": False}
    apple = obj("Apple|1|1|1", pickupable=True, temperature="Cold")
    counter = obj("CounterTop|4|4|4", receptacle=True, receptacleObjectIds=[])
    in_(apple, counter)
    m = md(apple, counter)
    assert alfred_goal_conditions("pick_cool_then_place_in_recep", params, m, AlfredTracker()) == (1, 3)
    assert state_goal_check("pick_cool_then_place_in_recep", params, m).satisfied  # really Cold
    tr = AlfredTracker(cooled_objects={"Apple|1|1|1"})
    assert alfred_goal_conditions("pick_cool_then_place_in_recep", params, m, tr) == (3, 3)
    apple["temperature"] = "RoomTemp"
    assert alfred_goal_conditions("pick_cool_then_place_in_recep", params, m, tr) == (3, 3)
    assert not state_goal_check("pick_cool_then_place_in_recep", params, m).satisfied


def test_clean_state_check_needs_not_dirty() -> None:
    params = {"object_target": "Mug", "parent_target": "CoffeeMachine", "object_sliced": False}
    mug = obj("Mug|1|1|1", pickupable=True, dirtyable=True, isDirty=True)
    cm = obj("CoffeeMachine|2|2|2", receptacle=True, receptacleObjectIds=[])
    in_(mug, cm)
    chk = state_goal_check("pick_clean_then_place_in_recep", params, md(mug, cm))
    assert (chk.conditions_met, chk.conditions_total) == (1, 3)
    mug["isDirty"] = False
    assert state_goal_check("pick_clean_then_place_in_recep", params, md(mug, cm)).satisfied


def test_look_at_in_light_needs_the_object_held_and_a_visible_lamp_on() -> None:
    params = {"object_target": "AlarmClock", "toggle_target": "DeskLamp", "object_sliced": False}
    clock = obj("AlarmClock|1|1|1", pickupable=True)
    lamp = obj("DeskLamp|2|2|2", toggleable=True, isToggled=True, visible=False)
    inv = [{"objectId": "AlarmClock|1|1|1", "objectType": "AlarmClock"}]
    assert alfred_goal_conditions("look_at_obj_in_light", params, md(clock, lamp, inventory=inv)) == (1, 2)
    lamp["visible"] = True
    assert alfred_goal_conditions("look_at_obj_in_light", params, md(clock, lamp, inventory=inv)) == (2, 2)
    assert state_goal_check("look_at_obj_in_light", params, md(clock, lamp, inventory=inv)).satisfied


def test_pick_two_counts_per_receptacle_and_survives_no_receptacle() -> None:
    params = {"object_target": "CD", "parent_target": "Safe", "object_sliced": False}
    a, b = obj("CD|1|1|1", pickupable=True), obj("CD|2|2|2", pickupable=True)
    s1, s2 = obj("Safe|3|3|3", receptacle=True, receptacleObjectIds=[]), obj("Safe|4|4|4", receptacle=True, receptacleObjectIds=[])
    in_(a, s1)
    in_(b, s2)
    assert alfred_goal_conditions("pick_two_obj_and_place", params, md(a, b, s1, s2)) == (1, 2)
    s2["receptacleObjectIds"] = []
    in_(b, s1)
    assert alfred_goal_conditions("pick_two_obj_and_place", params, md(a, b, s1, s2)) == (2, 2)
    assert alfred_goal_conditions("pick_two_obj_and_place", params, md(a, b)) == (0, 2)


# ------------------------------------------------------------------ ThorEnv bookkeeping


def test_tracker_faucet_cleans_the_closest_visible_basin() -> None:
    faucet = obj("Faucet|0|1|0", position={"x": 0, "y": 1, "z": 0})
    near = obj("Sink|0|1|0|SinkBasin", objectType="SinkBasin", visible=True, receptacleObjectIds=["Mug|1|1|1"], position={"x": 0, "y": 0.9, "z": 0.1})
    far = obj("Sink|5|1|0|SinkBasin", objectType="SinkBasin", visible=True, receptacleObjectIds=["Cup|1|1|1"], position={"x": 5, "y": 0.9, "z": 0})
    tr = AlfredTracker()
    tr.update_states("ToggleObjectOn", faucet["objectId"], md(faucet, near, far))
    assert tr.cleaned_objects == {"Mug|1|1|1"}
    near["visible"] = False
    with pytest.raises(RuntimeError, match="No closest"):
        AlfredTracker().update_states("ToggleObjectOn", faucet["objectId"], md(faucet, near))


def test_tracker_precedence_quirk_resets_the_set_on_none() -> None:
    fridge = obj("Fridge|0|0|0", receptacle=True, receptacleObjectIds=["Apple|1|1|1"])
    tr = AlfredTracker()
    tr.update_states("CloseObject", fridge["objectId"], md(fridge))
    assert tr.cooled_objects == {"Apple|1|1|1"}
    fridge["receptacleObjectIds"] = None
    tr.update_states("CloseObject", fridge["objectId"], md(fridge))
    assert tr.cooled_objects == set()  # `S | set(ids) if ids is not None else set()`


def test_tracker_heats_on_microwave_on_and_ignores_failed_steps() -> None:
    mw = obj("Microwave|0|0|0", receptacle=True, receptacleObjectIds=["Potato|1|1|1"])
    tr = AlfredTracker()
    tr.update_states("ToggleObjectOn", mw["objectId"], md(mw, success=False))
    assert tr.heated_objects == set()
    tr.update_states("ToggleObjectOn", mw["objectId"], md(mw))
    assert tr.heated_objects == {"Potato|1|1|1"}


class _FakeBackend:
    """Records steps; returns metadata with a dirty mug in a visible basin."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict[str, Any]]] = []
        faucet = obj("Faucet|0|1|0")
        basin = obj("Sink|0|1|0|SinkBasin", objectType="SinkBasin", visible=True, receptacleObjectIds=["Mug|1|1|1", "Apple|2|2|2"])
        self._md = md(faucet, basin, obj("Mug|1|1|1", dirtyable=True, isDirty=True), obj("Apple|2|2|2"))
        self.last_event = SimpleNamespace(metadata=self._md)

    def step(self, action: str, **kw: Any) -> Any:
        self.calls.append((action, kw))
        self.last_event = SimpleNamespace(metadata=self._md)
        return self.last_event


def test_thorenv_like_runs_check_clean_after_faucet_on() -> None:
    be = _FakeBackend()
    env = ThorEnvLike(be)
    env.interact("ToggleObjectOn", "Faucet|0|1|0")
    assert [c[0] for c in be.calls] == ["ToggleObjectOn", "Pass", "CleanObject"]
    assert be.calls[2][1]["objectId"] == "Mug|1|1|1"  # only the dirty dirtyable, not the apple
    assert env.tracker.cleaned_objects == {"Mug|1|1|1", "Apple|2|2|2"}


def test_thorenv_like_converts_putobject_and_checks_the_knife() -> None:
    be = _FakeBackend()
    env = ThorEnvLike(be)
    env.interact("PutObject", "Sink|0|1|0|SinkBasin")
    assert be.calls[-1] == ("PutObject", {"objectId": "Sink|0|1|0|SinkBasin", "forceAction": True, "placeStationary": True})
    with pytest.raises(AlfredActionError, match="Agent should be holding a knife before slicing."):
        env.interact("SliceObject", "Apple|2|2|2")
    be._md["inventoryObjects"] = [{"objectId": "ButterKnife|9|9|9", "objectType": "ButterKnife"}]  # 'Knife' in 'ButterKnife'
    env.interact("SliceObject", "Apple|2|2|2")
    assert be.calls[-1][0] == "SliceObject"
