"""The resolver chains an enabling step when the natural recovery step is itself refused by C_a."""
from __future__ import annotations

import pytest

from planner.knowledge import Knowledge, SceneState
from planner.proposers.symbolic import SymbolicProposer
from planner.resolver import FailureResolver, candidate_pairs
from planner.solver import default_sdt
from planner.types import ActionPair, Triplet

MW, APPLE = "Microwave|+01.00|+00.90|+00.00", "Apple|+01.00|+01.00|+00.00"


@pytest.fixture()
def sdt():
    s = default_sdt()
    s.load_scene({"objects": [
        {"objectId": MW, "objectType": "Microwave", "openable": True, "isOpen": False, "toggleable": True, "isToggled": True,
         "receptacle": True, "receptacleObjectIds": [APPLE], "visible": True, "distance": 1.0,
         "position": {"x": 1.0, "y": 0.9, "z": 0.0}},
        {"objectId": APPLE, "objectType": "Apple", "pickupable": True, "isPickedUp": False, "parentReceptacles": [MW],
         "visible": False, "distance": 1.0, "position": {"x": 1.0, "y": 1.0, "z": 0.0}},
    ]}, graph="resolver-chain")
    return s


def test_opening_a_switched_on_container_is_chained_after_switching_it_off(sdt):
    k = Knowledge.of(sdt)
    failed = ActionPair("PickupObject", APPLE)
    assert not sdt.check("OpenObject", MW).valid  # the natural recovery step is refused while it is on
    cands = candidate_pairs(sdt, failed, SceneState.read(sdt), k)
    chain = [ActionPair("ToggleObjectOff", MW), ActionPair("OpenObject", MW), failed]
    assert chain in cands


def test_one_resolver_iteration_runs_the_whole_chain_and_no_posture_step(sdt):
    ran: list[list] = []

    def act(pair, phase, navigate):
        ran.append(pair.to_list())
        return True, ""

    r = FailureResolver(sdt, SymbolicProposer(), act, lambda: SceneState.read(sdt), max_iterations=3)
    rec = r.resolve("pick up the apple", Triplet("PickupObject", "Apple"), ActionPair("PickupObject", APPLE),
                    "Target object not found within the specified visibility.")
    assert rec.resolved and rec.iterations == 1
    assert ran == [["ToggleObjectOff", MW, 0], ["OpenObject", MW, 0], ["PickupObject", APPLE, 0]]


def test_a_recovery_pair_that_cannot_make_its_retry_valid_is_not_a_candidate() -> None:
    """Walking to a closed drawer leaves PutObject into it invalid; opening it is the candidate (the paper's knife)."""
    from sim.scenes import load_scene_metadata

    sdt = default_sdt()
    md = load_scene_metadata("FloorPlan1")
    knife = next(o for o in md["objects"] if o["objectType"] == "Knife")
    knife["isPickedUp"], knife["parentReceptacles"] = True, None
    md["inventoryObjects"] = [{"objectId": knife["objectId"], "objectType": "Knife"}]
    drawers = sorted(o["objectId"] for o in md["objects"] if o["objectType"] == "Drawer")
    sdt.load_scene(md, graph="resolver-lookahead")
    failed = ActionPair("PutObject", knife["objectId"], drawers[0])
    pairs = candidate_pairs(sdt, failed, SceneState.read(sdt), Knowledge.of(sdt))
    steps = {(p[0].action, p[0].object_id, p[-1].target_id) for p in pairs if len(p) == 2 and p[-1].target_id != drawers[0]}
    other = drawers[1]
    assert ("OpenObject", other, other) in steps
    assert ("GoToObject", other, other) not in steps
