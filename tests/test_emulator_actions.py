"""Every action's success path and its failure strings in the fact sheet's check order (§3), on FloorPlan1."""
from __future__ import annotations

import pytest


APPLE = "Apple|-00.47|+01.15|+00.48"
FRIDGE = "Fridge|-02.10|+00.00|+01.07"
EGG = "Egg|-02.04|+00.81|+01.24"
MUG = "Mug|-01.76|+00.90|-00.62"
MICROWAVE = "Microwave|-00.24|+01.69|-02.53"
COUNTER = "CounterTop|-00.08|+01.15|00.00"
COFFEE = "CoffeeMachine|-01.98|+00.90|-00.19"
TOASTER = "Toaster|-01.84|+00.90|+00.13"
BURNER = "StoveBurner|-00.47|+00.92|-02.37"
KNOB = "StoveKnob|-00.48|+00.88|-02.19"
POT = "Pot|-01.22|+00.90|-02.36"
BREAD = "Bread|-00.52|+01.17|-00.03"
LIGHT = "LightSwitch|+02.33|+01.31|-00.16"
DRAWER = "Drawer|-01.56|+00.66|-00.20"
BOWL = "Bowl|+00.27|+01.10|-00.75"
WINE = "WineBottle|-01.00|+01.65|-02.58"


def thrown(ev, exc: str, msg: str) -> bool:
    """ai2thor's convention for exceptions raised inside an action (§3.1)."""
    return ev.metadata["errorMessage"].startswith(f"{exc}: {msg}. trace: ")


# ------------------------------------------------------------------ target resolution (§3.1)
def test_unknown_object_id_is_an_argument_exception(emu):
    ev = emu.step("PickupObject", objectId="Apple|nope")
    assert not ev
    assert thrown(ev, "ArgumentException", "objectId: Apple|nope is not the objectId on any object in the scene!")
    assert ev.metadata["errorCode"] == "UnhandledException"


def test_invisible_target_fails_with_visibility_message_unless_forced(emu):
    emu.set_agent_pose(position={"x": 1.5, "z": 1.5}, rotation=0)  # far from and facing away from the apple
    ev = emu.step("PickupObject", objectId=APPLE)
    assert thrown(ev, "NullReferenceException", "Target object not found within the specified visibility.")
    assert emu.step("PickupObject", objectId=APPLE, forceAction=True)


# ------------------------------------------------------------------ PickupObject (§3.2)
def test_pickup_after_goto_succeeds_and_updates_containment(emu):
    assert emu.step("GoToObject", objectId=APPLE)
    ev = emu.step("PickupObject", objectId=APPLE)
    assert ev, ev.metadata["errorMessage"]
    apple = ev.get_object(APPLE)
    assert ev.metadata["actionReturn"] == APPLE
    assert apple["isPickedUp"] and apple["parentReceptacles"] is None
    assert ev.metadata["inventoryObjects"] == [{"objectId": APPLE, "objectType": "Apple"}]
    assert APPLE not in ev.get_object(COUNTER)["receptacleObjectIds"]


def test_pickup_non_pickupable_reports_canpickup(emu):
    ev = emu.step("PickupObject", objectId=FRIDGE, forceAction=True)
    assert thrown(ev, "InvalidOperationException", f"{FRIDGE} must have the property CanPickup to be picked up.")


def test_pickup_with_full_hand_fails(emu):
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    ev = emu.step("PickupObject", objectId=MUG, forceAction=True)
    assert thrown(ev, "InvalidOperationException", "Agent hand has something in it already! Can't pick up anything else")


def test_pickup_carries_contents_of_a_receptacle(emu):
    emu.place_object(APPLE, BOWL)
    ev = emu.step("PickupObject", objectId=BOWL, forceAction=True)
    assert ev.get_object(APPLE)["parentReceptacles"] == [BOWL]
    bowl_pos = ev.get_object(BOWL)["position"]
    assert abs(ev.get_object(APPLE)["position"]["x"] - bowl_pos["x"]) < 0.2


