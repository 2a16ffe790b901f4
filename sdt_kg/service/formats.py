"""Content negotiation and the SPARQL results / RDF serializations of the service."""
from __future__ import annotations

import csv
import io
import json
from typing import Sequence
from xml.sax.saxutils import escape, quoteattr

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.term import Node

from ..namespaces import PREFIXES
from .errors import ServiceError

__all__ = ["negotiate", "serialize_results", "serialize_graph", "JSON_RESULTS", "XML_RESULTS",
           "RESULT_CONTENT_TYPE", "GRAPH_CONTENT_TYPE"]

# MIME types the endpoint speaks, with the names used by the ``format=`` parameter.
JSON_RESULTS = "application/sparql-results+json"
XML_RESULTS = "application/sparql-results+xml"
RESULT_TYPES = {JSON_RESULTS: "json", XML_RESULTS: "xml", "text/csv": "csv", "text/tab-separated-values": "tsv",
                "application/json": "json", "application/xml": "xml", "text/xml": "xml"}
GRAPH_TYPES = {"text/turtle": "turtle", "application/n-triples": "nt", "application/ld+json": "json-ld",
               "application/rdf+xml": "xml", "text/plain": "nt", "application/x-turtle": "turtle"}
_FORMAT_PARAM = {
    "json": (JSON_RESULTS, "application/ld+json"), "xml": (XML_RESULTS, "application/rdf+xml"),
    "csv": ("text/csv", None), "tsv": ("text/tab-separated-values", None),
    "turtle": (None, "text/turtle"), "ttl": (None, "text/turtle"), "n3": (None, "text/turtle"),
    "nt": (None, "application/n-triples"), "ntriples": (None, "application/n-triples"),
    "n-triples": (None, "application/n-triples"), "json-ld": (None, "application/ld+json"),
    "jsonld": (None, "application/ld+json"), "rdf+xml": (None, "application/rdf+xml"), "rdf": (None, "application/rdf+xml"),
}
RESULT_CONTENT_TYPE = {"json": JSON_RESULTS, "xml": XML_RESULTS, "csv": "text/csv; charset=utf-8",
                 "tsv": "text/tab-separated-values; charset=utf-8"}
GRAPH_CONTENT_TYPE = {"turtle": "text/turtle; charset=utf-8", "nt": "application/n-triples",
                       "json-ld": "application/ld+json", "xml": "application/rdf+xml"}


# ---------------------------------------------------------------------------------- content negotiation


def _accept_list(accept: str | None) -> list[tuple[str, float]]:
    """``Accept`` header → [(mime, q)] sorted by preference (stable for equal q)."""
    out: list[tuple[str, float, int]] = []
    for i, part in enumerate((accept or "").split(",")):
        bits = [b.strip() for b in part.split(";")]
        mime = bits[0].lower()
        if not mime:
            continue
        q = 1.0
        for b in bits[1:]:
            if b.startswith("q="):
                try:
                    q = float(b[2:])
                except ValueError:
                    q = 0.0
        if q > 0:
            out.append((mime, q, i))
    out.sort(key=lambda t: (-t[1], t[2]))
    return [(m, q) for m, q, _ in out]


def negotiate(kind: str, accept: str | None, format_param: str | None = None) -> str:
    """The serialization for a result ``kind`` (``"results"`` or ``"graph"``) from Accept / ``format=``.

    >>> negotiate("results", "text/csv;q=0.5, application/sparql-results+xml")
    'xml'
    >>> negotiate("graph", None, "nt")
    'nt'
    """
    table = RESULT_TYPES if kind == "results" else GRAPH_TYPES
    default = "json" if kind == "results" else "turtle"
    if format_param:
        pair = _FORMAT_PARAM.get(format_param.strip().lower())
        mime = pair and (pair[0] if kind == "results" else pair[1])
        if mime:
            return table[mime]
        # an unknown or unfitting format= is ignored in favour of Accept, as common endpoints do
    prefs = _accept_list(accept)
    if not prefs:
        return default
    for mime, _ in prefs:
        if mime in table:
            return table[mime]
        if mime in ("*/*", "application/*", "text/*"):
            return default
    offered = ", ".join(sorted({m for m in table if "sparql" in m or m in ("text/csv", "text/turtle", "application/n-triples",
                                                                             "text/tab-separated-values", "application/ld+json",
                                                                             "application/rdf+xml")}))
    raise ServiceError(406, f"cannot answer a {'SELECT/ASK' if kind == 'results' else 'CONSTRUCT/DESCRIBE'} query as "
                            f"{accept!r}; offered: {offered}")


