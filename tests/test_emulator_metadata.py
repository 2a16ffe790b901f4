"""Event surface, exact 5.0.0 key sets (§4.2–4.3), dispatcher ValueErrors (§3.1), resets, world API."""
from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from sim.emulator import Emulator
from sim.event import Event
from sim.protocol import SimBackend

DATA = Path(__file__).parent / "data"
EXAMPLE = json.loads((DATA / "example_event_metadata.json").read_text())
APPLE = "Apple|-00.47|+01.15|+00.48"
FRIDGE = "Fridge|-02.10|+00.00|+01.07"
WINE = "WineBottle|-01.00|+01.65|-02.58"


def test_emulator_satisfies_the_protocol(emu):
    assert isinstance(emu, SimBackend)
    assert isinstance(emu.last_event, Event)


def test_event_keys_equal_real_5_0_0_event(emu):
    ev = emu.step("PickupObject", objectId=APPLE, forceAction=True)
    assert set(ev.metadata) == set(EXAMPLE)
    assert set(ev.metadata["agent"]) == set(EXAMPLE["agent"])
    assert set(ev.metadata["heldObjectPose"]) == set(EXAMPLE["heldObjectPose"])
    real_keys = set(EXAMPLE["objects"][0])
    for o in ev.metadata["objects"]:
        assert set(o) == real_keys, o["objectId"]
    assert set(ev.get_object(APPLE)["axisAlignedBoundingBox"]) == {"cornerPoints", "center", "size"}


def test_event_surface_matches_ai2thor(emu):
    ev = emu.step("Pass")
    assert bool(ev) is True
    assert ev.get_object(APPLE)["objectType"] == "Apple" and ev.get_object("nope") is None
    assert {o["objectType"] for o in ev.objects_by_type("Fridge")} == {"Fridge"}
    assert len(ev.pose) == 4 and ev.metadata["sceneName"] == "FloorPlan1_physics"
    assert ev.metadata["errorCode"] is None and ev.metadata["lastAction"] == "Pass"


def test_event_accepted_by_real_ai2thor_event_class(emu):
    server = pytest.importorskip("ai2thor.server")
    real = server.Event(emu.step("Pass").metadata)
    assert real.get_object(APPLE)["objectId"] == APPLE and bool(real)


def test_unknown_action_raises_value_error_with_invalid_action(emu):
    with pytest.raises(ValueError, match="^Invalid action: Fly$"):
        emu.step("Fly")
    assert emu.last_event.metadata["errorCode"] == "InvalidAction"


def test_alfred_2_1_0_put_form_is_an_invalid_argument(emu):
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    with pytest.raises(ValueError, match="called with invalid argument\\(s\\): 'receptacleObjectId'"):
        emu.step(dict(action="PutObject", objectId=APPLE, receptacleObjectId=FRIDGE, forceAction=True,
                      placeStationary=True))
    assert emu.last_event.metadata["errorCode"] == "InvalidArgument"


def test_missing_and_unconvertible_arguments_raise(emu):
    with pytest.raises(ValueError, match="^action: PickupObject is missing the following arguments: objectId$"):
        emu.step("PickupObject")
    with pytest.raises(ValueError, match="Cannot convert to: System.Single"):
        emu.step("MoveAhead", moveMagnitude="far")
    with pytest.raises(ValueError, match="missing the following arguments"):
        emu.step("TeleportFull", x=-1.0, y=0.9, z=1.0, rotation=90, horizon=0)  # 5.x: standing has no default
    with pytest.raises(ValueError, match="rotateOnTeleport"):
        emu.step("TeleportFull", x=-1.0, y=0.9, z=1.0, rotation=90, horizon=0, standing=True, rotateOnTeleport=True)


def test_wire_keys_are_ignored_by_the_dispatcher(emu):
    assert emu.step({"action": "Pass", "sequenceId": 7, "renderImage": False})


def test_raise_for_failure_raises_runtime_error(emu):
    with pytest.raises(RuntimeError, match="is not an Openable object"):
        emu.step("OpenObject", objectId=APPLE, forceAction=True, raise_for_failure=True)


def test_reset_accepts_scene_aliases_and_rejects_unknown(emu):
    assert emu.reset("FloorPlan201_physics").metadata["sceneName"] == "FloorPlan201_physics"
    with pytest.raises(ValueError, match="unknown scene"):
        emu.reset("FloorPlan999")


