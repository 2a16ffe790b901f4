"""The planner's scene snapshot (``SceneState.read``) over an SDT's in-memory ABox, across syncs."""
from __future__ import annotations

import pytest

from planner.knowledge import SceneState, _obj_state
from sdt_kg import SDT
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, set_state


@pytest.fixture(scope="module")
def sdt() -> SDT:
    return SDT.load(backend="oxigraph", reasoner="hermit")


def _rebuilt(sdt: SDT) -> dict:
    """Every object's snapshot built from its triples alone (what a read without remembered groups gives)."""
    box = sdt.scene()
    return {oid: _obj_state(oid, box.types[oid], ts) for oid, ts in box.object_triples.items()}


def test_a_snapshot_shares_an_unchanged_object_and_rebuilds_a_changed_one(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    sdt.load_scene(md, graph="snap")
    fridge, apple = find(md, "Fridge")["objectId"], find(md, "Apple")["objectId"]
    before = SceneState.read(sdt)
    was_open = before.objects[fridge].get("isOpen")
    sdt.sync(set_state(md, fridge, isOpen=not was_open), graph="snap")
    after = SceneState.read(sdt)
    assert after.objects[apple] is before.objects[apple]  # nothing of the apple changed
    assert after.objects[fridge] is not before.objects[fridge]
    assert after.objects[fridge].get("isOpen") is (not was_open)
    assert before.objects[fridge].get("isOpen") is was_open  # an earlier snapshot keeps what it read
    assert after.objects == _rebuilt(sdt)


def test_a_snapshot_after_steps_equals_one_built_from_the_triples_alone(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    sdt.load_scene(md, graph="snap")
    SceneState.read(sdt)
    apple = find(md, "Apple")["objectId"]
    for o in md["objects"]:  # a walk: every distance changes, nothing else
        o["distance"] = round(o.get("distance", 0.0) + 0.5, 3)
    sdt.sync(md, graph="snap")
    assert SceneState.read(sdt).objects == _rebuilt(sdt)
    sdt.sync(set_state(md, apple, parentReceptacles=[find(md, "Fridge")["objectId"]], isPickedUp=False), graph="snap")
    assert SceneState.read(sdt).objects == _rebuilt(sdt)


def _state_of(sdt: SDT, graph: str) -> tuple:
    from sdt_kg.namespaces import scene_graph

    box = sdt.scene(graph)
    return (list(box.object_triples), {k: frozenset(v) for k, v in box.object_triples.items()}, box.snapshots, box.types,
            frozenset(box.agent), frozenset(box.derived), frozenset(sdt.store.triples(scene_graph(graph))))


def test_a_scene_loaded_again_after_steps_equals_a_fresh_load(sdt: SDT) -> None:
    """The next episode of a trajectory loads its scene as a delta from the last load, with the same result."""
    md = load_scene_metadata("FloorPlan1")
    fridge, apple = find(md, "Fridge")["objectId"], find(md, "Apple")["objectId"]
    sdt.load_scene(md, graph="again")
    sdt.sync(set_state(md, fridge, isOpen=True), graph="again")  # the episode changes the scene
    changed = set_state(md, apple, isSliced=True)  # the next load differs from the last in one object
    for want in (md, changed, md):
        sdt.load_scene(want, graph="again")
        fresh = SDT.load(backend="oxigraph", reasoner="hermit")
        fresh.load_scene(want, graph="again")
        assert _state_of(sdt, "again") == _state_of(fresh, "again")
    other = load_scene_metadata("FloorPlan2")  # other objects: built afresh, in the metadata's order
    sdt.load_scene(other, graph="again")
    assert list(sdt.scene("again").object_triples) == [o["objectId"] for o in other["objects"]]


def test_a_dropped_scene_keeps_no_template_of_its_last_load(sdt: SDT) -> None:
    """A service's private check graphs (one name per request) are dropped; nothing of theirs may stay."""
    sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="private-1")
    assert "private-1" in sdt._box_templates
    sdt.drop_scene("private-1")
    assert "private-1" not in sdt._box_templates and "private-1" not in sdt.scenes()


def test_an_object_first_looked_at_after_the_world_moved_on_is_shown_as_it_was_read(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    sdt.load_scene(md, graph="snap")
    fridge, apple = find(md, "Fridge")["objectId"], find(md, "Apple")["objectId"]
    was_open = bool(find(md, "Fridge").get("isOpen"))
    read = SceneState.read(sdt)  # nothing of the fridge or the apple is looked at yet
    expected = _rebuilt(sdt)
    moved = set_state(set_state(md, fridge, isOpen=not was_open), apple, parentReceptacles=[fridge], isPickedUp=False)
    sdt.sync(moved, graph="snap")
    assert read.objects[fridge].get("isOpen") is was_open and read.objects[fridge] == expected[fridge]
    assert read.objects[apple] == expected[apple] and fridge not in read.objects[apple].parents
    assert SceneState.read(sdt).objects[apple].parents == [fridge]  # a new read sees the step
    assert len(read.objects) == len(expected) and set(read.types()) == {o.object_type for o in expected.values()}
    assert [o.object_id for o in read.of_type("Apple")] == sorted(k for k, o in expected.items() if o.object_type == "Apple")
