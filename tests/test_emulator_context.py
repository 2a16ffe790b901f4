"""Contextual interactions (§2): zones, appliances, water, slicing ids, containment bookkeeping."""
from __future__ import annotations


from sim.emulator import Emulator

APPLE = "Apple|-00.47|+01.15|+00.48"
FRIDGE = "Fridge|-02.10|+00.00|+01.07"
MICROWAVE = "Microwave|-00.24|+01.69|-02.53"
POTATO = "Potato|-01.66|+00.93|-02.15"
POT = "Pot|-01.22|+00.90|-02.36"
BURNER = "StoveBurner|-00.47|+00.92|-02.37"
KNOB = "StoveKnob|-00.48|+00.88|-02.19"
TOASTER = "Toaster|-01.84|+00.90|+00.13"
COFFEE = "CoffeeMachine|-01.98|+00.90|-00.19"
MUG = "Mug|-01.76|+00.90|-00.62"
BREAD = "Bread|-00.52|+01.17|-00.03"
EGG = "Egg|-02.04|+00.81|+01.24"
FAUCET = "Faucet|-02.15|+00.91|-01.50"
BASIN = "Sink|-01.90|+00.97|-01.50|SinkBasin"
COUNTER = "CounterTop|-00.08|+01.15|00.00"
FLOOR = "Floor|+00.00|+00.00|+00.00"


def put(emu: Emulator, obj: str, recep: str):
    emu.step("PickupObject", objectId=obj, forceAction=True)
    return emu.step("PutObject", objectId=recep, forceAction=True)


def test_fridge_cools_on_contact_even_with_the_door_left_open(emu):
    emu.step("OpenObject", objectId=FRIDGE, forceAction=True)
    ev = put(emu, APPLE, FRIDGE)
    assert ev.get_object(FRIDGE)["isOpen"] and ev.get_object(APPLE)["temperature"] == "Cold"
    ev = put(emu, APPLE, COUNTER)
    assert ev.get_object(APPLE)["temperature"] == "Cold"  # no decay within an episode (§2.1 obs)


def test_microwave_heats_and_cooks_only_while_closed_and_on(emu):
    emu.step("OpenObject", objectId=MICROWAVE, forceAction=True)
    ev = put(emu, POTATO, MICROWAVE)
    assert ev.get_object(POTATO)["temperature"] == "RoomTemp"
    emu.step("CloseObject", objectId=MICROWAVE, forceAction=True)
    ev = emu.step("ToggleObjectOn", objectId=MICROWAVE, forceAction=True)
    assert ev.get_object(POTATO)["temperature"] == "Hot" and ev.get_object(POTATO)["isCooked"]


def test_microwave_does_not_toast_bread_slices(emu):
    emu.step("SliceObject", objectId=BREAD, forceAction=True)
    piece = f"{BREAD}|BreadSliced_0"
    emu.step("OpenObject", objectId=MICROWAVE, forceAction=True)
    put(emu, piece, MICROWAVE)
    emu.step("CloseObject", objectId=MICROWAVE, forceAction=True)
    ev = emu.step("ToggleObjectOn", objectId=MICROWAVE, forceAction=True)
    assert ev.get_object(piece)["temperature"] == "Hot" and not ev.get_object(piece)["isCooked"]


def test_stove_burner_heats_pot_contents_through_its_knob(emu):
    put(emu, POT, BURNER)
    ev = put(emu, POTATO, POT)
    assert ev.get_object(POTATO)["parentReceptacles"][0] == POT
    ev = emu.step("ToggleObjectOn", objectId=KNOB, forceAction=True)
    assert ev.get_object(POT)["temperature"] == "Hot"
    assert ev.get_object(POTATO)["temperature"] == "Hot" and ev.get_object(POTATO)["isCooked"]


