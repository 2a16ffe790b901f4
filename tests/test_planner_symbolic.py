"""The symbolic proposer derives plans from the ontology's rules: no per-task templates in code."""
from __future__ import annotations

import copy

import pytest

from planner.context import build_context
from planner.proposers import get_proposer
from planner.proposers.symbolic import SymbolicProposer
from planner.types import ActionPair, FailureContext, Goal, Triplet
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


def _context(sdt, instruction, **kw):
    from planner.model.planner import SearchPlanner

    ctx = build_context(sdt, instruction, **kw)
    ctx.planner = SearchPlanner(sdt)
    return ctx


def test_a_new_cold_source_in_the_ontology_changes_the_plan():
    from sdt_kg import SDT

    sdt = SDT.load(extra_turtle=[FREEZER_TTL])
    sdt.load_scene(_scene_with_freezer(), graph="freezer")
    ctx = _context(sdt, "Put a chilled bottle of wine on the table")
    plan = [t.to_list() for t in SymbolicProposer().propose(ctx).triplets]
    assert ["PutObject", _id(plan, "WineBottle"), _id(plan, "Freezer")] in plan
    assert any(t[0] == "CloseObject" and str(t[1]).startswith("Freezer") for t in plan)
    assert not any("Fridge" in str(t) for t in plan)


def _id(plan, type_name):
    return next(x for t in plan for x in t[1:] if isinstance(x, str) and x.split("|", 1)[0] == type_name)


def test_without_the_new_rule_the_fridge_is_used():
    from planner.solver import default_sdt

    sdt = default_sdt()
    sdt.load_scene(_scene_with_freezer(), graph="nofreezer")
    ctx = _context(sdt, "Put a chilled bottle of wine on the table")
    plan = [t.to_list() for t in SymbolicProposer().propose(ctx).triplets]
    assert any(t[0] == "PutObject" and str(t[2]).startswith("Fridge") for t in plan)


def test_plan_opens_closes_and_switches_the_appliance_as_its_preconditions_and_rule_demand():
    from planner.solver import default_sdt

    sdt = default_sdt()
    sdt.policies = frozenset()
    sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="heat")
    ctx = _context(sdt, "x", oracle_goal=Goal("Apple", ["Hot"], "CounterTop"))
    acts = [(t.action, str(t.object).split("|", 1)[0]) for t in SymbolicProposer().propose(ctx).triplets]
    order = [("OpenObject", "Microwave"), ("PutObject", "Apple"), ("CloseObject", "Microwave"), ("ToggleObjectOn", "Microwave"),
             ("ToggleObjectOff", "Microwave"), ("OpenObject", "Microwave"), ("PickupObject", "Apple")]
    at = -1
    for a in order:  # each in turn after the one before it (acts.index raises if one is missing)
        at = acts.index(a, at + 1)
    assert acts[-1] == ("PutObject", "Apple")


def test_repair_plans_again_from_the_current_state():
    from planner.solver import default_sdt

    sdt = default_sdt()
    sdt.policies = frozenset()
    md = load_scene_metadata("FloorPlan1")
    sdt.load_scene(md, graph="repair")
    ctx = _context(sdt, "x", oracle_goal=Goal("Apple", [], "Fridge"))
    fix = [t.to_list() for t in SymbolicProposer().repair(ctx, Triplet("PutObject", "Apple", "Fridge"), "Fridge is closed", [])]
    acts = [t[0] for t in fix]
    assert sorted(acts) == ["OpenObject", "PickupObject", "PutObject"] and acts[-1] == "PutObject"


def test_ranker_prefers_opening_the_container_that_holds_the_target():
    failed = ActionPair("PickupObject", "Thing|1")
    fc = FailureContext("x", Triplet("PickupObject", "Thing"), failed, "Target object not found within the specified visibility.", "not_visible",
                        relations=[("Thing|1", "inReceptacle", "Box|1"), ("Box|1", "isOpen", False), ("agent", "isStanding", True),
                                   ("agent", "height", 0.9), ("Thing|1", "height", 1.2)])
    cands = [[ActionPair("Crouch"), failed], [ActionPair("OpenObject", "Box|1"), failed], [ActionPair("LookUp"), failed]]
    assert SymbolicProposer().rank(fc, cands)[0] == 1


def _hidden(obj_pos, horizon):
    failed = ActionPair("PickupObject", "Thing|1")
    rel = [("agent", "isStanding", True), ("agent", "height", 0.9), ("agent", "position", (0.0, 0.9, 0.0)),
           ("agent", "horizon", horizon), ("Thing|1", "position", obj_pos), ("Thing|1", "height", obj_pos[1])]
    return failed, FailureContext("x", Triplet("PickupObject", "Thing"), failed,
                                  "Target object not found within the specified visibility.", "not_visible", relations=rel)


