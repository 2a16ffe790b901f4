"""The symbolic proposer derives plans from the ontology's rules: no per-task templates in code."""
from __future__ import annotations

import copy

import pytest

from planner.context import build_context
from planner.proposers import get_proposer
from planner.proposers.symbolic import SymbolicProposer
from planner.types import ClassView, FailureContext, Goal, ObjectView, PlanningContext, RuleView, ActionPair, Triplet
from sim.scenes import load_scene_metadata

FREEZER_TTL = """
@prefix sdt: <https://w3id.org/sdt-planner/ontology#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
sdt:Freezer a owl:Class ; rdfs:label "freezer" ; sdt:thorType "Freezer" ;
    rdfs:subClassOf sdt:ThorObject , sdt:MustBeOpenToPlaceReceptacle ,
      [ a owl:Restriction ; owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Receptacle ] ,
      [ a owl:Restriction ; owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Openable ] ,
      [ a owl:Restriction ; owl:onProperty sdt:canContain ; owl:someValuesFrom sdt:WineBottle ] .
sdt:FreezerCoolingRule a owl:NamedIndividual , sdt:InteractionRule ; sdt:placedIn sdt:Freezer ;
    sdt:appliesTo sdt:Coolable ; sdt:producesState sdt:Cold ; sdt:priority 50 ; sdt:requiresClosed true .
"""


def _scene_with_freezer():
    md = load_scene_metadata("FloorPlan17")
    fridge = next(o for o in md["objects"] if o["objectType"] == "Fridge")
    fz = copy.deepcopy(fridge)
    fz["objectType"], fz["objectId"], fz["name"] = "Freezer", "Freezer|+00.50|+00.01|+00.99", "Freezer_1"
    fz["receptacleObjectIds"] = []
    md["objects"].append(fz)
    return md


def test_a_new_cold_source_in_the_ontology_changes_the_plan():
    from sdt_kg import SDT

    sdt = SDT.load(extra_turtle=[FREEZER_TTL])
    sdt.load_scene(_scene_with_freezer(), graph="freezer")
    ctx = build_context(sdt, "Put a chilled bottle of wine on the table")
    plan = [t.to_list() for t in SymbolicProposer().propose(ctx).triplets]
    assert ["PutObject", "WineBottle", "Freezer"] in plan
    assert ["OpenObject", "Freezer", 0] in plan and ["CloseObject", "Freezer", 0] in plan
    assert not any("Fridge" in str(t) for t in plan)


def test_without_the_new_rule_the_fridge_is_used():
    from planner.solver import default_sdt

    sdt = default_sdt()
    sdt.load_scene(_scene_with_freezer(), graph="nofreezer")
    ctx = build_context(sdt, "Put a chilled bottle of wine on the table")
    plan = [t.to_list() for t in SymbolicProposer().propose(ctx).triplets]
    assert ["PutObject", "WineBottle", "Fridge"] in plan


def _ctx(**kw):
    base = dict(
        objects=[ObjectView("Thing|1", "Thing", ["Pickupable"], {}, ["Desk|1"]), ObjectView("Box|1", "Box", ["Receptacle", "Openable"], {"isOpen": False}),
                 ObjectView("Desk|1", "Desk", ["Receptacle"]), ObjectView("Lamp|1", "Lamp", ["Toggleable"])],
        rule_views=[RuleView("BoxWarms", produces=["Hot"], placed_in=["Box"], activated_by=["Lamp"], activator_relation="controls", priority=1)],
        classes={"Box": ClassView("Box", ["Receptacle", "Openable"], ["MustBeOpenToPlaceReceptacle"], accepts=["Thing"]),
                 "Desk": ClassView("Desk", ["Receptacle"], accepts=["Thing"]), "Thing": ClassView("Thing", ["Pickupable"])},
        parsed_goal=Goal("Thing", ["Hot"], "Desk"))
    base.update(kw)
    return PlanningContext("warm the thing", **base)


