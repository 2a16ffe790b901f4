"""The example SPARQL in ontology/README.md runs and gives the documented answers."""
from __future__ import annotations

import re

import pytest
from rdflib import Graph, URIRef

from sdt_kg.owl_export import ONTOLOGY_DIR, load_tbox

SDT = "https://w3id.org/sdt-planner/ontology#"
QUERIES = re.findall(r"```sparql\n(.*?)```", (ONTOLOGY_DIR / "README.md").read_text(encoding="utf-8"), re.S)


@pytest.fixture(scope="module")
def tbox() -> Graph:
    return load_tbox()


def _q(fragment: str) -> str:
    hits = [q for q in QUERIES if fragment in q]
    assert len(hits) == 1, f"README should have one query containing {fragment!r}"
    return hits[0]


def test_readme_has_the_four_example_queries():
    assert len(QUERIES) >= 4


def test_what_makes_a_mug_cold_is_the_fridge_first(tbox):
    rows = list(tbox.query(_q("sdt:producesState sdt:Cold")))
    assert rows and rows[0].place == URIRef(SDT + "Fridge")
    assert rows[0].requiresClosed.toPython() is True


def test_mug_affordances_include_pickupable_and_receptacle(tbox):
    got = {r.disposition for r in tbox.query(_q("SELECT ?disposition"))}
    assert {URIRef(SDT + "Pickupable"), URIRef(SDT + "Receptacle")} <= got
    assert URIRef(SDT + "Sliceable") not in got


def test_apple_receptacles_include_the_fridge_which_must_be_open(tbox):
    rows = {r.receptacle: r.mustBeOpen.toPython() for r in tbox.query(_q("owl:someValuesFrom sdt:Apple"))}
    assert rows[URIRef(SDT + "Fridge")] is True and rows[URIRef(SDT + "CounterTop")] is False
    assert URIRef(SDT + "Toaster") not in rows


def test_potato_is_sliced_by_knives_into_potato_slices(tbox):
    rows = {(r.tool, r.pieces) for r in tbox.query(_q("sdt:Potato"))}
    assert rows == {(URIRef(SDT + "Knife"), URIRef(SDT + "PotatoSliced")),
                    (URIRef(SDT + "ButterKnife"), URIRef(SDT + "PotatoSliced"))}


def test_manifest_words_resolve_to_labels(tbox):
    """Nouns and state words annotators use in the ALFRED valid_seen instructions are labels."""
    q = """SELECT ?l WHERE { { ?x rdfs:label ?l } UNION { ?x skos:altLabel ?l } }"""
    words = {str(r.l) for r in tbox.query(q, initNs={"rdfs": URIRef("http://www.w3.org/2000/01/rdf-schema#"),
                                                     "skos": URIRef("http://www.w3.org/2004/02/skos/core#")})}
    for w in ["refrigerator", "fridge", "microwave", "bin", "trash can", "garbage can", "coffee maker",
              "sponge", "wine", "stove", "counter", "table", "sink", "knife", "butter knife", "tomato slice",
              "rinsed", "chilled", "warm", "wet", "cool", "heated", "microwaved", "washed", "cupboard",
              "tub", "rag", "frying pan", "loaf of bread", "head of lettuce", "island"]:
        assert w in words, w