def test_toaster_cooks_bread_slice(emu):
    emu.step("SliceObject", objectId=BREAD, forceAction=True)
    piece = f"{BREAD}|BreadSliced_1"
    ev = put(emu, piece, TOASTER)
    assert ev, ev.metadata["errorMessage"]
    ev = emu.step("ToggleObjectOn", objectId=TOASTER, forceAction=True)
    assert ev.get_object(piece)["isCooked"] and ev.get_object(piece)["temperature"] == "Hot"


def test_coffee_machine_fills_an_empty_mug_with_hot_coffee(emu):
    put(emu, MUG, COFFEE)
    ev = emu.step("ToggleObjectOn", objectId=COFFEE, forceAction=True)
    mug = ev.get_object(MUG)
    assert mug["isFilledWithLiquid"] and mug["fillLiquid"] == "coffee" and mug["temperature"] == "Hot"


def test_running_faucet_cleans_and_fills_what_lies_in_the_basin(emu):
    emu.set_object_state(MUG, isDirty=True)
    put(emu, MUG, BASIN)
    ev = emu.step("ToggleObjectOn", objectId=FAUCET, forceAction=True)
    mug = ev.get_object(MUG)
    assert not mug["isDirty"] and mug["fillLiquid"] == "water"
    # objects elsewhere stay dirty
    emu.step("ToggleObjectOff", objectId=FAUCET, forceAction=True)
    emu.set_object_state("Pot|-01.22|+00.90|-02.36", isDirty=True)
    emu.step("ToggleObjectOn", objectId=FAUCET, forceAction=True)
    assert emu.last_event.get_object(POT)["isDirty"]


def test_slicing_creates_pieces_with_inherited_ids(emu):
    ev = emu.step("SliceObject", objectId=APPLE, forceAction=True)
    assert ev and ev.get_object(APPLE)["isSliced"]
    pieces = [o for o in ev.metadata["objects"] if o["objectId"].startswith(APPLE + "|")]
    n = emu.facts.slices["Apple"][1]
    assert [p["objectId"] for p in pieces] == [f"{APPLE}|AppleSliced_{k}" for k in range(n)]
    assert all(p["objectType"] == "AppleSliced" and p["pickupable"] for p in pieces)
    assert all(p["parentReceptacles"][0] == COUNTER for p in pieces)
    assert set(p["objectId"] for p in pieces) <= set(ev.get_object(COUNTER)["receptacleObjectIds"])


def test_slicing_a_cooked_object_yields_cooked_pieces(emu):
    emu.set_object_state(POTATO, isCooked=True)
    ev = emu.step("SliceObject", objectId=POTATO, forceAction=True)
    pieces = [o for o in ev.metadata["objects"] if o["objectType"] == "PotatoSliced"]
    assert pieces and all(p["isCooked"] for p in pieces)


def test_egg_slices_and_breaks_into_one_cracked_egg(emu):
    ev = emu.step("SliceObject", objectId=EGG, forceAction=True)
    cracked = [o["objectId"] for o in ev.metadata["objects"] if o["objectType"] == "EggCracked"]
    assert cracked == [f"{EGG}|EggCracked_0"]
    e2 = Emulator()
    e2.reset("FloorPlan1")
    ev = e2.step("BreakObject", objectId=EGG, forceAction=True)
    assert ev.get_object(EGG)["isBroken"] and ev.get_object(f"{EGG}|EggCracked_0") is not None


def test_parent_receptacles_include_floor_for_low_objects_and_none_while_held(emu):
    garbage = "GarbageCan|-01.94|00.00|+02.03"
    ev = put(emu, APPLE, garbage)
    assert set(ev.get_object(APPLE)["parentReceptacles"]) == {garbage, FLOOR}
    ev = emu.step("PickupObject", objectId=APPLE, forceAction=True)
    assert ev.get_object(APPLE)["parentReceptacles"] is None
    assert APPLE not in ev.get_object(garbage)["receptacleObjectIds"]


def test_mug_in_coffee_machine_also_lies_on_the_counter(emu):
    ev = put(emu, MUG, COFFEE)
    parents = ev.get_object(MUG)["parentReceptacles"]
    assert parents[0] == COFFEE and "CounterTop|-01.87|+00.95|-01.21" in parents
