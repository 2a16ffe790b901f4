"""Agreement of the SDT with ALFRED's own tables (alfworld 0.4.2 gen/constants.py, vendored).

The SDT is asked by SPARQL, over the asserted TBox with the rdfs:subClassOf* closure:
membership of every type in Heatable/Coolable/Cleanable/Sliceable/Toggleable in both
directions, and every (receptacle, object) pair of VAL_RECEPTACLE_OBJECTS as canContain.
Disagreements are allowed only where tests/data/alfred_constants.json documents them
with the AI2-THOR fact that justifies them; a stale allow-list entry fails too.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest
from rdflib import Graph

from sdt_kg.owl_export import load_tbox

DATA = json.loads((Path(__file__).parent / "data" / "alfred_constants.json").read_text(encoding="utf-8"))
SETS = ["Heatable", "Coolable", "Cleanable", "Sliceable", "Toggleable"]
PREFIX = """PREFIX sdt: <https://w3id.org/sdt-planner/ontology#>
PREFIX owl: <http://www.w3.org/2002/07/owl#>
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
"""
TYPES_Q = PREFIX + "SELECT ?t WHERE { ?c rdfs:subClassOf sdt:ThorObject ; sdt:thorType ?t }"
HAS_DISP_Q = PREFIX + """SELECT ?t WHERE {
  ?c rdfs:subClassOf sdt:ThorObject ; sdt:thorType ?t ; rdfs:subClassOf* ?r .
  ?r owl:onProperty sdt:hasDisposition ; owl:someValuesFrom ?d . ?d rdfs:subClassOf* ?disp }"""
LAMP_Q = PREFIX + """SELECT ?t WHERE {
  ?c sdt:thorType ?t ; rdfs:subClassOf* sdt:Lamp ; rdfs:subClassOf* ?r .
  ?r owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Toggleable }"""
CAN_CONTAIN_Q = PREFIX + """SELECT ?rt ?ot WHERE {
  ?rc sdt:thorType ?rt ; rdfs:subClassOf* ?x . ?x owl:onProperty sdt:canContain ; owl:someValuesFrom ?o .
  ?oc rdfs:subClassOf* ?o ; sdt:thorType ?ot }"""


class _OxigraphTBox:
    """The merged TBox in pyoxigraph, with rdflib's ``Graph.query`` interface for these tests.

    The same SPARQL over the same triples; Oxigraph evaluates the ``rdfs:subClassOf*`` paths in
    milliseconds where rdflib's engine takes minutes.
    """

    def __init__(self, g: Graph) -> None:
        from rdflib import URIRef

        from sdt_kg.store import OxigraphStore

        self.store = OxigraphStore()
        self.store.add(URIRef("urn:sdt-test:tbox"), g)

    def query(self, q: str, initBindings: dict | None = None) -> list:
        from collections import namedtuple

        names, rows = self.store.select(q, initBindings)
        row = namedtuple("Row", names)  # type: ignore[misc]
        return [row(*r) for r in rows]


@pytest.fixture(scope="module")
def tbox() -> _OxigraphTBox:
    return _OxigraphTBox(load_tbox())


def _sdt_members(g: Graph, disposition: str) -> set[str]:
    from rdflib import URIRef
    disp = URIRef(f"https://w3id.org/sdt-planner/ontology#{disposition}")
    return {str(r.t) for r in g.query(HAS_DISP_Q, initBindings={"disp": disp})}


def _membership_checks(g: Graph):
    """(set, type, sdt_answer, alfred_answer) for every SDT type and every ALFRED set."""
    types = {str(r.t) for r in g.query(TYPES_Q)}
    for s in SETS:
        ours, theirs = _sdt_members(g, s), set(DATA["VAL_ACTION_OBJECTS"][s])
        for t in sorted(types):
            yield s, t, t in ours, t in theirs


def _pair_checks(g: Graph):
    ours = {(str(r.rt), str(r.ot)) for r in g.query(CAN_CONTAIN_Q)}
    for rec, objs in DATA["VAL_RECEPTACLE_OBJECTS"].items():
        for o in objs:
            yield rec, o, (rec, o) in ours


def _allowed_memberships() -> dict[tuple[str, str], str]:
    out = {}
    for s, entries in DATA["documented_disagreements"]["action_sets"].items():
        for e in entries:
            assert e["fact"].strip(), f"{s}/{e['type']}: a disagreement needs the justifying fact"
            out[(s, e["type"])] = e["fact"]
    return out


def _allowed_pairs() -> dict[tuple[str, str], str]:
    out = {}
    for e in DATA["documented_disagreements"]["receptacle_pairs"]:
        assert e["fact"].strip(), f"{e['object']}: a disagreement needs the justifying fact"
        for r in e["receptacles"]:
            out[(r, e["object"])] = e["fact"]
    return out


def test_every_alfred_type_name_is_an_sdt_class(tbox):
    types = {str(r.t) for r in tbox.query(TYPES_Q)}
    named = set().union(*DATA["VAL_ACTION_OBJECTS"].values(), DATA["VAL_RECEPTACLE_OBJECTS"],
                        *DATA["VAL_RECEPTACLE_OBJECTS"].values())
    assert named - types == set()


def test_tabletop_alias_covers_dining_coffee_and_side_tables():
    recs = DATA["VAL_RECEPTACLE_OBJECTS"]
    lists = [sorted(recs[a]) for a in DATA["TABLETOP_ALIASES"]]
    assert lists[0] == lists[1] == lists[2] and "TableTop" not in recs


def test_alfred_agreement_has_no_unexplained_disagreement(tbox):
    allowed_m, allowed_p = _allowed_memberships(), _allowed_pairs()
    total = agree = 0
    unexplained, used = [], set()
    for s, t, ours, theirs in _membership_checks(tbox):
        total += 1
        if ours == theirs:
            agree += 1
        elif (s, t) in allowed_m:
            used.add(("m", s, t))
        else:
            unexplained.append(f"{s}: {t} SDT={ours} ALFRED={theirs}")
    for rec, o, ok in _pair_checks(tbox):
        total += 1
        if ok:
            agree += 1
        elif (rec, o) in allowed_p:
            used.add(("p", rec, o))
        else:
            unexplained.append(f"canContain({rec}, {o}) missing")
    print(f"\nALFRED agreement: {agree}/{total} = {100 * agree / total:.1f}% "
          f"({total - agree - len(unexplained)} documented disagreements, {len(unexplained)} unexplained)")
    assert not unexplained, "undocumented disagreements with ALFRED:\n" + "\n".join(unexplained)
    stale = [k for k in allowed_m if ("m", *k) not in used] + [k for k in allowed_p if ("p", *k) not in used]
    assert not stale, f"allow-list entries that no longer disagree (remove them): {stale}"


@pytest.mark.parametrize("s", ["Heatable", "Coolable", "Cleanable", "Sliceable"])
def test_task_level_sets_match_alfred_exactly_in_both_directions(tbox, s):
    assert _sdt_members(tbox, s) == set(DATA["VAL_ACTION_OBJECTS"][s])


def test_alfred_toggleable_is_the_sdt_toggleable_lamps(tbox):
    """ALFRED's Toggleable = {DeskLamp, FloorLamp} is its look_at_obj_in_light set: Toggleable ⊓ Lamp."""
    assert {str(r.t) for r in tbox.query(LAMP_Q)} == set(DATA["VAL_ACTION_OBJECTS"]["Toggleable"])
    assert set(DATA["VAL_ACTION_OBJECTS"]["Toggleable"]) <= _sdt_members(tbox, "Toggleable")


def test_receptacle_pairs_alfred_lists_are_canContain_except_documented(tbox):
    missing = {(r, o) for r, o, ok in _pair_checks(tbox) if not ok}
    assert missing == set(_allowed_pairs())
