"""Graph equality by canonical form: RDF Dataset Canonicalization (W3C RDFC-1.0) in pyoxigraph.

Two graphs are isomorphic (equal up to blank-node names) exactly when their canonical
N-Triples are equal: RDFC-1.0 relabels blank nodes from their neighbourhoods, so this is
the same test as ``rdflib.compare.isomorphic``, but it runs in Rust and takes milliseconds
where rdflib's pure-Python isomorphism takes minutes on the TBox's thousands of blank nodes.
Terms are compared as RDF 1.1 terms (a plain literal equals its ``xsd:string`` form).

>>> from rdflib import Graph
>>> a = Graph().parse(data='[] <http://e/p> [ <http://e/q> 1 ] .', format="turtle")
>>> b = Graph().parse(data='_:x <http://e/p> _:y . _:y <http://e/q> 1 .', format="turtle")
>>> same_graph(a, b), same_graph(a, Graph().parse(data='[] <http://e/p> [ <http://e/q> 2 ] .', format="turtle"))
(True, False)
"""
from __future__ import annotations

from typing import Iterable

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.term import Node

__all__ = ["canonical_ntriples", "same_graph"]


def _ox(t: Node):  # type: ignore[no-untyped-def]
    import pyoxigraph as ox

    if isinstance(t, URIRef):
        return ox.NamedNode(str(t))
    if isinstance(t, BNode):
        return ox.BlankNode()  # fresh: canonicalization relabels it anyway; one per distinct rdflib node below
    if isinstance(t, Literal):
        if t.language:
            return ox.Literal(str(t), language=t.language)
        if t.datatype is not None:
            return ox.Literal(str(t), datatype=ox.NamedNode(str(t.datatype)))
        return ox.Literal(str(t))
    raise TypeError(f"not an RDF term: {t!r}")


def canonical_ntriples(triples: Graph | Iterable[tuple[Node, Node, Node]]) -> list[str]:
    """The sorted canonical N-Triples lines of a graph (blank nodes labelled by RDFC-1.0)."""
    import pyoxigraph as ox

    bnodes: dict[BNode, object] = {}
    terms: dict[Node, object] = {}

    def conv(t: Node):  # type: ignore[no-untyped-def]
        if isinstance(t, BNode):
            n = bnodes.get(t)
            if n is None:
                n = bnodes[t] = ox.BlankNode()
            return n
        n = terms.get(t)
        if n is None:
            n = terms[t] = _ox(t)
        return n

    ds = ox.Dataset()
    dg = ox.DefaultGraph()
    for s, p, o in triples:
        ds.add(ox.Quad(conv(s), conv(p), conv(o), dg))
    ds.canonicalize(ox.CanonicalizationAlgorithm.RDFC_1_0)
    return sorted(str(q.triple) + " ." for q in ds)


def same_graph(a: Graph | Iterable[tuple[Node, Node, Node]], b: Graph | Iterable[tuple[Node, Node, Node]]) -> bool:
    """Whether two graphs are isomorphic (equal up to blank-node names), by canonical form."""
    return canonical_ntriples(a) == canonical_ntriples(b)