# ------------------------------------------------------------------ PutObject (§3.3)
def test_put_5x_form_into_open_fridge_cools_on_contact(emu):
    emu.step("OpenObject", objectId=FRIDGE, forceAction=True)
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    ev = emu.step("PutObject", objectId=FRIDGE, forceAction=True)
    assert ev, ev.metadata["errorMessage"]
    assert ev.metadata["actionReturn"] is None and ev.metadata["inventoryObjects"] == []
    assert APPLE in ev.get_object(FRIDGE)["receptacleObjectIds"]
    assert ev.get_object(APPLE)["parentReceptacles"] == [FRIDGE]
    assert ev.get_object(APPLE)["temperature"] == "Cold"  # §2.1 obs: same step


def test_put_checks_receptacle_before_hand(emu):
    ev = emu.step("PutObject", objectId="Nope|1", forceAction=True)
    assert thrown(ev, "ArgumentException", "objectId: Nope|1 is not the objectId on any object in the scene!")
    ev = emu.step("PutObject", objectId=COUNTER, forceAction=True)
    assert thrown(ev, "InvalidOperationException", "Can't place an object if Agent isn't holding anything")


def test_put_on_non_receptacle_fails(emu):
    emu.step("PickupObject", objectId=MUG, forceAction=True)
    ev = emu.step("PutObject", objectId=BREAD, forceAction=True)
    assert thrown(ev, "InvalidOperationException", "This target object is NOT a receptacle!")


def test_put_into_closed_fridge_fails(emu):
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    ev = emu.step("PutObject", objectId=FRIDGE, forceAction=True)
    assert thrown(ev, "InvalidOperationException",
                  "Target openable Receptacle is CLOSED, can't place if target is not open!")


def test_object_specific_receptacle_rejects_wrong_type_and_full(emu):
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    ev = emu.step("PutObject", objectId=COFFEE, forceAction=True)
    assert thrown(ev, "InvalidOperationException",
                  "Apple_3fef4551 is not a valid Object Type to be placed in CoffeeMachine_19c6af8e")
    emu.step("DropHandObject")
    emu.step("PickupObject", objectId=MUG, forceAction=True)
    assert emu.step("PutObject", objectId=COFFEE, forceAction=True)
    emu.step("PickupObject", objectId="Cup|+00.37|+01.64|-02.58", forceAction=True)
    ev = emu.step("PutObject", objectId=COFFEE, forceAction=True)
    assert thrown(ev, "InvalidOperationException", "CoffeeMachine_19c6af8e is full right now")


def test_placement_restrictions_apply_only_without_force(emu):
    emu.set_agent_pose(position={"x": -1.0, "z": -0.5}, rotation=90)
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    emu.step("GoToObject", objectId=TOASTER)
    ev = emu.step("PutObject", objectId="Stool|+00.70|+00.00|-00.51", forceAction=False)
    # The stool is out of view here, so resolution fails first (§3.3 step 1 precedes step 7).
    assert "Target object not found" in ev.metadata["errorMessage"]
    emu.step("GoToObject", objectId="Stool|+00.70|+00.00|-00.51")
    ev = emu.step("PutObject", objectId="Stool|+00.70|+00.00|-00.51")
    assert thrown(ev, "InvalidOperationException", "Apple_3fef4551 cannot be placed in Stool_b084fe8e")
    assert emu.step("PutObject", objectId="Stool|+00.70|+00.00|-00.51", forceAction=True)


def test_full_receptacle_gives_no_valid_positions(emu):
    emu.step("PickupObject", objectId=BREAD, forceAction=True)
    ev = emu.step("PutObject", objectId="Cup|+00.37|+01.64|-02.58", forceAction=True)
    assert ev.metadata["errorMessage"] == "No valid positions to place object found"
    emu.set_receptacle_capacity(COUNTER, 0.0)
    ev = emu.step("PutObject", objectId=COUNTER, forceAction=True)
    assert ev.metadata["errorMessage"] == "No valid positions to place object found"


# ------------------------------------------------------------------ Open/Close (§3.4)
def test_open_close_fridge_sets_openness(emu):
    ev = emu.step("OpenObject", objectId=FRIDGE, forceAction=True)
    assert ev.get_object(FRIDGE)["isOpen"] and ev.get_object(FRIDGE)["openness"] == 1.0
    ev = emu.step("CloseObject", objectId=FRIDGE, forceAction=True)
    assert not ev.get_object(FRIDGE)["isOpen"] and ev.get_object(FRIDGE)["openness"] == 0.0


