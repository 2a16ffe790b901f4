"""The write-behind store: a query always sees every change its patterns can match, and what waits is written once."""
from __future__ import annotations

import random

import pytest
from rdflib import Literal, URIRef

from sdt_kg import SDT
from sdt_kg.namespaces import SDT as NS, scene_graph
from sdt_kg.store import OxigraphStore
from sdt_kg.write_behind import WriteBehindStore
from sim.emulator import Emulator

G = URIRef("urn:scene")


class CountingStore(OxigraphStore):
    def __init__(self) -> None:
        super().__init__()
        self.written: list[tuple[str, int]] = []

    def add(self, graph, triples):  # type: ignore[no-untyped-def]
        triples = list(triples)
        self.written.append(("add", len(triples)))
        super().add(graph, triples)

    def remove(self, graph, triples):  # type: ignore[no-untyped-def]
        triples = list(triples)
        self.written.append(("remove", len(triples)))
        super().remove(graph, triples)


def test_a_change_undone_before_any_query_read_it_is_never_written() -> None:
    inner = CountingStore()
    st = WriteBehindStore(inner)
    apple = URIRef("urn:apple")
    first = (apple, NS.distance, Literal(2.0))
    st.defer(G, {first}, ())
    second = (apple, NS.distance, Literal(1.0))
    st.defer(G, {second}, {first})  # the next walk replaces the distance
    assert inner.written == []
    assert st.ask("ASK { ?o sdt:distance ?d FILTER(?d < 1.5) }")
    assert inner.written == [("add", 1)]  # the last distance only
    assert not st.ask("ASK { ?o sdt:distance ?d FILTER(?d > 1.5) }")


def test_a_query_of_other_predicates_leaves_the_waiting_writes_waiting() -> None:
    inner = CountingStore()
    st = WriteBehindStore(inner)
    apple = URIRef("urn:apple")
    st.defer(G, {(apple, NS.distance, Literal(1.0)), (apple, NS.isOpen, Literal(True))}, ())
    assert st.ask("ASK { ?o sdt:isOpen true }")
    assert st.waiting() == {str(NS.distance)}
    assert set(inner.triples(G)) == {(apple, NS.isOpen, Literal(True))}


def test_reading_a_graph_or_writing_it_directly_writes_what_waits_first() -> None:
    st = WriteBehindStore(OxigraphStore())
    apple = URIRef("urn:apple")
    old = (apple, NS.isVisible, Literal(True))
    st.defer(G, {old}, ())
    st.remove(G, [old])  # a direct write comes after the deferred one
    assert set(st.triples(G)) == set()
    st.defer(G, {(apple, NS.isVisible, Literal(False))}, ())
    assert set(st.triples(G)) == {(apple, NS.isVisible, Literal(False))}
    assert st.waiting() == set()


def test_clearing_a_graph_drops_what_waited_for_it() -> None:
    inner = CountingStore()
    st = WriteBehindStore(inner)
    st.defer(G, {(URIRef("urn:apple"), NS.distance, Literal(1.0))}, ())
    st.clear(G)
    assert st.waiting() == set() and inner.written == []
    assert len(st) == 0


@pytest.mark.parametrize("backend", ["oxigraph", "rdflib"])
def test_the_store_answers_every_query_as_if_each_sync_were_written_at_once(backend: str) -> None:
    # a random walk: after each step a random query runs on the write-behind SDT and on one that writes at once
    behind, direct = SDT.load(backend=backend), SDT.load(backend=backend)
    direct.write_immediately()
    assert isinstance(behind.store, WriteBehindStore) and not isinstance(direct.store, WriteBehindStore)
    emu = Emulator()
    md = emu.reset("FloorPlan1").metadata
    for s in (behind, direct):
        s.load_scene(md, graph="walk")
    rng = random.Random(7)
    queries = [
        "SELECT ?o ?d WHERE { ?o sdt:distance ?d } ORDER BY ?o",
        "SELECT ?o WHERE { ?o sdt:isVisible true } ORDER BY ?o",
        "SELECT ?o ?c WHERE { ?o sdt:inReceptacle ?c } ORDER BY ?o ?c",
        "SELECT ?s ?p ?o WHERE { ?s sdt:objectId ?id ; ?p ?o } ORDER BY ?s ?p ?o",
        "ASK { ?a sdt:holds ?o }",
        "SELECT ?o WHERE { ?o sdt:posX ?x FILTER(?x > 0) } ORDER BY ?o",
    ]
    objs = [o["objectId"] for o in md["objects"]]
    for _ in range(30):
        action = rng.choice(["GoToObject", "GoToObject", "PickupObject", "OpenObject", "PutObject"])
        try:
            md = emu.step(dict(action=action, objectId=rng.choice(objs), forceAction=True)).metadata
        except ValueError:
            continue
        for s in (behind, direct):
            s.sync(md, graph="walk")
        if rng.random() < 0.5:
            q = rng.choice(queries)
            assert behind.store.select(q) == direct.store.select(q) if not q.startswith("ASK") else (
                behind.store.ask(q) == direct.store.ask(q)), q
    g = scene_graph("walk")
    assert set(behind.store.triples(g)) == set(direct.store.triples(g)) == behind.scene("walk").all_triples()
