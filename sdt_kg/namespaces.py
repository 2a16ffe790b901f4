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
import re
from urllib.parse import quote, unquote

from rdflib import BNode, Literal, Namespace, URIRef
from rdflib.namespace import OWL, RDF, RDFS, SKOS, XSD
from rdflib.term import Node

from .errors import SDTError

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


#: Scene, episode and graph names: what may become part of an IRI without any quoting.
GRAPH_NAME_RE = re.compile(r"[A-Za-z0-9_-]{1,64}")
#: The AI2-THOR objectId grammar: ``Type|x|y|z`` plus ``|Part`` / ``|Piece_n`` suffixes.
OBJECT_ID_RE = re.compile(r"[A-Za-z][A-Za-z0-9]{0,63}(\|[+-]?\d{1,4}\.\d{1,4}){3}(\|[A-Za-z][A-Za-z0-9]{0,63}(_\d{1,4})?){0,4}")
#: An AI2-THOR object type name (``Apple``, ``SinkBasin``).
OBJECT_TYPE_RE = re.compile(r"[A-Za-z][A-Za-z0-9]{0,63}")
# characters the SPARQL IRIREF production forbids (plus controls and space)
_BAD_IRI = re.compile(r'[\x00-\x20<>"{}|^`\\\x7f]')
_LANG_RE = re.compile(r"[a-zA-Z]{1,8}(-[a-zA-Z0-9]{1,8})*")


class InvalidNameError(SDTError, ValueError):
    """A scene/graph name, objectId, type or IRI that breaks its grammar; says which grammar."""

    def __init__(self, kind: str, value: object, rule: str) -> None:
        self.kind = kind
        self.value = value
        shown = repr(value) if len(repr(value)) <= 80 else repr(value)[:77] + "..."
        super().__init__(f"invalid {kind} {shown}: {rule}")


@functools.lru_cache(maxsize=4096)
def check_graph_name(name: str) -> str:
    """``name`` if it is a valid scene/episode/graph name (``[A-Za-z0-9_-]{1,64}``), else InvalidNameError.

    >>> check_graph_name("FloorPlan1")
    'FloorPlan1'
    >>> check_graph_name("FloorPlan1> ; DROP ALL")
    Traceback (most recent call last):
    ...
    sdt_kg.namespaces.InvalidNameError: invalid graph name 'FloorPlan1> ; DROP ALL': use 1-64 letters, digits, '_' or '-'
    """
    if not isinstance(name, str) or not GRAPH_NAME_RE.fullmatch(name):
        raise InvalidNameError("graph name", name, "use 1-64 letters, digits, '_' or '-'")
    return name


def check_object_id(object_id: str) -> str:
    """``object_id`` if it follows the AI2-THOR objectId grammar (``Apple|+01.00|+00.90|-00.25``), else InvalidNameError."""
    if not isinstance(object_id, str) or len(object_id) > 200 or not OBJECT_ID_RE.fullmatch(object_id):
        raise InvalidNameError("objectId", object_id, "expected the AI2-THOR form Type|x|y|z[|Part[_n]], "
                                                      "e.g. Apple|+01.00|+00.90|-00.25")
    return object_id


def check_object_type(type_name: str) -> str:
    """``type_name`` if it is a plausible AI2-THOR type name (letters and digits), else InvalidNameError."""
    if not isinstance(type_name, str) or not OBJECT_TYPE_RE.fullmatch(type_name):
        raise InvalidNameError("objectType", type_name, "expected an AI2-THOR type name of letters and digits, e.g. Apple")
    return type_name


def check_iri(iri: str) -> str:
    """``iri`` if it is an absolute IRI that can stand between ``<`` and ``>`` in SPARQL, else InvalidNameError."""
    s = str(iri)
    if not s or len(s) > 4096 or _BAD_IRI.search(s) or ":" not in s or not re.match(r"[A-Za-z][A-Za-z0-9+.-]*:", s):
        raise InvalidNameError("IRI", s, "expected an absolute IRI without spaces, quotes, <>{}|^` or backslashes")
    return s


def sparql_term(term: Node) -> str:
    """The one way a term enters SPARQL text: an IRI checked against IRIREF, a literal escaped.

    >>> sparql_term(URIRef("urn:a"))
    '<urn:a>'
    >>> print(sparql_term(Literal('say "hi"')))
    "say \\"hi\\""
    """
    if isinstance(term, URIRef):
        return "<" + check_iri(term) + ">"
    if isinstance(term, Literal):
        lex = (str(term).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
               .replace("\r", "\\r").replace("\t", "\\t").replace("\b", "\\b").replace("\f", "\\f"))
        if term.language:
            if not _LANG_RE.fullmatch(term.language):
                raise InvalidNameError("language tag", term.language, "expected a BCP 47 tag such as en or en-GB")
            return f'"{lex}"@{term.language}'
        if term.datatype is not None:
            return f'"{lex}"^^<{check_iri(term.datatype)}>'
        return f'"{lex}"'
    if isinstance(term, BNode):
        return "_:b" + re.sub(r"[^A-Za-z0-9_]", "_", str(term))
    raise SDTError(f"cannot write term {term!r} of type {type(term).__name__} into SPARQL")


def inst_namespace(graph_name: str) -> Namespace:
    """Return the ``inst:`` namespace of one scene/episode graph."""
    return Namespace(f"{INST_BASE}{check_graph_name(graph_name)}/")


@functools.lru_cache(maxsize=65536)  # one term object per id: every episode's ABox and the store's term cache share it
def inst_iri(object_id: str, graph_name: str) -> URIRef:
    """IRI of the instance for an ai2thor objectId: ``inst:`` + percent-encoded id."""
    return URIRef(f"{INST_BASE}{check_graph_name(graph_name)}/{quote(object_id, safe='')}")


@functools.lru_cache(maxsize=1024)
def agent_iri(graph_name: str) -> URIRef:
    """IRI of the agent of one scene graph (``inst:agent``)."""
    return URIRef(f"{INST_BASE}{check_graph_name(graph_name)}/agent")


@functools.lru_cache(maxsize=65536)
def object_id_of(iri: str) -> str:
    """Inverse of :func:`inst_iri`: the objectId encoded in an instance IRI."""
    return unquote(str(iri).rsplit("/", 1)[-1])


def scene_graph(graph_name: str) -> URIRef:
    """IRI of the named graph holding one scene/episode ABox (the name is validated: it enters IRIs)."""
    return URIRef(f"{GRAPH_BASE}scene/{check_graph_name(graph_name)}")


def local_name(iri: str) -> str:
    """``sdt:Apple`` → ``Apple`` (fragment or last path segment)."""
    s = str(iri)
    return s.rsplit("#", 1)[-1] if "#" in s else s.rsplit("/", 1)[-1]
