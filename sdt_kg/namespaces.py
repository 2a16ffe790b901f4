"""The fixed namespaces and graph names of the SDT (see docs/ARCHITECTURE.md).

>>> from sdt_kg.namespaces import SDT, inst_iri, scene_graph
>>> str(SDT.Apple)
'https://w3id.org/sdt-planner/ontology#Apple'
>>> str(inst_iri("Apple|-00.47|+01.15|+00.48", "FloorPlan1"))
'https://w3id.org/sdt-planner/scene/FloorPlan1/Apple%7C-00.47%7C%2B01.15%7C%2B00.48'
>>> str(scene_graph("FloorPlan1"))
'https://w3id.org/sdt-planner/graph/scene/FloorPlan1'
"""
from __future__ import annotations

import functools

from urllib.parse import quote, unquote

from rdflib import Namespace, URIRef
from rdflib.namespace import OWL, RDF, RDFS, SKOS, XSD

SDT = Namespace("https://w3id.org/sdt-planner/ontology#")
INST_BASE = "https://w3id.org/sdt-planner/scene/"
GRAPH_BASE = "https://w3id.org/sdt-planner/graph/"
TBOX_GRAPH = URIRef(GRAPH_BASE + "tbox")
INFERRED_GRAPH = URIRef(GRAPH_BASE + "inferred")

# Prefixes predeclared for every query and template (a user never has to write them).
PREFIXES: dict[str, str] = {
    "sdt": str(SDT),
    "rdf": str(RDF),
    "rdfs": str(RDFS),
    "owl": str(OWL),
    "xsd": str(XSD),
    "skos": str(SKOS),
}


def inst_namespace(graph_name: str) -> Namespace:
    """Return the ``inst:`` namespace of one scene/episode graph."""
    return Namespace(f"{INST_BASE}{graph_name}/")


def inst_iri(object_id: str, graph_name: str) -> URIRef:
    """IRI of the instance for an ai2thor objectId: ``inst:`` + percent-encoded id."""
    return URIRef(f"{INST_BASE}{graph_name}/{quote(object_id, safe='')}")


def agent_iri(graph_name: str) -> URIRef:
    """IRI of the agent of one scene graph (``inst:agent``)."""
    return URIRef(f"{INST_BASE}{graph_name}/agent")


@functools.lru_cache(maxsize=65536)
def object_id_of(iri: str) -> str:
    """Inverse of :func:`inst_iri`: the objectId encoded in an instance IRI."""
    return unquote(str(iri).rsplit("/", 1)[-1])


def scene_graph(graph_name: str) -> URIRef:
    """IRI of the named graph holding one scene/episode ABox."""
    return URIRef(f"{GRAPH_BASE}scene/{graph_name}")


def local_name(iri: str) -> str:
    """``sdt:Apple`` → ``Apple`` (fragment or last path segment)."""
    s = str(iri)
    return s.rsplit("#", 1)[-1] if "#" in s else s.rsplit("/", 1)[-1]
