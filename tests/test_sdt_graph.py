"""The ActionSearch Graph: valid steps only, and the relations the failure resolver walks."""
from __future__ import annotations

import pytest

from sdt_kg import SDT
from sdt_kg.action_graph import valid_steps
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, hold


@pytest.fixture(scope="module")
def sdt() -> SDT:
    s = SDT.load(reasoner="hermit")
    s.load_scene(load_scene_metadata("FloorPlan1"))
    return s


def test_knife_in_closed_drawer_offers_opening_the_drawer(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    knife = find(md, "Knife")
    drawer = knife["parentReceptacles"][0]
    g = sdt.action_search_graph([knife["objectId"]])
    steps = valid_steps(g)
    assert ("OpenObject", drawer, None) in steps
    assert ("PickupObject", knife["objectId"], None) not in steps  # C_a fails: drawer closed
    assert g.has_edge(("object", knife["objectId"]), ("object", drawer), key="inReceptacle")
    for _, d in g.nodes(data=True):
        if d["kind"] == "step":
            assert d["check"].valid


def test_same_type_alternatives_are_linked(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    drawers = [o["objectId"] for o in md["objects"] if o["objectType"] == "Drawer"]
    g = sdt.action_search_graph([drawers[0]], actions=["OpenObject"])
    alts = {v[1] for _, v, k in g.out_edges(("object", drawers[0]), keys=True) if k == "sameType"}
    assert alts == set(drawers[1:])
    assert {s[1] for s in valid_steps(g)} == set(drawers)


def test_knob_controls_burner_and_only_the_knob_toggles(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    knob = find(md, "StoveKnob")
    burner = knob["controlledObjects"][0]
    g = sdt.action_search_graph([burner], actions=["ToggleObjectOn"])
    assert g.has_edge(("object", knob["objectId"]), ("object", burner), key="controls")
    steps = valid_steps(g)
    assert ("ToggleObjectOn", knob["objectId"], None) in steps
    assert ("ToggleObjectOn", burner, None) not in steps


def test_put_targets_are_grounded_over_graph_objects(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    apple, fridge = find(md, "Apple")["objectId"], find(md, "Fridge")["objectId"]
    sdt.load_scene(hold(md, apple), graph="held")
    g = sdt.action_search_graph([apple, fridge], actions=["PutObject", "OpenObject"], graph="held",
                                include_invalid=True)
    put = g.nodes[("step", "PutObject", apple, fridge)]
    assert not put["valid"] and "closed" in put["explanation"]
    assert g.nodes[("step", "OpenObject", fridge, None)]["valid"]


def test_recovery_actions_hang_off_the_agent(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    g = sdt.action_search_graph([find(md, "Mug")["objectId"]], actions=["Crouch", "LookDown"], graph="FloorPlan1")
    assert ("step", "Crouch", None, None) in g and g.has_edge(("agent",), ("step", "Crouch", None, None))
