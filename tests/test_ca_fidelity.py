"""C_a answers whether the ai2thor 5.0.0 world would do a step, in the robot's call form.

Each test asks C_a and then runs the same step in the emulator (with the action's
``sdt:thorCallArguments``, after a GoToObject when the SDT says the object is not visible),
and checks both answers against the fact sheet rule they model.
"""
from __future__ import annotations

from typing import Any

import pytest
from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.parserutils import CompValue
from rdflib.term import Literal, URIRef, Variable

from planner.executor import Executor
from planner.resolver import classify
from planner.types import ActionPair
from sdt_kg import SDT
from sdt_kg.conditions import policies_of
from sim.emulator import Emulator
from sim.goals import AlfredActionError, ThorEnvLike


@pytest.fixture(scope="module")
def sdt() -> SDT:
    return SDT.load()


class Twin:
    """The emulator and the SDT side by side, stepped like the planner steps them."""

    def __init__(self, sdt: SDT, scene: str) -> None:
        self.sdt, self.emu, self.scene = sdt, Emulator(), scene
        self.emu.reset(scene)
        self.sdt.load_scene(self.emu.last_event.metadata, graph=scene)
        self.ex = Executor(self.emu, sdt)

    def id(self, object_type: str) -> str:
        return next(o["objectId"] for o in self.emu.last_event.metadata["objects"] if o["objectType"] == object_type)

    def sync(self) -> None:
        self.sdt.sync(self.emu.metadata(), graph=self.scene)

    def check(self, action: str, obj: str, target: str | None = None) -> Any:
        return self.sdt.check(action, obj, target, graph=self.scene)

    def run(self, action: str, obj: str, target: str | None = None) -> tuple[bool, str]:
        nav = target if target is not None else obj
        visible = self.sdt.ask("ASK { ?o sdt:isVisible true }", {"o": self.sdt.scene(self.scene).iri(nav)})
        if action != "GoToObject" and not visible:
            self.ex.execute(ActionPair("GoToObject", nav))
        out = self.ex.execute(ActionPair(action, obj, target))
        return out.success, out.error

    def both(self, action: str, obj: str, target: str | None = None) -> tuple[Any, bool, str]:
        r = self.check(action, obj, target)
        ok, err = self.run(action, obj, target)
        return r, ok, err


