"""The Action Interpretation Engine, tested with a fake Knowledge and hand-made scenes."""
from __future__ import annotations

import pytest

from planner.grounding import Grounder, GroundingError, parse_slot
from planner.knowledge import AgentState, ObjState, SceneState
from planner.types import ActionPair, Triplet


class FakeKnowledge:
    def classes(self):
        return {"Apple": "", "AppleSliced": "", "Fridge": "", "Toaster": "", "Bread": "", "BreadSliced": "", "ButterKnife": ""}

    def piece_source(self, cls):
        return {"AppleSliced": "Apple", "BreadSliced": "Bread"}.get(cls)

    def is_a(self, cls, marker):
        return cls == "Toaster" and marker == "ObjectSpecificReceptacle"

    def accepts(self, recep, cls):
        return True

    def action_effects(self, action):  # what the ontology's effect templates set, for the actions used here
        return {"PickupObject": frozenset({("object", "isPickedUp", True)}),
                "PutObject": frozenset({("object", "isPickedUp", False)}),
                "OpenObject": frozenset({("object", "isOpen", True)})}.get(action, frozenset())


def scene(*objs, holds=None):
    s = SceneState({o.object_id: o for o in objs}, AgentState(holds=holds))
    for o in objs:
        if o.object_id.count("|") >= 4:
            o.slice_of = o.object_id.rsplit("|", 1)[0]
    return s


def O(oid, dist=1.0, visible=True, **props):
    return ObjState(oid, oid.split("|")[0] if oid.count("|") < 4 else oid.rsplit("|", 1)[1].split("_")[0],
                    {"distance": dist, "isVisible": visible, **props}, pos=(0.0, 0.0, 0.0))


def test_slice_form_is_normalized_to_a_piece_id():
    assert parse_slot("Apple+01.38|+01.04|+03.33|AppleSliced-0") == "Apple|+01.38|+01.04|+03.33|AppleSliced_0"


def test_visible_nearest_instance_is_chosen_then_kept_bound():
    g = Grounder(FakeKnowledge())
    sc = scene(O("Apple|1|1|1", 3.0), O("Apple|2|2|2", 0.5, visible=False), O("Apple|3|3|3", 1.0))
    pair = g.ground(Triplet("PickupObject", "Apple"), sc)
    assert pair.object_id == "Apple|3|3|3"
    g.commit(pair, sc)
    sc.objects["Apple|1|1|1"].props["distance"] = 0.1
    assert g.ground(Triplet("PickupObject", "Apple"), sc).object_id == "Apple|3|3|3"


def test_a_piece_comes_from_the_sliced_source():
    g = Grounder(FakeKnowledge())
    sc = scene(O("Apple|1|1|1", isSliced=True), O("Apple|2|2|2"), O("Apple|1|1|1|AppleSliced_0", 2.0), O("Apple|2|2|2|AppleSliced_0", 0.1))
    g.commit(ActionPair("SliceObject", "Apple|1|1|1"), sc)
    assert g.ground(Triplet("PickupObject", "AppleSliced"), sc).object_id == "Apple|1|1|1|AppleSliced_0"


def test_put_object_uses_the_held_object_and_avoids_a_full_specific_receptacle():
    g = Grounder(FakeKnowledge())
    full = O("Toaster|1|1|1", 0.2)
    full.contains = ["Bread|9|9|9|BreadSliced_1"]
    sc = scene(O("Bread|1|1|1|BreadSliced_0", isPickedUp=True), full, O("Toaster|2|2|2", 2.0), holds="Bread|1|1|1|BreadSliced_0")
    pair = g.ground(Triplet("PutObject", "BreadSliced", "Toaster"), sc)
    assert pair == ActionPair("PutObject", "Bread|1|1|1|BreadSliced_0", "Toaster|2|2|2")


def test_foreign_object_id_maps_to_the_nearest_instance_of_its_type():
    g = Grounder(FakeKnowledge())
    a, b = O("Fridge|+01.00|+00.00|+01.00"), O("Fridge|+05.00|+00.00|+05.00")
    a.pos, b.pos = (1.0, 0.0, 1.0), (5.0, 0.0, 5.0)
    assert g.ground(Triplet("OpenObject", "Fridge|+01.20|+00.00|+00.90"), scene(a, b)).object_id == a.object_id


def test_generic_name_grounds_to_the_present_compound_type():
    g = Grounder(FakeKnowledge())
    assert g.ground(Triplet("PickupObject", "Knife"), scene(O("ButterKnife|1|1|1"))).object_id == "ButterKnife|1|1|1"


def test_unknown_name_raises_with_close_matches():
    g = Grounder(FakeKnowledge())
    with pytest.raises(GroundingError, match="Did you mean: Fridge"):
        g.ground(Triplet("OpenObject", "Fridg"), scene(O("Fridge|1|1|1")))


def test_of_equally_usable_pieces_the_one_the_planner_tracks_is_taken():
    tracked = {"Apple|1|1|1|AppleSliced_3"}
    g = Grounder(FakeKnowledge(), tracked=lambda: tracked)
    sc = scene(O("Apple|1|1|1|AppleSliced_0", 0.5), O("Apple|1|1|1|AppleSliced_3", 0.9))
    assert g.ground(Triplet("PickupObject", "AppleSliced"), sc).object_id == "Apple|1|1|1|AppleSliced_3"
    tracked.clear()  # a model that tracks none of them leaves the choice to visibility and distance
    assert g.ground(Triplet("PickupObject", "AppleSliced"), sc).object_id == "Apple|1|1|1|AppleSliced_0"
