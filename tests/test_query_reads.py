"""predicates_read never answers too small a set: checked against rdflib's own parse of each query."""
from __future__ import annotations

from typing import Any

import pytest
from rdflib import URIRef, Variable
from rdflib.paths import AlternativePath, InvPath, MulPath, NegatedPath, SequencePath
from rdflib.plugins.sparql.algebra import translateQuery
from rdflib.plugins.sparql.parser import parseQuery
from rdflib.plugins.sparql.parserutils import CompValue

from sdt_kg.namespaces import PREFIXES
from sdt_kg.query_reads import RDF_TYPE, predicates_read

_ANY = object()  # rdflib found a predicate that can be anything


def _path_iris(p: Any) -> set[Any]:
    if isinstance(p, URIRef):
        return {str(p)}
    if isinstance(p, (SequencePath, AlternativePath)):
        return set().union(*(_path_iris(a) for a in p.args))
    if isinstance(p, InvPath):
        return _path_iris(p.arg)
    if isinstance(p, MulPath):
        return _path_iris(p.path)
    if isinstance(p, NegatedPath):
        return {_ANY}
    if isinstance(p, CompValue):  # a path as parsed, not yet translated (inside EXISTS)
        if "Negated" in p.name:
            return {_ANY}
        return set().union(set(), *(_path_iris(v) for v in p.values() if not isinstance(v, (set, frozenset))))
    if isinstance(p, list):
        return set().union(set(), *(_path_iris(v) for v in p))
    if isinstance(p, str) and not isinstance(p, Variable):
        return set()  # a path modifier ('*', '+', '?')
    return {_ANY}  # a variable


def _rdflib_predicates(query: str) -> set[Any]:
    """Every predicate in the query's patterns, as rdflib's algebra has them."""
    decl = "".join(f"PREFIX {k}: <{v}>\n" for k, v in PREFIXES.items())
    algebra = translateQuery(parseQuery(decl + query)).algebra
    out: set[Any] = set()

    def walk(node: Any) -> None:
        if isinstance(node, CompValue):
            if node.name == "BGP":
                for _, p, _o in node.triples:
                    out.update({_ANY} if isinstance(p, Variable) else _path_iris(p))
            elif node.name == "TriplesBlock":  # inside EXISTS rdflib keeps the parse: flat s p o s p o ... lists
                for flat in node.triples:
                    for p in flat[1::3]:
                        out.update({_ANY} if isinstance(p, Variable) else _path_iris(p))
            for v in node.values():
                walk(v)
        elif isinstance(node, (list, tuple, set)):
            for v in node:
                walk(v)
        elif isinstance(node, dict):
            for v in node.values():
                walk(v)
        elif hasattr(node, "graph") and isinstance(getattr(node, "graph"), CompValue):  # EXISTS in an expression
            walk(node.graph)

    walk(algebra)
    return out


def _ca_queries() -> list[str]:
    from sdt_kg import SDT

    sdt = SDT.load()
    qs: set[str] = set()
    for spec in sdt.actions.values():
        qs.add(spec.combined)
        qs.update(p.query for p in (*spec.parts, *spec.no_ops, *(p for _, p in spec.policy_parts)))
        qs.update(p.detail_query for p in (*spec.parts, *spec.no_ops) if p.detail_query)
    return sorted(qs)


