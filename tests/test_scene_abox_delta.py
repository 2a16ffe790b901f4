"""SceneABox.delta's shortcuts: literals built without rdflib's constructor, snapshots compared before copying."""
from __future__ import annotations

import copy
import random

from rdflib import Literal, URIRef

from sdt_kg.abox import SceneABox, _num
from sdt_kg.namespaces import SDT
from sim.scenes import load_scene_metadata


DOUBLE = URIRef("http://www.w3.org/2001/XMLSchema#double")


def _types(object_type: str) -> frozenset:
    return frozenset({SDT[object_type], SDT.ThorObject})


def test_a_number_literal_is_the_literal_rdflibs_constructor_builds() -> None:
    rng = random.Random(7)
    values = [1.0, 2.5, -3.25, 0.1234, 1e-4, 12345.6789] + [rng.uniform(-20, 20) * rng.choice((1e-3, 1, 1e3)) for _ in range(2000)]
    for v in values:
        ours, theirs = _num(v), Literal(round(v, 4), datatype=DOUBLE)
        assert (str(ours), ours.datatype, ours.language, ours.value, ours.ill_typed) == \
            (str(theirs), theirs.datatype, theirs.language, theirs.value, theirs.ill_typed), v
        assert ours == theirs and hash(ours) == hash(theirs) and ours.n3() == theirs.n3()


def test_a_non_finite_number_goes_through_rdflibs_constructor() -> None:
    assert _num(float("inf")) == Literal(float("inf"), datatype=DOUBLE)


def test_metadata_edited_in_place_after_a_sync_is_seen_by_the_next_one() -> None:
    md = copy.deepcopy(load_scene_metadata("FloorPlan1"))
    box = SceneABox("inplace", _types)
    box.delta(md)
    apple = next(o for o in md["objects"] if o["objectType"] == "Apple")
    s = box.iri(apple["objectId"])
    apple["position"]["x"] += 0.5  # the caller's own dict, edited, not replaced
    apple["parentReceptacles"].append("Fridge|-02.10|+00.00|+01.07")
    added, removed = box.delta(md)
    assert (s, SDT.posX, _num(apple["position"]["x"])) in added
    assert any(p == SDT.posX for _, p, _ in removed)
    assert any(p == SDT.inReceptacle and "Fridge" in str(o) for _, p, o in added)
    assert box.delta(md) == (set(), set())  # nothing changed since: nothing reported
