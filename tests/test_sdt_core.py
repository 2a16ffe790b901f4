"""C_a, explanations, resolution, SPARQL and sync of the SDT on real AI2-THOR scenes."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from sdt_kg import SDT, SDTError, SDTQueryError, UnknownNameError
from sdt_kg.namespaces import scene_graph
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, hold, set_state

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def kitchen() -> dict:
    return load_scene_metadata("FloorPlan1")


@pytest.fixture(scope="module")
def sdt(kitchen: dict) -> SDT:
    s = SDT.load(backend="oxigraph", reasoner="hermit")
    s.load_scene(kitchen)
    return s


def ids(md: dict, t: str) -> str:
    return find(md, t)["objectId"]


# -- explanations on real scenes ---------------------------------------------------------

def test_put_into_closed_fridge_says_it_must_be_opened(sdt: SDT, kitchen: dict) -> None:
    apple, fridge = ids(kitchen, "Apple"), ids(kitchen, "Fridge")
    sdt.load_scene(hold(kitchen, apple), graph="held")
    r = sdt.check("PutObject", apple, fridge, graph="held")
    assert not r.valid
    assert r.explanation == f"{fridge} is closed; PutObject into it requires it open: OpenObject {fridge} first"
    assert r.failed_parts == ("target is open if it must be",)


def test_put_into_open_fridge_is_valid(sdt: SDT, kitchen: dict) -> None:
    apple, fridge = ids(kitchen, "Apple"), ids(kitchen, "Fridge")
    md = set_state(hold(kitchen, apple), fridge, isOpen=True, openness=1.0)
    sdt.load_scene(md, graph="open")
    r = sdt.check("PutObject", apple, fridge, graph="open")
    assert r.valid and bool(r) and r.explanation == ""


def test_pickup_with_full_hand_names_the_held_object(sdt: SDT, kitchen: dict) -> None:
    apple, mug = ids(kitchen, "Apple"), ids(kitchen, "Mug")
    sdt.load_scene(hold(kitchen, apple), graph="held")
    r = sdt.check("PickupObject", mug, graph="held")
    assert not r.valid
    assert apple in r.explanation and "empty hand" in r.explanation
    assert r.failed == ["hand is empty"]


def test_pickup_with_empty_hand_is_valid(sdt: SDT, kitchen: dict) -> None:
    assert sdt.check("PickupObject", ids(kitchen, "Mug"), graph="FloorPlan1").valid


def test_slicing_a_mug_says_it_is_not_sliceable(sdt: SDT, kitchen: dict) -> None:
    mug = ids(kitchen, "Mug")
    r = sdt.check("SliceObject", mug, graph="FloorPlan1")
    assert not r.valid
    assert r.explanation.startswith(f"{mug} is a Mug, which cannot be sliced")


def test_slicing_an_apple_needs_a_held_knife_under_alfreds_policy(sdt: SDT, kitchen: dict) -> None:
    apple, knife = ids(kitchen, "Apple"), ids(kitchen, "Knife")
    assert sdt.check("SliceObject", apple, graph="FloorPlan1").valid  # raw 5.x checks no tool (fact sheet §3.6)
    sdt.policies = frozenset({"AlfredKnifePolicy"})
    try:
        r = sdt.check("SliceObject", apple, graph="FloorPlan1")
        assert not r.valid and "Knife" in r.explanation and "holds nothing" in r.explanation
        sdt.load_scene(hold(kitchen, knife), graph="knife")
        assert sdt.check("SliceObject", apple, graph="knife").valid
    finally:
        sdt.policies = frozenset()


def test_toggle_on_open_microwave_says_close_it_first(sdt: SDT, kitchen: dict) -> None:
    mw = ids(kitchen, "Microwave")
    sdt.load_scene(set_state(kitchen, mw, isOpen=True, openness=1.0), graph="mwopen")
    r = sdt.check("ToggleObjectOn", mw, graph="mwopen")
    assert not r.valid
    assert r.explanation == f"{mw} is open; a Microwave must be closed before it is switched on: CloseObject {mw} first"
    assert sdt.check("ToggleObjectOn", mw, graph="FloorPlan1").valid


def test_stove_burner_is_switched_by_its_knob(sdt: SDT, kitchen: dict) -> None:
    knob = find(kitchen, "StoveKnob")
    burner = knob["controlledObjects"][0]
    r = sdt.check("ToggleObjectOn", burner, graph="FloorPlan1")
    assert not r.valid and knob["objectId"] in r.explanation
    assert sdt.check("ToggleObjectOn", knob["objectId"], graph="FloorPlan1").valid


def test_pickup_from_closed_drawer_names_the_drawer(sdt: SDT, kitchen: dict) -> None:
    knife = find(kitchen, "Knife")
    drawer = knife["parentReceptacles"][0]
    r = sdt.check("PickupObject", knife["objectId"], graph="FloorPlan1")
    assert not r.valid and f"inside {drawer}, which is closed" in r.explanation


def test_visibility_is_not_a_precondition(sdt: SDT, kitchen: dict) -> None:
    mug = ids(kitchen, "Mug")
    sdt.load_scene(set_state(kitchen, mug, visible=False, isInteractable=False), graph="hidden")
    assert sdt.check("PickupObject", mug, graph="hidden").valid
    assert sdt.ask("ASK { ?m sdt:objectType 'Mug' ; sdt:isVisible false }")


def test_recovery_actions_follow_agent_posture(sdt: SDT) -> None:
    ev = json.loads((DATA / "example_event_metadata.json").read_text())
    sdt.load_scene(ev, graph="ev")
    assert sdt.check("Crouch", graph="ev").valid and not sdt.check("Stand", graph="ev").valid
    ev2 = copy.deepcopy(ev)
    ev2["agent"]["cameraHorizon"] = 60.0
    sdt.sync(ev2, graph="ev")
    r = sdt.check("LookDown", graph="ev")
    assert not r.valid and "60 degrees" in r.explanation
    assert sdt.check("LookUp", graph="ev").valid


# -- resolution and errors ---------------------------------------------------------------

def test_type_names_and_synonyms_resolve_to_scene_instances(sdt: SDT, kitchen: dict) -> None:
    fridge = ids(kitchen, "Fridge")
    assert sdt.resolve("Fridge", "FloorPlan1") == [fridge]
    assert sdt.resolve("fridge", "FloorPlan1") == [fridge]
    drawers = sdt.resolve("Drawer", "FloorPlan1")
    assert len(drawers) == sum(o["objectType"] == "Drawer" for o in kitchen["objects"])
    r = sdt.check("OpenObject", "Fridge", graph="FloorPlan1")
    assert r.valid and r.object_id == fridge


def test_paper_slice_form_resolves_to_the_piece(sdt: SDT, kitchen: dict) -> None:
    apple = find(kitchen, "Apple")
    piece = copy.deepcopy(apple)
    piece.update(objectId=apple["objectId"] + "|AppleSliced_0", objectType="AppleSliced", sliceable=False)
    md = copy.deepcopy(kitchen)
    md["objects"].append(piece)
    sdt.load_scene(md, graph="piece")
    t, x, y, z = apple["objectId"].split("|")
    assert sdt.resolve(f"{t}{x}|{y}|{z}|AppleSliced-0", "piece") == [piece["objectId"]]
    assert sdt.ask(f"ASK {{ ?p sdt:objectId '{piece['objectId']}' ; sdt:sliceOf ?s . ?s sdt:objectId '{apple['objectId']}' }}")


def test_unknown_object_lists_close_matches(sdt: SDT) -> None:
    with pytest.raises(UnknownNameError) as e:
        sdt.check("OpenObject", "Frige", graph="FloorPlan1")
    assert "Frige" in str(e.value) and "Fridge" in e.value.close_matches


def test_type_absent_from_scene_says_so(sdt: SDT) -> None:
    with pytest.raises(UnknownNameError, match="no instance"):
        sdt.check("PickupObject", "Laptop", graph="FloorPlan1")


def test_unknown_action_lists_close_matches(sdt: SDT, kitchen: dict) -> None:
    with pytest.raises(UnknownNameError) as e:
        sdt.check("PickUpObject", ids(kitchen, "Mug"), graph="FloorPlan1")
    assert "PickupObject" in e.value.close_matches


def test_put_without_target_is_an_error(sdt: SDT, kitchen: dict) -> None:
    with pytest.raises(SDTError, match="needs a target"):
        sdt.check("PutObject", ids(kitchen, "Apple"), graph="FloorPlan1")


# -- SPARQL ------------------------------------------------------------------------------

def test_select_returns_python_values(sdt: SDT, kitchen: dict) -> None:
    rows = sdt.select("SELECT ?id ?open WHERE { ?f a sdt:Fridge ; sdt:objectId ?id ; sdt:isOpen ?open }")
    assert {"id": ids(kitchen, "Fridge"), "open": False} in rows


def test_queries_see_the_inferred_closure(sdt: SDT) -> None:
    assert sdt.ask("ASK { sdt:Mug rdfs:subClassOf sdt:PickupableObject }")
    assert sdt.ask("ASK { sdt:Fridge sdt:accepts sdt:Apple }")
    assert not sdt.ask("ASK { sdt:Fridge sdt:affords sdt:Pickupable }")


def test_bindings_are_substituted(sdt: SDT) -> None:
    from sdt_kg.namespaces import SDT as NS

    rows = sdt.select("SELECT ?d WHERE { ?c sdt:affords ?d }", bindings={"c": NS.Mug})
    assert {"d": NS.Pickupable} in rows


def test_construct_returns_a_graph(sdt: SDT) -> None:
    g = sdt.construct("CONSTRUCT { ?f sdt:isOpen ?o } WHERE { ?f a sdt:Fridge ; sdt:isOpen ?o }")
    rows = sdt.select("SELECT ?f ?o WHERE { ?f a sdt:Fridge ; sdt:isOpen ?o }")
    assert rows and {(s, o.toPython()) for s, _, o in g} == {(r["f"], r["o"]) for r in rows}


def test_malformed_sparql_raises_with_the_parser_message(sdt: SDT) -> None:
    with pytest.raises(SDTQueryError) as e:
        sdt.select("SELEC ?x WHERE { ?x ?p ?o }")
    assert "SELEC" in str(e.value) and e.value.message


# -- sync --------------------------------------------------------------------------------

def _scene_triples(s: SDT, graph: str) -> set:
    return set(s.store.triples(scene_graph(graph)))


def _steps(kitchen: dict) -> list[dict]:
    apple, fridge, knife = ids(kitchen, "Apple"), ids(kitchen, "Fridge"), ids(kitchen, "Knife")
    s1 = set_state(kitchen, fridge, isOpen=True, openness=1.0)
    s2 = hold(s1, apple)
    s3 = copy.deepcopy(s2)  # slicing: the source disappears, pieces appear
    src = find(s3, "Apple")
    s3["objects"] = [o for o in s3["objects"] if o["objectId"] != apple]
    s3["inventoryObjects"] = [{"objectId": knife, "objectType": "Knife"}]
    for n in range(3):
        p = copy.deepcopy(src)
        p.update(objectId=f"{apple}|AppleSliced_{n}", objectType="AppleSliced", isPickedUp=False,
                 parentReceptacles=["CounterTop|-00.08|+01.15|00.00"], sliceable=False)
        s3["objects"].append(p)
    for o in s3["objects"]:
        if o["objectId"] == knife:
            o["isPickedUp"], o["parentReceptacles"] = True, None
    return [s1, s2, s3]


@pytest.mark.parametrize("backend", ["oxigraph", "rdflib"])
def test_sync_equals_rebuild(backend: str, kitchen: dict) -> None:
    live = SDT.load(backend=backend, reasoner="hermit")
    live.load_scene(kitchen, graph="g")
    for md in _steps(kitchen):
        live.sync(md, graph="g")
        fresh = SDT.load(backend=backend, reasoner="hermit")
        fresh.load_scene(md, graph="g")
        assert _scene_triples(live, "g") == _scene_triples(fresh, "g")


def test_sync_touches_only_changed_fields(sdt: SDT, kitchen: dict) -> None:
    sdt.load_scene(kitchen, graph="delta")
    fridge = ids(kitchen, "Fridge")
    stats = sdt.sync(set_state(kitchen, fridge, isOpen=True, openness=1.0), graph="delta")
    assert (stats.added, stats.removed) == (2, 2)  # isOpen and openness, old and new
    assert sdt.sync(set_state(kitchen, fridge, isOpen=True, openness=1.0), graph="delta") == type(stats)(0, 0)


def test_sync_of_sliced_scene_adds_pieces_and_drops_source(sdt: SDT, kitchen: dict) -> None:
    sdt.load_scene(kitchen, graph="slice")
    s3 = _steps(kitchen)[2]
    sdt.sync(s3, graph="slice")
    apple = ids(kitchen, "Apple")
    assert apple not in sdt.objects("slice")
    assert len(sdt.resolve("AppleSliced", "slice")) == 3
    assert sdt.check("PickupObject", "AppleSliced", graph="slice").valid is False  # knife in hand


# -- backends ----------------------------------------------------------------------------

QUERIES = [
    "SELECT ?c WHERE { ?c rdfs:subClassOf sdt:PickupableObject } ORDER BY ?c",
    "SELECT ?r ?t WHERE { ?r sdt:accepts ?t } ORDER BY ?r ?t",
    "SELECT ?id WHERE { ?o sdt:inReceptacle ?r ; sdt:objectId ?id . ?r a sdt:Drawer } ORDER BY ?id",
    "SELECT ?k ?b WHERE { ?k sdt:controls ?b } ORDER BY ?k",
    "SELECT (COUNT(?o) AS ?n) WHERE { ?o a sdt:ThorObject }",
    "SELECT ?id ?x WHERE { ?o sdt:objectId ?id ; sdt:posX ?x } ORDER BY ?id",
]


def test_backends_give_equal_answers(kitchen: dict) -> None:
    answers = []
    for backend in ("oxigraph", "rdflib"):
        s = SDT.load(backend=backend, reasoner="hermit")
        s.load_scene(kitchen)
        res = [s.select(q) for q in QUERIES]
        res.append([s.check(a, o, t).to_dict() for a, o, t in [
            ("OpenObject", "Fridge", None), ("PickupObject", "Knife", None), ("SliceObject", "Mug", None),
            ("PutObject", "Apple", "Fridge"), ("ToggleObjectOn", "StoveBurner", None)]])
        answers.append(res)
    assert all(len(r) > 0 for r in answers[0][:5])
    assert answers[0] == answers[1]


# -- sync over random action sequences -----------------------------------------------------

_WALK_ACTIONS = ("GoToObject", "PickupObject", "PutObject", "OpenObject", "CloseObject",
                 "ToggleObjectOn", "ToggleObjectOff", "SliceObject", "Crouch", "Stand")


def _random_walk(scene: str, seed: int, steps: int):  # type: ignore[no-untyped-def]
    """Metadata after each of ``steps`` random emulator actions (failed actions included)."""
    import random

    from sim.emulator import Emulator

    rng = random.Random(seed)
    emu = Emulator()
    ev = emu.reset(scene)
    yield ev.metadata
    for _ in range(steps):
        objs = ev.metadata["objects"]
        action = rng.choice(_WALK_ACTIONS)
        kwargs = {} if action in ("Crouch", "Stand") else {"objectId": rng.choice(objs)["objectId"]}
        if action != "GoToObject" and kwargs and rng.random() < 0.5:
            kwargs["forceAction"] = True
        try:
            ev = emu.step(dict(action=action, **kwargs))
        except ValueError:  # an argument the emulator refuses: no step
            continue
        yield ev.metadata


@pytest.mark.parametrize("scene,seed", [("FloorPlan1", 1), ("FloorPlan30", 3)])
def test_a_triple_the_delta_removes_is_the_object_it_reported_added(scene: str, seed: int) -> None:
    from sdt_kg.abox import SceneABox

    s = SDT.load()
    box = SceneABox("walk", s.types_of)
    live: dict[int, object] = {}  # id → the triple object reported added and not removed since
    for md in _random_walk(scene, seed, 40):
        added, removed = box.delta(md)
        for t in removed:
            assert live.pop(id(t), None) is t, t
        live.update((id(t), t) for t in added)
    assert {id(t) for t in box.all_triples()} == set(live)


@pytest.mark.parametrize("scene,seed", [("FloorPlan1", 1), ("FloorPlan1", 2), ("FloorPlan30", 3),
                                        ("FloorPlan201", 4), ("FloorPlan301", 5), ("FloorPlan401", 6)])
def test_field_level_delta_equals_rebuild_over_random_action_sequences(scene: str, seed: int) -> None:
    from sdt_kg.abox import SceneABox

    s = SDT.load(reasoner="hermit")
    live = None
    successes = 0
    for n, md in enumerate(_random_walk(scene, seed, 40)):
        if live is None:
            s.load_scene(md, graph="walk")
            live = s.scene("walk")
            continue
        successes += bool(md.get("lastActionSuccess")) and md.get("lastAction") != "GoToObject"
        before = live.all_triples()
        stats = s.sync(md, graph="walk")
        after = live.all_triples()
        fresh = SceneABox("walk", s.types_of)
        fresh.delta(md)
        assert after - live.derived == fresh.all_triples()
        for oid, ts in live.object_triples.items():  # the groups an object keeps still add up to a rebuild
            assert ts == fresh.object_triples[oid], oid
            assert ts == set().union(*live._parts[oid]), oid
        assert (stats.added, stats.removed) == (len(after - before), len(before - after))
        if n % 10 == 0:
            assert set(s.store.triples(scene_graph("walk"))) == after
    assert set(s.store.triples(scene_graph("walk"))) == live.all_triples()
    assert successes >= 3, "the walk should change more than the agent's position"


def test_delta_sees_a_list_edited_in_place(sdt: SDT, kitchen: dict) -> None:
    md = copy.deepcopy(kitchen)
    sdt.load_scene(md, graph="inplace")
    fridge = find(md, "Fridge")
    apple = ids(md, "Apple")
    fridge.setdefault("receptacleObjectIds", [])
    if fridge["receptacleObjectIds"] is None:
        fridge["receptacleObjectIds"] = []
    sdt.sync(md, graph="inplace")
    fridge["receptacleObjectIds"].append(apple)  # the same list object, mutated
    stats = sdt.sync(md, graph="inplace")
    assert stats.added == 1
    assert sdt.ask("ASK { ?f sdt:contains ?a . ?a sdt:objectId ?id }", {"id": __import__("rdflib").Literal(apple)})


def test_navigation_sync_rebuilds_only_distance_and_visibility(sdt: SDT, kitchen: dict) -> None:
    md = copy.deepcopy(kitchen)
    sdt.load_scene(md, graph="nav")
    for o in md["objects"]:
        o["distance"] = float(o.get("distance") or 0.0) + 1.0
    stats = sdt.sync(md, graph="nav")
    with_distance = sum(1 for o in kitchen["objects"] if o.get("distance") is not None)
    assert (stats.added, stats.removed) == (len(md["objects"]), with_distance)


# -- loading -------------------------------------------------------------------------------

def test_warm_load_from_the_snapshot_equals_a_turtle_load(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from sdt_kg.canonical import same_graph
    from sdt_kg.namespaces import INFERRED_GRAPH

    monkeypatch.setenv("SDT_CACHE_DIR", str(tmp_path))
    cold = SDT.load(reasoner="none")  # parses the Turtle and writes the snapshot
    assert len(list(tmp_path.glob("tbox-*.nq"))) == 1
    warm = SDT.load(reasoner="none")
    assert warm._tbox is None, "the warm load parsed Turtle"
    assert same_graph(warm.tbox, cold.tbox)  # the TBox read back from the store, blank nodes and all
    assert set(warm.store.triples(INFERRED_GRAPH)) == set(cold.store.triples(INFERRED_GRAPH))  # no blank nodes
    assert warm.actions == cold.actions and warm.label_index() == cold.label_index()
    assert warm.types_of("Fridge") == cold.types_of("Fridge")


def test_a_damaged_snapshot_is_rebuilt_from_the_turtle(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDT_CACHE_DIR", str(tmp_path))
    SDT.load(reasoner="none")
    snap = next(tmp_path.glob("tbox-*.nq"))
    snap.write_bytes(b"<not n-quads")
    s = SDT.load(reasoner="none")
    assert s._tbox is not None and "PutObject" in s.actions
    assert snap.read_bytes().startswith(b"<https://")  # rewritten


def test_cache_keeps_only_the_newest_entries(tmp_path: Path) -> None:
    import os

    from sdt_kg.reasoning import prune_cache

    for i in range(12):
        f = tmp_path / f"closure-{i:02d}.json"
        f.write_text("{}")
        os.utime(f, (1000 + i, 1000 + i))
    (tmp_path / "tbox-x.nq").write_text("")
    gone = prune_cache(tmp_path, "closure-*.json", keep=8)
    assert sorted(p.name for p in gone) == [f"closure-{i:02d}.json" for i in range(4)]
    assert len(list(tmp_path.glob("closure-*.json"))) == 8 and (tmp_path / "tbox-x.nq").exists()


def test_instances_are_typed_with_object_classes_not_the_category_root(sdt: SDT, kitchen: dict) -> None:
    sdt.load_scene(kitchen, graph="types")
    g = f"<{scene_graph('types')}>"
    assert not sdt.ask(f"ASK {{ GRAPH {g} {{ ?x a sdt:ObjectCategory }} }}")
    # the categories the C_a templates test stay (a Fridge must be open to place into)
    assert sdt.ask(f"ASK {{ GRAPH {g} {{ ?x a sdt:Fridge , sdt:MustBeOpenToPlaceReceptacle , sdt:ColdSource , sdt:ThorObject }} }}")
    assert not sdt.ask(f"ASK {{ GRAPH {g} {{ ?x a ?c . ?c rdfs:subClassOf* sdt:Disposition }} }}")


def test_reloading_a_scene_after_many_writes_answers_as_on_a_fresh_store(kitchen: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    import sdt_kg.store as store

    fresh = SDT.load(backend="oxigraph", reasoner="none")
    fresh.load_scene(kitchen, graph="episode")
    churned = SDT.load(backend="oxigraph", reasoner="none")
    monkeypatch.setattr(store, "REBUILD_AFTER_WRITES", 10)  # every reload rebuilds the in-memory store
    for _ in range(3):
        churned.load_scene(kitchen, graph="episode")
    assert churned.store._writes < 10 * len(list(churned.store.triples(scene_graph("episode"))))
    q = "SELECT ?s ?p ?o WHERE { ?s ?p ?o }"
    assert sorted(map(str, churned.store.triples(scene_graph("episode")))) == sorted(map(str, fresh.store.triples(scene_graph("episode"))))
    assert len(churned.select(q)) == len(fresh.select(q))
    assert churned.check("OpenObject", "Fridge").valid == fresh.check("OpenObject", "Fridge").valid


def test_reloading_a_scene_over_its_synced_state_leaves_exactly_the_reloaded_scene(kitchen: dict) -> None:
    live = SDT.load(backend="oxigraph", reasoner="none")
    live.load_scene(kitchen, graph="g")
    for md in _steps(kitchen):
        live.sync(md, graph="g")
    live.load_scene(kitchen, graph="g")  # the next annotation of a trajectory starts from the same scene
    fresh = SDT.load(backend="oxigraph", reasoner="none")
    fresh.load_scene(kitchen, graph="g")
    assert _scene_triples(live, "g") == _scene_triples(fresh, "g")
    other = load_scene_metadata("FloorPlan2")
    live.load_scene(other, graph="g")  # another scene: replaced as a whole
    fresh.load_scene(other, graph="g")
    assert _scene_triples(live, "g") == _scene_triples(fresh, "g")


def test_a_removed_triple_leaves_the_store_whether_or_not_it_is_the_object_that_was_added() -> None:
    from rdflib import Literal, URIRef

    from sdt_kg.store import OxigraphStore

    store, g = OxigraphStore(), URIRef("https://example.org/g")
    s, p = URIRef("https://example.org/s"), URIRef("https://example.org/p")
    added = [(s, p, Literal(1.5)), (s, p, URIRef("https://example.org/o"))]
    store.add(g, added)
    store.remove(g, [added[0]])  # the very object added (its quad is remembered)
    assert set(store.triples(g)) == {added[1]}
    store.remove(g, [(URIRef(str(s)), URIRef(str(p)), URIRef("https://example.org/o"))])  # an equal, new object
    assert set(store.triples(g)) == set()
    store.add(g, added)
    store.clear(g)
    store.add(g, added[:1])
    store.remove(g, added)  # one no longer there, one added again after the clear
    assert set(store.triples(g)) == set()