def test_open_errors_in_order(emu):
    assert emu.step("OpenObject", objectId=FRIDGE, openness=1.5).metadata["errorMessage"] == "openness must be in [0:1]"
    ev = emu.step("OpenObject", objectId=COUNTER, forceAction=True)
    assert ev.metadata["errorMessage"] == f"{COUNTER} is not an Openable object"
    emu.step("ToggleObjectOn", objectId=MICROWAVE, forceAction=True)
    ev = emu.step("OpenObject", objectId=MICROWAVE, forceAction=True)
    assert ev.metadata["errorMessage"] == "Target must be OFF to open!"


def test_alfred_move_magnitude_opens_fully(emu):
    ev = emu.step("OpenObject", objectId=FRIDGE, moveMagnitude=1.0, forceAction=True)
    assert ev.get_object(FRIDGE)["openness"] == 1.0


def test_objects_in_closed_fridge_are_invisible_until_opened(emu):
    emu.step("GoToObject", objectId=FRIDGE)
    assert not emu.last_event.get_object(EGG)["visible"]
    ev = emu.step("OpenObject", objectId=FRIDGE)
    assert ev and ev.get_object(EGG)["visible"]


# ------------------------------------------------------------------ Toggle (§3.5)
def test_toggle_errors_in_order(emu):
    assert emu.step("ToggleObjectOn", objectId=APPLE, forceAction=True).metadata["errorMessage"] == "object is not toggleable."
    ev = emu.step("ToggleObjectOn", objectId=BURNER, forceAction=True)
    assert ev.metadata["errorMessage"] == ("target object is controlled by another sim object. "
                                           "target object cannot be turned on/off directly")
    ev = emu.step("ToggleObjectOn", objectId=LIGHT, forceAction=True)
    assert ev.metadata["errorMessage"] == "can't toggle object on if it's already on!"
    ev = emu.step("ToggleObjectOff", objectId=MICROWAVE, forceAction=True)
    assert ev.metadata["errorMessage"] == "can't toggle object off if it's already off!"
    emu.step("OpenObject", objectId=MICROWAVE, forceAction=True)
    ev = emu.step("ToggleObjectOn", objectId=MICROWAVE, forceAction=True)
    assert ev.metadata["errorMessage"] == "Target must be closed to Toggle On!"


def test_broken_object_cannot_be_toggled_on(emu):
    emu.set_object_state(MUG, isBroken=True)
    emu.set_object_state(LIGHT, isToggled=False, isBroken=True)
    ev = emu.step("ToggleObjectOn", objectId=LIGHT, forceAction=True)
    assert ev.metadata["errorMessage"] == "Target is broken and cannot be Toggled On!"


def test_stove_knob_drives_its_burner(emu):
    ev = emu.step("ToggleObjectOn", objectId=KNOB, forceAction=True)
    assert ev.get_object(KNOB)["isToggled"] and ev.get_object(BURNER)["isToggled"]
    ev = emu.step("ToggleObjectOff", objectId=KNOB, forceAction=True)
    assert not ev.get_object(BURNER)["isToggled"]


# ------------------------------------------------------------------ Slice / Break / Dirty / Clean / Fill (§3.6–3.7)
def test_slice_errors(emu):
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    ev = emu.step("SliceObject", objectId=APPLE, forceAction=True)
    assert ev.metadata["errorMessage"] == "target object cannot be sliced if it is in the agent's hand"
    ev = emu.step("SliceObject", objectId=COUNTER, forceAction=True)
    assert ev.metadata["errorMessage"] == "CounterTop_203f0cf4 Does not have the CanBeSliced property!"