def test_opening_an_open_fridge_is_valid_and_a_no_op_as_in_5x(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    fridge = tw.id("Fridge")
    r, ok, _ = tw.both("OpenObject", fridge)
    assert r.valid and not r.no_op and ok
    r, ok, _ = tw.both("OpenObject", fridge)  # fact sheet §3.4: 5.x does not reject it
    assert r.valid and r.no_op and "already open" in r.note and ok


def test_closing_a_closed_drawer_is_valid_and_a_no_op(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    r, ok, _ = tw.both("CloseObject", tw.id("Drawer"))
    assert r.valid and r.no_op and "already closed" in r.note and ok
    assert r.to_dict()["no_op"] is True


def test_go_to_the_held_object_is_a_no_op(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    apple = tw.id("Apple")
    tw.emu.give_to_agent(apple)
    tw.sync()
    r, ok, _ = tw.both("GoToObject", apple)
    assert r.valid and r.no_op and ok


def test_a_sink_whose_instance_is_not_a_receptacle_is_refused_like_the_world(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    apple, sink = tw.id("Apple"), tw.id("Sink")
    assert tw.emu.world.objects[sink]["receptacle"] is False  # fact sheet §1.2: 54 of 74 Sinks
    box = sdt.scene("FloorPlan1")
    assert not sdt.ask("ASK { ?s a sdt:ReceptacleObject }", {"s": box.iri(sink)})
    assert sdt.ask("ASK { ?s a sdt:ReceptacleObject }", {"s": box.iri(f"{sink}|SinkBasin")})
    tw.emu.give_to_agent(apple)
    tw.sync()
    r, ok, err = tw.both("PutObject", apple, sink)
    assert not r.valid and "not a receptacle" in r.explanation
    assert not ok and "NOT a receptacle" in err


def test_put_with_force_action_takes_a_knife_into_the_garbage_can(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    knife, can = tw.id("Knife"), tw.id("GarbageCan")
    tw.emu.give_to_agent(knife)
    tw.sync()
    assert "GarbageCan" not in sdt.receptacles_for("Knife")  # the stricter sensible table says no
    r, ok, _ = tw.both("PutObject", knife, can)  # §3.3 step 7 is skipped with forceAction
    assert r.valid and ok


def test_an_object_specific_receptacle_still_takes_only_its_types(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    apple, toaster = tw.id("Apple"), tw.id("Toaster")
    tw.emu.give_to_agent(apple)
    tw.sync()
    r, ok, err = tw.both("PutObject", apple, toaster)  # §3.3 step 6
    assert not r.valid and "takes only" in r.explanation
    assert not ok and "is not a valid Object Type to be placed in" in err


def test_slicing_an_egg_shut_in_a_closed_fridge_is_refused_like_the_world(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    egg, fridge = tw.id("Egg"), tw.id("Fridge")
    tw.emu.place_object(egg, fridge)
    tw.sync()
    r, ok, err = tw.both("SliceObject", egg)
    assert not r.valid and fridge in r.explanation and "closed" in r.explanation
    assert not ok and "not found within the specified visibility" in err


def test_toggling_a_phone_shut_in_a_closed_drawer_is_refused_like_the_world(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan2")
    phone, drawer = tw.id("CellPhone"), tw.id("Drawer")
    tw.emu.place_object(phone, drawer)
    tw.sync()
    r, ok, err = tw.both("ToggleObjectOn", phone)
    assert not r.valid and drawer in r.explanation
    assert not ok and "not found within the specified visibility" in err


def test_fixed_furniture_overlapping_a_cabinet_is_not_shut_in_it(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan19")
    fridge = tw.id("Fridge")
    box = sdt.scene("FloorPlan19")
    assert any(p == SDT_NS("inReceptacle") for _, p, _ in box.object_triples[fridge])  # the metadata says "in"
    r, ok, _ = tw.both("OpenObject", fridge)
    assert r.valid and ok


def SDT_NS(name: str) -> URIRef:
    return URIRef("https://w3id.org/sdt-planner/ontology#" + name)


def test_a_sliced_source_cannot_be_picked_up_or_sliced_again_in_5x(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    apple = tw.id("Apple")
    r, ok, _ = tw.both("SliceObject", apple)  # raw 5.x: no knife needed (§3.6)
    assert r.valid and ok
    # SliceObject.cs deactivates the source's child transforms: it can no longer be seen (§2.5, §3.1)
    r, ok, err = tw.both("PickupObject", apple)
    assert not r.valid and "has been sliced" in r.explanation
    assert not ok and "not found within the specified visibility" in err
    r, ok, err = tw.both("SliceObject", apple)
    assert not r.valid and "already sliced" in r.explanation
    assert not ok and "not found within the specified visibility" in err
    r, ok, _ = tw.both("PickupObject", f"{apple}|AppleSliced_0")
    assert r.valid and ok


def test_alfreds_knife_rule_is_a_policy_off_for_raw_5x_and_on_for_alfred(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    apple = tw.id("Apple")
    assert policies_of(sdt.actions, "alfred") == frozenset({"AlfredKnifePolicy"})
    assert tw.check("SliceObject", apple).valid
    sdt.policies = policies_of(sdt.actions, "alfred")
    try:
        r = tw.check("SliceObject", apple)
        assert not r.valid and "Knife" in r.explanation and "holds nothing" in r.explanation
    finally:
        sdt.policies = frozenset()
    env = ThorEnvLike(tw.emu)  # ALFRED's task layer enforces it (fact sheet §5.1)
    with pytest.raises(AlfredActionError, match="holding a knife"):
        env.interact("SliceObject", apple)


def test_the_action_search_graph_leaves_out_no_op_steps(sdt: SDT) -> None:
    tw = Twin(sdt, "FloorPlan1")
    drawer = tw.id("Drawer")
    g = sdt.action_search_graph([drawer], ["OpenObject", "CloseObject"], graph="FloorPlan1")
    steps = {(d["action"], d["object"]) for _, d in g.nodes(data=True) if d.get("kind") == "step"}
    assert ("OpenObject", drawer) in steps and ("CloseObject", drawer) not in steps


def test_no_valid_positions_is_its_own_failure_class() -> None:
    from planner.fidelity import Trial

    assert classify("No valid positions to place object found") == "no_valid_position"
    t = Trial("FloorPlan1", 0, "PutObject", "A|1", "B|1", True, False, False, error="No valid positions to place object found")
    assert t.capacity and not t.agrees  # counted apart from the agreement by the harness


# -- the templates stay in the SPARQL subset the planning compiler evaluates -----------------

_ALLOWED_NODES = {"AskQuery", "Project", "Filter", "BGP", "Join", "ConditionalAndExpression", "Builtin_NOTEXISTS",
                  "GroupGraphPatternSub", "TriplesBlock", "RelationalExpression"}


def _walk(node: Any, where: str) -> None:
    if isinstance(node, CompValue):
        assert node.name in _ALLOWED_NODES, f"{where}: {node.name} is outside the template subset"
        if node.name == "RelationalExpression":
            terms = (node["expr"], node["other"])
            assert all(isinstance(t, (Variable, URIRef, Literal)) for t in terms), f"{where}: arithmetic in a comparison"
            if node["op"] not in ("=", "!="):  # an ordering only against a constant (camera limits)
                assert any(isinstance(t, Literal) for t in terms), f"{where}: {node['op']} between two variables"
        for k, v in node.items():
            if k not in ("_vars", "PV", "datasetClause"):
                _walk(v, where)
    elif isinstance(node, (list, tuple)):
        if node and all(isinstance(t, (Variable, URIRef, Literal)) for t in node) and len(node) % 3 == 0:
            return  # triples: plain terms only (no property paths)
        for v in node:
            _walk(v, where)
    else:
        assert isinstance(node, (Variable, URIRef, Literal, str, type(None))), f"{where}: {node!r} is not a plain term"


def test_every_ask_template_stays_in_the_compilable_sparql_subset(sdt: SDT) -> None:
    ns = {"sdt": "https://w3id.org/sdt-planner/ontology#", "rdfs": "http://www.w3.org/2000/01/rdf-schema#"}
    templates = []
    for spec in sdt.actions.values():
        templates += [(f"{spec.name}: {p.label}", p.ask) for p in spec.parts + spec.no_ops]
        templates += [(f"{spec.name} ({n}): {p.label}", p.ask) for n, p in spec.policy_parts]
    assert len(templates) > 20
    for where, ask in templates:
        _walk(prepareQuery(ask, initNs=ns).algebra, where)


@pytest.mark.parametrize("ask", [
    "ASK { ?object sdt:a ?b OPTIONAL { ?b sdt:c ?d } }",
    "ASK { ?object sdt:a ?b BIND(?b AS ?c) }",
    "ASK { { ?object sdt:a ?b } UNION { ?object sdt:c ?b } }",
    "ASK { ?agent sdt:cameraHorizon ?h . FILTER (?h + 30 > 60) }",
    "ASK { ?object sdt:a/sdt:b ?c }",
])
def test_the_subset_check_rejects_what_the_compiler_cannot_evaluate(ask: str) -> None:
    with pytest.raises(AssertionError):
        _walk(prepareQuery(ask, initNs={"sdt": "https://w3id.org/sdt-planner/ontology#"}).algebra, ask)
