"""A large write to the in-memory pyoxigraph store goes as N-Triples text: the store ends up as the quad path leaves it."""
from __future__ import annotations

from rdflib import BNode, Literal, URIRef

from sdt_kg import store as st

G = URIRef("https://w3id.org/sdt-planner/scene/bulk")


def _triples(n: int) -> list[tuple]:
    s = [URIRef(f"https://w3id.org/sdt-planner/scene/bulk/Obj%7C{i}") for i in range(n)]
    p = URIRef("https://w3id.org/sdt-planner/ontology#p")
    odd = [Literal('say "hi"\\\nnext\rline\ttab'), Literal("chat", lang="fr"), Literal(True), Literal(1.091),
           Literal("plain"), Literal("typed", datatype=URIRef("http://www.w3.org/2001/XMLSchema#string")), Literal("é ∂ 😀"), URIRef("https://x.org/a#b")]
    return [(x, p, odd[i % len(odd)]) for i, x in enumerate(s)]


def _content(store: st.OxigraphStore) -> set[str]:
    return {str(q) for q in store.store}


def test_a_bulk_write_leaves_the_store_as_writing_quad_by_quad_does_and_removal_still_finds_each_triple() -> None:
    triples = _triples(st.BULK_ADD_MIN + 40)
    bulk, quads = st.OxigraphStore(), st.OxigraphStore()
    bulk.add(G, triples)
    for t in triples:  # one at a time: below the bulk size, the quad path
        quads.add(G, [t])
    assert _content(bulk) == _content(quads) and len(_content(bulk)) == len(triples)
    bulk.remove(G, triples[:10])
    quads.remove(G, triples[:10])
    assert _content(bulk) == _content(quads) and len(_content(bulk)) == len(triples) - 10


def test_a_term_n_triples_cannot_carry_as_is_sends_the_whole_write_the_quad_way() -> None:
    triples = _triples(st.BULK_ADD_MIN)
    triples.append((BNode("b1"), triples[0][1], Literal("x")))  # a blank node keeps its label only on the quad path
    store = st.OxigraphStore()
    store.add(G, triples)
    assert len(_content(store)) == len(triples)
    assert any("_:b1" in q for q in _content(store))


def test_a_bad_iri_in_a_bulk_write_is_refused_as_quad_by_quad_and_nothing_is_written() -> None:
    import pytest

    bad = _triples(st.BULK_ADD_MIN) + [(URIRef("urn:with space"), URIRef("urn:p"), Literal("y"))]
    store = st.OxigraphStore()
    with pytest.raises(ValueError, match="IRI"):
        store.add(G, bad)
    with pytest.raises(ValueError, match="IRI"):
        st.OxigraphStore().add(G, bad[-1:])
    assert not _content(store)