def test_plan_opens_a_must_open_container_and_switches_a_separate_activator():
    plan = [t.to_list() for t in SymbolicProposer().propose(_ctx()).triplets]
    assert plan == [["PickupObject", "Thing", 0], ["OpenObject", "Box", 0], ["PutObject", "Thing", "Box"], ["CloseObject", "Box", 0],
                    ["ToggleObjectOn", "Lamp", 0], ["ToggleObjectOff", "Lamp", 0], ["OpenObject", "Box", 0],
                    ["PickupObject", "Thing", 0], ["CloseObject", "Box", 0], ["PutObject", "Thing", "Desk"]]


def test_higher_priority_rule_wins_when_its_container_is_present():
    ctx = _ctx()
    ctx.objects.append(ObjectView("Oven|1", "Oven", ["Receptacle"]))
    ctx.classes["Oven"] = ClassView("Oven", ["Receptacle"], accepts=["Thing"])
    ctx.rule_views.append(RuleView("OvenWarms", produces=["Hot"], placed_in=["Oven"], priority=9))
    plan = [t.to_list() for t in SymbolicProposer().propose(ctx).triplets]
    assert ["PutObject", "Thing", "Oven"] in plan and not any("Box" in str(t) for t in plan)


def test_repair_opens_the_closed_container_named_by_the_state():
    ctx = _ctx(holding="Thing|1")
    fix = SymbolicProposer().repair(ctx, Triplet("PutObject", "Thing|1", "Box|1"), "Box|1 is closed", [])
    assert [t.to_list() for t in fix] == [["OpenObject", "Box|1", 0], ["PutObject", "Thing|1", "Box|1"]]


def test_ranker_prefers_opening_the_container_that_holds_the_target():
    failed = ActionPair("PickupObject", "Thing|1")
    fc = FailureContext("x", Triplet("PickupObject", "Thing"), failed, "Target object not found within the specified visibility.", "not_visible",
                        relations=[("Thing|1", "inReceptacle", "Box|1"), ("Box|1", "isOpen", False), ("agent", "isStanding", True),
                                   ("agent", "height", 0.9), ("Thing|1", "height", 1.2)])
    cands = [[ActionPair("Crouch"), failed], [ActionPair("OpenObject", "Box|1"), failed], [ActionPair("LookUp"), failed]]
    assert SymbolicProposer().rank(fc, cands)[0] == 1


def test_ranker_prefers_crouch_for_a_low_object():
    failed = ActionPair("PickupObject", "Thing|1")
    fc = FailureContext("x", Triplet("PickupObject", "Thing"), failed, "Target object not found within the specified visibility.", "not_visible",
                        relations=[("agent", "isStanding", True), ("agent", "height", 0.9), ("Thing|1", "height", 0.3)])
    cands = [[ActionPair("LookUp"), failed], [ActionPair("GoToObject", "Thing|1"), failed], [ActionPair("Crouch"), failed]]
    assert SymbolicProposer().rank(fc, cands)[0] == 2


def test_registry_gives_interchangeable_proposers_by_name():
    assert get_proposer("symbolic").name == "symbolic"
    assert get_proposer("scripted", triplets=[["PickupObject", "Thing", 0]]).name == "scripted"
    with pytest.raises(ValueError, match="symbolic"):
        get_proposer("symbolc")


def test_a_triplet_on_pieces_that_do_not_exist_yet_is_repaired_by_making_them_first():
    from planner.proposers.symbolic import SymbolicProposer
    from planner.types import ClassView, ObjectView, PlanningContext, RuleView, Triplet

    ctx = PlanningContext("put a slice of the thing on the desk",
                          objects=[ObjectView("Thing|1", "Thing"), ObjectView("Blade|1", "Blade"), ObjectView("Desk|1", "Desk")],
                          rule_views=[RuleView("BladeCuts", produces=["Cut"], tools=["Blade"])],
                          classes={"Thing": ClassView("Thing", slices_into="ThingPiece"),
                                   "Desk": ClassView("Desk", accepts=["Blade", "ThingPiece"])})
    rejected = Triplet("PickupObject", "ThingPiece")
    fix = SymbolicProposer().repair(ctx, rejected, "cannot ground 'ThingPiece': the scene has no ThingPiece (nothing has been sliced yet)", [])
    acts = [t.to_list() for t in fix]
    assert ["SliceObject", "Thing", 0] in acts and acts[-1] == rejected.to_list()
    assert acts.index(["PickupObject", "Blade", 0]) < acts.index(["SliceObject", "Thing", 0])