def test_ranker_crouches_for_a_low_object_the_camera_frames_but_does_not_see():
    failed, fc = _hidden((1.0, 0.3, 0.0), 30.0)  # 52 degrees down: framed standing, so hidden from this height
    cands = [[ActionPair("LookUp"), failed], [ActionPair("GoToObject", "Thing|1"), failed], [ActionPair("Crouch"), failed]]
    assert SymbolicProposer().rank(fc, cands)[0] == 2


def test_ranker_crouches_then_looks_up_where_crouching_loses_a_high_object():
    # the paper's fridge case: crouched, the camera at 0.9 m looks 37 degrees down past a potato at 1.1 m
    failed, fc = _hidden((0.62, 1.1, 0.0), 37.0)
    cands = [[ActionPair("Crouch"), failed], [ActionPair("LookUp"), failed], [ActionPair("GoToObject", "Thing|1"), failed],
             [ActionPair("Crouch"), ActionPair("LookUp"), failed], [ActionPair("Crouch"), ActionPair("LookDown"), failed]]
    assert SymbolicProposer().rank(fc, cands)[0] == 3


def test_a_repair_added_to_the_ontology_table_is_ranked_without_code():
    from dataclasses import replace

    from planner.recovery import Repair, default_recovery

    rk = default_recovery()
    spec = rk.spec("not_toggleable")
    kinds = tuple(replace(k, repairs=(Repair("GoToObject", "focus", 9.0),)) if k is spec else k for k in rk.kinds)
    failed = ActionPair("ToggleObjectOn", "Lamp|1")
    fc = FailureContext("x", Triplet("ToggleObjectOn", "Lamp"), failed, "object is not toggleable", "not_toggleable",
                        recovery=replace(rk, kinds=kinds))
    cands = [[ActionPair("Crouch"), failed], [ActionPair("GoToObject", "Lamp|1"), failed]]
    assert SymbolicProposer().rank(fc, cands)[0] == 1


def test_registry_gives_interchangeable_proposers_by_name():
    assert get_proposer("symbolic").name == "symbolic"
    assert get_proposer("scripted", triplets=[["PickupObject", "Thing", 0]]).name == "scripted"
    with pytest.raises(ValueError, match="symbolic"):
        get_proposer("symbolc")


def test_a_goal_on_pieces_that_do_not_exist_yet_is_planned_by_slicing_with_a_knife_first():
    from planner.solver import default_sdt

    sdt = default_sdt()
    sdt.policies = frozenset({"AlfredKnifePolicy"}) & frozenset(n for spec in sdt.actions.values() for n in spec.policies())
    sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="pieces")
    ctx = _context(sdt, "x", oracle_goal=Goal("Apple", ["Sliced"], "Fridge"))
    acts = [(t.action, str(t.object).split("|", 1)[0]) for t in SymbolicProposer().propose(ctx).triplets]
    assert ("SliceObject", "Apple") in acts
    knives = [i for i, (a, o) in enumerate(acts) if a == "PickupObject" and o in ("Knife", "ButterKnife")]
    assert knives and knives[0] < acts.index(("SliceObject", "Apple"))  # ALFRED's knife policy: a knife in hand


def test_planning_again_from_an_unchanged_state_gives_the_same_plan_without_a_second_search(monkeypatch):
    import planner.model.planner as mp
    from planner.model.search import search
    from planner.solver import default_sdt

    sdt = default_sdt()
    sdt.policies = frozenset()
    sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="again")
    calls = []
    monkeypatch.setattr(mp, "get_engine", lambda name: lambda task: calls.append(task) or search(task))
    planner = mp.SearchPlanner(sdt)
    goal = Goal("Apple", ["Cold"], "CounterTop")
    first, second = planner.plan(goal), planner.plan(goal)
    assert [t.to_list() for t in first.triplets] == [t.to_list() for t in second.triplets] and len(calls) == 1
    sdt.load_scene(load_scene_metadata("FloorPlan2"), graph="again")  # another state: searched again
    planner.plan(Goal("Apple", ["Cold"], "CounterTop"))
    assert len(calls) == 2


def test_the_offline_proposer_plans_the_same_without_the_scene_views_a_prompt_needs():
    from sdt_kg import SDT

    sdt = SDT.load()
    sdt.load_scene(load_scene_metadata("FloorPlan17"), graph="views")
    instruction = "Put a chilled apple on the table"
    full, bare = _context(sdt, instruction), _context(sdt, instruction, views=False)
    assert full.objects and full.classes and not bare.objects and not bare.classes  # nothing a prompt would show
    assert bare.parsed_goal == full.parsed_goal and bare.holding == full.holding
    assert not SymbolicProposer.reads_scene_views
    plans = [[t.to_list() for t in SymbolicProposer().propose(c).triplets] for c in (full, bare)]
    assert plans[0] == plans[1] and plans[0]
