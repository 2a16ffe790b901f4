"""Each fault changes the emulator's world and causes its documented failure and message."""
from __future__ import annotations

from typing import Any

import pytest

from sim.alfred.initial_state import IdMapper, build_initial_state, teleport_action
from sim.alfred.tasks import iter_paper_tasks
from sim.emulator import Emulator
from sim.faults import FAULT_NAMES, PAPER_FAULTS, FaultContext, FaultError, apply_faults, paper_faults, parse_faults

NOT_VISIBLE = "Target object not found within the specified visibility."
NO_POSITION = "No valid positions to place object found"
HAND_FULL = "Agent hand has something in it already! Can't pick up anything else"

PAPER = {p.paper_task_id: p for p in iter_paper_tasks()}


def setup(paper_id: int, faults: str, seed: int = 0) -> tuple[Emulator, list[Any], Any]:
    task = PAPER[paper_id].task
    st = build_initial_state(task)
    emu = Emulator()
    emu.reset(st.metadata)
    emu.step(teleport_action(task.scene.init_action))
    mapper = IdMapper(st.metadata)
    recs = apply_faults(emu, faults, FaultContext.from_task(task, lambda i: mapper.map(i).thor_id), seed=seed)
    return emu, recs, task


def act(emu: Emulator, action: str, oid: str, **kw: Any) -> dict[str, Any]:
    emu.step("GoToObject", objectId=oid)
    return emu.step(action, objectId=oid, **kw).metadata


def test_parse_faults_validates_and_lists_valid_names() -> None:
    assert parse_faults("dirty, in_closed,dirty") == ["dirty", "in_closed"]
    assert parse_faults("none") == [] and parse_faults(None) == []
    assert parse_faults("all") == list(FAULT_NAMES)
    with pytest.raises(FaultError, match="unknown fault.*'wet'.*valid: dirty, in_closed"):
        parse_faults("dirty,wet")


def test_needs_crouch_hides_the_wine_bottle_only_while_low_in_the_fridge() -> None:
    emu, (rec,), _ = setup(9, "needs_crouch")
    bottle = rec.targets[0]
    fridge = next(o["objectId"] for o in emu.last_event.metadata["objects"] if o["objectType"] == "Fridge")
    assert act(emu, "PickupObject", bottle)["lastActionSuccess"]  # on the table it is in plain view
    assert act(emu, "OpenObject", fridge)["lastActionSuccess"]
    assert emu.step("PutObject", objectId=fridge).metadata["lastActionSuccess"]
    m = act(emu, "PickupObject", bottle)
    assert not m["lastActionSuccess"] and NOT_VISIBLE in m["errorMessage"]
    emu.step("Crouch")
    assert emu.step("PickupObject", objectId=bottle).metadata["lastActionSuccess"]
    assert rec.to_dict()["changes"] == [
        {"object_id": bottle, "field": "occluded_when_standing", "before": False, "after": "while in Fridge"}
    ]


def test_needs_crouch_outside_a_cool_task_hides_the_target_everywhere() -> None:
    emu, (rec,), _ = setup(3, "needs_crouch")
    knife = rec.targets[0]
    m = act(emu, "PickupObject", knife)
    assert not m["lastActionSuccess"] and NOT_VISIBLE in m["errorMessage"]
    assert emu.step("Crouch").metadata["lastActionSuccess"]
    emu.step("LookUp", degrees=30)  # the standing pose looked down at the counter; crouched, the knife is level
    assert emu.step("PickupObject", objectId=knife).metadata["lastActionSuccess"]


def test_recep_small_makes_the_drawer_refuse_the_knife() -> None:
    emu, (rec,), task = setup(3, "recep_small")
    drawer = rec.targets[0]
    assert drawer.startswith("Drawer|")
    knife = next(a.object_id for a in task.low_actions if a.action == "PickupObject")
    assert act(emu, "PickupObject", knife)["lastActionSuccess"]
    assert act(emu, "OpenObject", drawer)["lastActionSuccess"]
    m = act(emu, "PutObject", drawer, forceAction=True, placeStationary=True)
    assert not m["lastActionSuccess"] and m["errorMessage"] == NO_POSITION
    other = next(o["objectId"] for o in emu.last_event.metadata["objects"] if o["objectType"] == "Drawer" and o["objectId"] != drawer)
    act(emu, "OpenObject", other)
    assert act(emu, "PutObject", other, forceAction=True)["lastActionSuccess"]  # another drawer still works