def test_break_dirty_clean_fill_empty_errors(emu):
    assert emu.step("BreakObject", objectId=APPLE, forceAction=True).metadata["errorMessage"] == \
        "Apple_3fef4551 does not have the CanBreak property!!"
    assert emu.step("DirtyObject", objectId=APPLE, forceAction=True).metadata["errorMessage"] == \
        "Apple_3fef4551 does not have CanBeDirty property!"
    assert emu.step("CleanObject", objectId=MUG, forceAction=True).metadata["errorMessage"] == \
        "Mug_e7fad100 is already Clean!"
    assert emu.step("DirtyObject", objectId=MUG, forceAction=True)
    assert emu.step("DirtyObject", objectId=MUG, forceAction=True).metadata["errorMessage"] == "Mug_e7fad100 is already dirty!"
    assert emu.step("CleanObject", objectId=APPLE, forceAction=True).metadata["errorMessage"] == \
        "Apple_3fef4551 does not have dirtyable property!"
    ev = emu.step("FillObjectWithLiquid", objectId=MUG, forceAction=True)
    assert thrown(ev, "ArgumentException", "Missing Liquid string for FillObject action")
    ev = emu.step("FillObjectWithLiquid", objectId=APPLE, fillLiquid="water", forceAction=True)
    assert thrown(ev, "InvalidOperationException", "Apple_3fef4551 does not have CanBeFilled property!")
    ev = emu.step("FillObjectWithLiquid", objectId=MUG, fillLiquid="milk", forceAction=True)
    assert thrown(ev, "ArgumentException", "milk is not a valid Liquid Type")
    ev = emu.step("FillObjectWithLiquid", objectId=MUG, fillLiquid="Water", forceAction=True)
    assert ev and ev.get_object(MUG)["fillLiquid"] == "water" and ev.get_object(MUG)["isFilledWithLiquid"]
    ev = emu.step("FillObjectWithLiquid", objectId=MUG, fillLiquid="water", forceAction=True)
    assert thrown(ev, "InvalidOperationException", "Mug_e7fad100 is already Filled!")
    assert emu.step("EmptyLiquidFromObject", objectId=MUG, forceAction=True).get_object(MUG)["fillLiquid"] is None
    assert emu.step("EmptyLiquidFromObject", objectId=MUG, forceAction=True).metadata["errorMessage"] == "object already empty"


def test_break_mug_marks_it_broken(emu):
    ev = emu.step("BreakObject", objectId=MUG, forceAction=True)
    assert ev and ev.get_object(MUG)["isBroken"]


# ------------------------------------------------------------------ Drop, Crouch/Stand, Look, Move, Rotate, Teleport
def test_drop_lands_on_floor_and_returns_position(emu):
    assert emu.step("DropHandObject").metadata["errorMessage"] == "Nothing is in the agent's hand to drop!"
    emu.set_agent_pose(position={"x": -1.0, "y": 0.9009992, "z": 1.0}, rotation=270)
    emu.step("PickupObject", objectId=APPLE, forceAction=True)
    ev = emu.step("DropHandObject", forceAction=True)
    assert ev.get_object(APPLE)["parentReceptacles"] == ["Floor|+00.00|+00.00|+00.00"]
    assert ev.metadata["actionReturn"]["y"] < 0.1
    assert APPLE in ev.get_object("Floor|+00.00|+00.00|+00.00")["receptacleObjectIds"]


def test_crouch_stand_and_their_errors(emu):
    assert emu.step("Stand").metadata["errorMessage"] == "Already standing."
    ev = emu.step("Crouch")
    assert ev and not ev.metadata["agent"]["isStanding"]
    assert emu.step("Crouch").metadata["errorMessage"] == "Already crouching."
    assert emu.step("Stand").metadata["agent"]["isStanding"]


def test_look_limits(emu):
    assert emu.step("LookDown").metadata["agent"]["cameraHorizon"] == 30
    assert emu.step("LookDown").metadata["agent"]["cameraHorizon"] == 60
    assert emu.step("LookDown").metadata["errorMessage"] == "can't look down beyond 60 degrees below the forward horizon"
    emu.step("LookUp", degrees=60)
    emu.step("LookUp")
    assert emu.step("LookUp").metadata["errorMessage"] == "can't look up beyond 30 degrees above the forward horizon"
    assert emu.step("LookUp", degrees=-5).metadata["errorMessage"] == \
        "LookUp action requires positive degree value. Invalid value used: -5"


def test_move_and_rotate(emu):
    emu.set_agent_pose(position={"x": 0.0, "z": 0.0}, rotation=90)
    ev = emu.step("MoveAhead", moveMagnitude=0.5)
    assert abs(ev.metadata["agent"]["position"]["x"] - 0.5) < 1e-9
    ev = emu.step("RotateLeft", degrees=5)
    assert ev.metadata["agent"]["rotation"]["y"] == 85
    assert emu.step("MoveBack", moveMagnitude=0).metadata["errorMessage"] == "moveMagnitude must be > 0"
    assert emu.step("MoveAhead", moveMagnitude=50).metadata["errorMessage"].startswith(
        "Scene bounds do not contain target position: (")
    assert emu.step("RotateRight", degrees=0).metadata["errorMessage"].startswith("Cannot rotate by 0 degrees")