# ---------------------------------------------------------------------------------- serializers


def _json_term(t: Node) -> dict[str, str]:
    if isinstance(t, URIRef):
        return {"type": "uri", "value": str(t)}
    if isinstance(t, BNode):
        return {"type": "bnode", "value": str(t)}
    assert isinstance(t, Literal)
    d = {"type": "literal", "value": str(t)}
    if t.language:
        d["xml:lang"] = t.language
    elif t.datatype is not None:
        d["datatype"] = str(t.datatype)
    return d


def _xml_term(t: Node) -> str:
    if isinstance(t, URIRef):
        return f"<uri>{escape(str(t))}</uri>"
    if isinstance(t, BNode):
        return f"<bnode>{escape(str(t))}</bnode>"
    assert isinstance(t, Literal)
    attr = f" xml:lang={quoteattr(t.language)}" if t.language else (
        f" datatype={quoteattr(str(t.datatype))}" if t.datatype is not None else "")
    return f"<literal{attr}>{escape(str(t))}</literal>"


def _tsv_term(t: Node | None) -> str:
    if t is None:
        return ""
    if isinstance(t, URIRef):
        return f"<{t}>"
    if isinstance(t, BNode):
        return f"_:{t}"
    assert isinstance(t, Literal)
    lex = str(t).replace("\\", "\\\\").replace('"', '\\"').replace("\t", "\\t").replace("\n", "\\n").replace("\r", "\\r")
    if t.language:
        return f'"{lex}"@{t.language}'
    if t.datatype is not None:
        return f'"{lex}"^^<{t.datatype}>'
    return f'"{lex}"'


def serialize_results(fmt: str, names: Sequence[str], rows: Sequence[Sequence[Node | None]] | None,
                      boolean: bool | None = None) -> bytes:
    """SPARQL results (SELECT rows or an ASK boolean) in ``json``, ``xml``, ``csv`` or ``tsv``."""
    if fmt == "json":
        if boolean is not None:
            return json.dumps({"head": {}, "boolean": boolean}).encode()
        bindings = [{n: _json_term(v) for n, v in zip(names, r) if v is not None} for r in rows or ()]
        return json.dumps({"head": {"vars": list(names)}, "results": {"bindings": bindings}}, ensure_ascii=False).encode()
    if fmt == "xml":
        out = ['<?xml version="1.0"?>', '<sparql xmlns="http://www.w3.org/2005/sparql-results#">', "<head>"]
        if boolean is not None:
            out += ["</head>", f"<boolean>{'true' if boolean else 'false'}</boolean>", "</sparql>"]
            return "\n".join(out).encode()
        out += [f"<variable name={quoteattr(n)}/>" for n in names] + ["</head>", "<results>"]
        for r in rows or ():
            out.append("<result>" + "".join(f"<binding name={quoteattr(n)}>{_xml_term(v)}</binding>"
                                            for n, v in zip(names, r) if v is not None) + "</result>")
        out += ["</results>", "</sparql>"]
        return "\n".join(out).encode()
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\r\n")
        if boolean is not None:  # not defined by the CSV results spec; the common convention
            w.writerow(["boolean"])
            w.writerow(["true" if boolean else "false"])
        else:
            w.writerow(names)
            for r in rows or ():
                w.writerow(["" if v is None else (f"_:{v}" if isinstance(v, BNode) else str(v)) for v in r])
        return buf.getvalue().encode()
    if fmt == "tsv":
        if boolean is not None:
            return f"?boolean\n{'true' if boolean else 'false'}\n".encode()
        lines = ["\t".join("?" + n for n in names)] + ["\t".join(_tsv_term(v) for v in r) for r in rows or ()]
        return ("\n".join(lines) + "\n").encode()
    raise ServiceError(406, f"unknown results format {fmt!r}")


def serialize_graph(fmt: str, graph: Graph) -> bytes:
    """A graph in ``turtle``, ``nt``, ``json-ld`` or ``xml`` (RDF/XML); 406 when the format cannot hold it."""
    for p, iri in PREFIXES.items():
        graph.bind(p, iri, override=False)
    try:
        data = graph.serialize(format=fmt, encoding="utf-8")
    except Exception as exc:  # RDF/XML cannot write a predicate without a local name (one ending in '/')
        raise ServiceError(406, f"this graph cannot be written as {fmt}: {exc}; ask for text/turtle or "
                                "application/n-triples") from None
    return data if isinstance(data, bytes) else data.encode()