def test_recep_full_refuses_any_placement() -> None:
    emu, (rec,), task = setup(9, "recep_full")
    table = rec.targets[0]
    bottle = next(a.object_id for a in task.low_actions if a.action == "PickupObject")
    act(emu, "PickupObject", bottle)
    m = act(emu, "PutObject", table, forceAction=True)
    assert not m["lastActionSuccess"] and m["errorMessage"] == NO_POSITION


def test_in_closed_puts_the_target_in_a_closed_container() -> None:
    emu, (rec,), _ = setup(9, "in_closed")
    bottle = rec.targets[0]
    meta = emu.step("Pass").metadata
    o = next(o for o in meta["objects"] if o["objectId"] == bottle)
    container = next(c for c in meta["objects"] if c["objectId"] == o["parentReceptacles"][0])
    assert container["openable"] and not container["isOpen"]
    m = act(emu, "PickupObject", bottle)
    assert not m["lastActionSuccess"] and NOT_VISIBLE in m["errorMessage"]
    assert act(emu, "OpenObject", container["objectId"])["lastActionSuccess"]
    assert act(emu, "PickupObject", bottle)["lastActionSuccess"]


def test_hand_full_blocks_the_pickup() -> None:
    emu, (rec,), task = setup(9, "hand_full")
    assert emu.step("Pass").metadata["inventoryObjects"][0]["objectId"] == rec.targets[0]
    bottle = next(a.object_id for a in task.low_actions if a.action == "PickupObject")
    m = act(emu, "PickupObject", bottle)
    assert not m["lastActionSuccess"] and HAND_FULL in m["errorMessage"]


def test_dirty_makes_the_mug_dirty() -> None:
    emu, (rec,), _ = setup(10, "dirty")  # "Put a clean mug under the coffee maker"
    meta = emu.step("Pass").metadata
    mugs = [o for o in meta["objects"] if o["objectType"] == "Mug"]
    assert rec.applied and {m["objectId"] for m in mugs} == set(rec.targets)
    assert all(m["isDirty"] for m in mugs)


def test_dirty_does_not_apply_to_an_undirtyable_target() -> None:
    _, (rec,), _ = setup(9, "dirty")
    assert not rec.applied and "no dirtyable WineBottle" in rec.note
    with pytest.raises(FaultError, match="does not apply"):
        task = PAPER[9].task
        emu = Emulator()
        emu.reset(build_initial_state(task).metadata)
        apply_faults(emu, "dirty", FaultContext.from_task(task), strict=True)


def test_appliance_on_blocks_opening_the_microwave() -> None:
    emu, (rec,), _ = setup(6, "appliance_open_or_on")  # heat task: the microwave left on
    mw = rec.targets[0]
    m = act(emu, "OpenObject", mw)
    assert not m["lastActionSuccess"] and m["errorMessage"] == "Target must be OFF to open!"


def test_appliance_on_blocks_turning_the_faucet_on() -> None:
    emu, (rec,), _ = setup(3, "appliance_open_or_on")  # clean task: the faucet left running
    m = act(emu, "ToggleObjectOn", rec.targets[0])
    assert not m["lastActionSuccess"] and m["errorMessage"] == "can't toggle object on if it's already on!"


def test_faults_compose_and_are_seeded() -> None:
    _, a, _ = setup(9, "in_closed,hand_full", seed=3)
    _, b, _ = setup(9, "in_closed,hand_full", seed=3)
    _, c, _ = setup(9, "hand_full", seed=3)
    assert [r.to_dict() for r in a] == [r.to_dict() for r in b]
    assert a[1].to_dict() == c[0].to_dict()  # adding a fault never shifts another's choice
    seeds = {setup(9, "hand_full", seed=s)[1][0].targets[0] for s in range(6)}
    assert len(seeds) > 1


def test_paper_preset_covers_the_14_tasks_with_valid_names() -> None:
    assert sorted(PAPER_FAULTS) == list(range(1, 15))
    for pid, names in PAPER_FAULTS.items():
        assert parse_faults(list(names)) == list(names)
        assert len(names) <= PAPER[pid].paper["paper_no_failure"]  # never more faults than the paper's failures
    assert paper_faults(9) == ["needs_crouch"] and paper_faults(3) == ["recep_small"]
    with pytest.raises(FaultError):
        paper_faults(15)


@pytest.mark.parametrize("paper_id", sorted(k for k, v in PAPER_FAULTS.items() if v))
def test_every_fault_of_the_paper_preset_applies_to_its_task(paper_id: int) -> None:
    _, recs, _ = setup(paper_id, ",".join(PAPER_FAULTS[paper_id]))
    assert [r.name for r in recs if r.applied] == list(PAPER_FAULTS[paper_id]), [r.to_dict() for r in recs]