def test_teleport_full_checks_and_success(emu):
    ok = emu.step("TeleportFull", position={"x": -1.0, "y": 0.9009992, "z": 1.0}, rotation={"x": 0, "y": 270, "z": 0},
                  horizon=30, standing=True)
    assert ok and ok.metadata["agent"]["rotation"]["y"] == 270 and ok.metadata["agent"]["cameraHorizon"] == 30
    ev = emu.step("TeleportFull", position={"x": -1.0, "y": 0.9, "z": 1.0}, rotation=90, horizon=80, standing=True)
    assert ev.metadata["errorMessage"] == "Each horizon must be in [-30:60]. You gave 80."
    ev = emu.step("TeleportFull", position={"x": 99.0, "y": 0.9, "z": 1.0}, rotation=90, horizon=0, standing=True)
    assert ev.metadata["errorMessage"].endswith("out of scene bounds! Ignore this by setting forceAction=true.")
    ev = emu.step("TeleportFull", position={"x": -1.0, "y": 0.9, "z": 1.0}, rotation={"x": 10, "y": 0, "z": 0},
                  horizon=0, standing=True)
    assert ev.metadata["errorMessage"].startswith("No agents currently can change in pitch or roll.")
    assert emu.step("Teleport", position={"x": -0.5, "y": 0.9009992, "z": 1.0})


def test_get_reachable_positions_is_a_grid_on_the_floor(emu):
    ev = emu.step("GetReachablePositions")
    pts = ev.metadata["actionReturn"]
    assert len(pts) > 20
    assert all(abs((p["x"] / 0.25) - round(p["x"] / 0.25)) < 1e-6 for p in pts)
    with pytest.warns(UserWarning):
        assert ev.metadata["reachablePositions"] == pts  # deprecated alias, as in ai2thor (§3.12)


def test_get_interactable_poses_are_teleportable_and_see_the_target(emu):
    poses = emu.step("GetInteractablePoses", objectId=APPLE, horizons=[0, 30], standings=[True]).metadata["actionReturn"]
    assert poses
    p = poses[0]
    emu.step("TeleportFull", position={"x": p["x"], "y": p["y"], "z": p["z"]}, rotation={"x": 0, "y": p["rotation"], "z": 0},
             horizon=p["horizon"], standing=p["standing"])
    assert emu.last_event.get_object(APPLE)["visible"]


def test_goto_object_reaches_an_interaction_pose(emu):
    for oid in (APPLE, FRIDGE, MICROWAVE, KNOB, "Knife|-01.70|+00.79|-00.22", WINE):
        ev = emu.step("GoToObject", objectId=oid)
        pose = ev.metadata["actionReturn"]
        assert ev.metadata["agent"]["isStanding"] and -30 <= pose["horizon"] <= 60
        if emu.world.enclosing_closed(oid) is None:
            assert ev.get_object(oid)["visible"], oid


def test_pass_noop_done_succeed(emu):
    for a in ("Pass", "NoOp", "Done"):
        assert emu.step(a)



def test_a_cabinet_whose_metadata_box_is_its_door_alone_still_holds_a_bottle():
    """FloorPlan407's sink cabinets report a 4 cm deep box (the door); ALFRED's expert puts spray bottles in them."""
    from sim.emulator import Emulator

    e = Emulator()
    e.reset("FloorPlan407")
    cab, spray = "Cabinet|-00.07|+00.34|-01.33", "SprayBottle|-01.35|+00.01|-01.47"
    w = e._w()
    assert w.size(cab)["z"] < 0.05 and w.interior(cab)["z"] == w.size(cab)["x"]
    assert e.step("OpenObject", objectId=cab, forceAction=True)
    assert e.step("PickupObject", objectId=spray, forceAction=True)
    ev = e.step("PutObject", objectId=cab, forceAction=True)
    assert ev.metadata["lastActionSuccess"], ev.metadata["errorMessage"]
    assert spray in next(o for o in ev.metadata["objects"] if o["objectId"] == cab)["receptacleObjectIds"]


def test_a_receptacle_box_of_its_own_depth_is_used_as_reported(emu):
    w = emu._w()
    assert w.interior(DRAWER) == w.size(DRAWER)
    assert w.interior(COUNTER) == w.size(COUNTER)