HAND_WRITTEN = [
    "ASK { ?o a sdt:Fridge ; sdt:isOpen true ; sdt:openness 0.5 }",
    "SELECT ?o ?d WHERE { ?o sdt:distance ?d . FILTER(?d < 1.5) } ORDER BY ?d LIMIT 10",
    "SELECT (COUNT(?o) AS ?n) WHERE { ?o sdt:inReceptacle/sdt:objectId ?r } GROUP BY ?r HAVING (COUNT(?o) > 1)",
    "ASK { ?o (sdt:contains|^sdt:inReceptacle)+ ?x . OPTIONAL { ?x sdt:temperature \"Cold\" } }",
    "SELECT * WHERE { { ?a sdt:holds ?o } UNION { ?o sdt:isPickedUp true } MINUS { ?o sdt:isBroken true } }",
    "SELECT ?o WHERE { ?o sdt:objectId ?id . FILTER NOT EXISTS { ?o sdt:isVisible false } BIND(STR(?id) AS ?s) }",
    "SELECT ?x WHERE { { SELECT ?x WHERE { ?x sdt:posX ?v } LIMIT 3 } }",
    "PREFIX s: <https://w3id.org/sdt#> ASK { ?o s:isDirty true }",
    "ASK { GRAPH ?g { ?o sdt:fillLiquid \"water\"@en ; sdt:isCooked \"true\"^^xsd:boolean } }",
    "ASK { [ sdt:isToggled true ] sdt:controls ?o . ?o sdt:isOpen false }",
    "CONSTRUCT { ?o sdt:near ?a } WHERE { ?o sdt:distance ?d . ?a a sdt:Agent }",
    "CONSTRUCT WHERE { ?o sdt:isSliced ?v }",
    "ASK { VALUES ?o { <https://w3id.org/sdt-planner/scene/x/Apple> } ?o sdt:isSliced true }",
    "SELECT ?o WHERE { ?o sdt:objectType ?t } VALUES ?t { \"Apple\" \"Mug\" }",
]

ANY_PREDICATE = [
    "SELECT * WHERE { ?s ?p ?o }",
    "ASK { ?s sdt:objectId ?id ; ?p ?v }",
    "ASK { ?s sdt:objectId ?id . [ ?p ?v ] sdt:holds ?s }",
    "ASK { ?s sdt:objectId ?id OPTIONAL { ?s ?p 1 } }",
    "ASK { ?s sdt:objectId ?id FILTER EXISTS { ?s ?p ?o } }",
    "ASK { ?s sdt:objectId ?id FILTER(NOT EXISTS { ?s ?p ?o }) }",
    "SELECT ?s WHERE { { SELECT ?s WHERE { ?s ?p ?o } } }",
    "ASK { { ?s sdt:holds ?o } UNION { ?s ?p ?o } }",
    "ASK { GRAPH <urn:g> { ?s ?p ?o } }",
    "ASK { ?s !sdt:distance ?o }",
    "ASK { ?s !(sdt:distance|sdt:posX) ?o }",
    "ASK { ?s sdt:holds/?p ?o }",
    "DESCRIBE <https://w3id.org/sdt-planner/scene/x/Apple>",
    "BASE <https://w3id.org/sdt#> ASK { ?s <distance> ?o }",
    "ASK { ?s unknown:distance ?o }",
    "INSERT DATA { <urn:a> <urn:b> 1 }",
    "ASK { ?s sdt:holds ?o } garbage after the query",
]


@pytest.mark.parametrize("query", _ca_queries() + HAND_WRITTEN)
def test_the_predicates_a_query_reads_include_every_predicate_rdflib_finds_in_it(query: str) -> None:
    theirs = _rdflib_predicates(query)
    ours = predicates_read(query)
    assert ours is not None, f"the query's predicates should be readable: {query}"
    assert theirs and _ANY not in theirs
    assert theirs <= ours, f"missed {theirs - ours} in {query}"


@pytest.mark.parametrize("query", ANY_PREDICATE)
def test_a_query_that_can_match_any_predicate_reads_them_all(query: str) -> None:
    assert predicates_read(query) is None


def test_every_condition_query_of_the_ontology_is_read_predicate_by_predicate() -> None:
    # the write-behind store flushes only what a query reads: a C_a query read as "any" would flush everything
    reads = [predicates_read(q) for q in _ca_queries()]
    assert all(r is not None for r in reads)
    assert RDF_TYPE in set().union(*reads)
    assert str(PREFIXES["sdt"]) + "distance" not in set().union(*reads)