def test_reset_from_recorded_metadata_keeps_agent_and_states():
    rec = json.load(gzip.open(DATA / "recorded" / "pickup_mug.json.gz"))
    step1 = rec["steps"][1]  # after PickupObject(Apple)
    e = Emulator()
    ev = e.reset({"sceneName": step1["sceneName"], "objects": step1["objects"], "agent": step1["agent"],
                  "inventoryObjects": step1["inventoryObjects"]})
    assert ev.metadata["agent"]["position"] == step1["agent"]["position"]
    assert ev.metadata["inventoryObjects"] == step1["inventoryObjects"]
    assert ev.get_object(APPLE)["isPickedUp"]
    assert ev.get_object(APPLE)["axisAlignedBoundingBox"]["size"]["x"] > 0.05  # completed from the scene file


def test_events_are_snapshots(emu):
    before = emu.step("Pass")
    emu.step("OpenObject", objectId=FRIDGE, forceAction=True)
    assert before.get_object(FRIDGE)["isOpen"] is False


def test_every_scene_resets_and_steps(emu):
    from sim.scenes import list_scenes
    for name in list_scenes():
        ev = emu.reset(name)
        assert ev and ev.metadata["objects"]
        assert emu.step("GetReachablePositions")


# ------------------------------------------------------------------ world-manipulation API
def test_occluded_wine_bottle_needs_crouch_not_look_down(emu):
    emu.step("OpenObject", objectId=FRIDGE, forceAction=True)
    emu.place_object(WINE, FRIDGE)
    emu.set_occluded_when_standing(WINE, True)
    emu.step("GoToObject", objectId=WINE)
    ev = emu.step("PickupObject", objectId=WINE)
    assert "Target object not found within the specified visibility." in ev.metadata["errorMessage"]
    emu.step("LookDown")
    assert not emu.last_event.get_object(WINE)["visible"]
    emu.step("LookUp")
    emu.step("Crouch")
    assert emu.step("PickupObject", objectId=WINE), emu.last_event.metadata["errorMessage"]


def test_world_api_edits_show_in_metadata(emu):
    emu.set_object_state(APPLE, isDirty=True)
    assert emu.metadata()["objects"][[o["objectId"] for o in emu.metadata()["objects"]].index(APPLE)]["isDirty"]
    emu.give_to_agent(APPLE)
    assert emu.last_event.metadata["inventoryObjects"][0]["objectId"] == APPLE
    with pytest.raises(ValueError):
        emu.give_to_agent(WINE)
    emu.remove_object(APPLE)
    assert emu.last_event.get_object(APPLE) is None and emu.world.held is None
    new = dict(emu.world.objects[WINE], objectId="WineBottle|+9|+9|+9")
    emu.add_object(new, receptacle_id="CounterTop|-00.08|+01.15|00.00")
    assert "WineBottle|+9|+9|+9" in emu.last_event.get_object("CounterTop|-00.08|+01.15|00.00")["receptacleObjectIds"]
    with pytest.raises(KeyError):
        emu.set_object_state(WINE, notAField=1)


def test_the_one_object_visibility_test_agrees_with_the_whole_scenes_at_every_pose() -> None:
    import random

    from sim.emulator import Emulator

    emu = Emulator()
    ev = emu.reset("FloorPlan1")
    rng = random.Random(3)
    ids = [o["objectId"] for o in ev.metadata["objects"]]
    for _ in range(12):
        try:
            ev = emu.step(dict(action="GoToObject", objectId=rng.choice(ids)))
        except ValueError:
            continue
        w = emu.world
        visible, _ = emu.visibility.compute(w)
        assert {oid: emu.visibility.sees(w, oid) for oid in w.objects} == visible


def test_a_json_copy_is_equal_and_shares_nothing_whichever_way_it_is_made():
    """Plain JSON data goes through marshal's C round trip; anything else (a dict subclass) is walked."""
    import doctest
    from collections import OrderedDict

    import sim.scenes
    from sim.scenes import json_copy, load_scene_metadata

    assert doctest.testmod(sim.scenes).failed == 0
    md = load_scene_metadata("FloorPlan1")
    c = json_copy(md)
    assert c == md and c["objects"][0] is not md["objects"][0] and c["objects"][0]["position"] is not md["objects"][0]["position"]
    odd = {"objects": [OrderedDict(a={"b": [1, 2]})]}
    c = json_copy(odd)
    assert c == odd and c["objects"][0]["a"] is not odd["objects"][0]["a"]
