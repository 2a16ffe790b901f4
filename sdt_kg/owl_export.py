"""Merge the Turtle TBox modules and export them as one RDF/XML ``ontology/sdt.owl``.

The Turtle files in ``ontology/*.ttl`` are the source; ``sdt.owl`` is generated for
tools that cannot read Turtle or resolve the module imports (owlready2/HermiT,
Protégé without the catalog). The export is the union of every module with the
per-module ``owl:Ontology`` headers and their ``owl:imports`` folded into one
ontology header (``https://w3id.org/sdt-planner/ontology``), so it loads offline.

``sdt.owl`` is derived state: its ontology header carries ``sdt:sourceTurtleDigest``, the
SHA-256 of the Turtle modules it was made from (:func:`sdt_kg.transaction.turtle_digest`),
so a stale file is recognised (``sdt onto validate``) and an import of it can be merged
three-way against exactly that Turtle. Edits regenerate it in the same transaction.
Regenerate by hand after editing a Turtle file::

    python -m sdt_kg.owl_export            # writes ontology/sdt.owl
    python -m sdt_kg.owl_export --check    # exit 1 if sdt.owl is out of date
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Mapping
from xml.sax.saxutils import escape, quoteattr

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.compare import isomorphic
from rdflib.namespace import OWL, RDF, XSD

from sdt_kg.turtle import DEFAULT_PREFIXES, serialize_sorted

__all__ = ["ONTOLOGY_DIR", "TOP_IRI", "SOURCE_DIGEST", "tbox_files", "load_tbox", "export_graph", "to_rdfxml",
           "owl_document", "source_digest_of", "strip_provenance", "write_owl", "owl_is_up_to_date", "same_graph"]

ONTOLOGY_DIR = Path(__file__).resolve().parents[1] / "ontology"
TOP_IRI = URIRef("https://w3id.org/sdt-planner/ontology")
OWL_FILE = "sdt.owl"
#: annotation on the export's ontology header: the digest of the Turtle it was made from
SOURCE_DIGEST = URIRef("https://w3id.org/sdt-planner/ontology#sourceTurtleDigest")


def tbox_files(directory: Path | str = ONTOLOGY_DIR) -> list[Path]:
    """Every TBox module: ``ontology/*.ttl`` (sorted; shapes live in a subfolder and are excluded)."""
    files = sorted(Path(directory).glob("*.ttl"))
    if not files:
        raise FileNotFoundError(f"no *.ttl files in {directory}; expected the SDT ontology modules there")
    return files


def load_tbox(directory: Path | str = ONTOLOGY_DIR) -> Graph:
    """The merged TBox: every module of ``directory`` parsed into one graph."""
    g = Graph()
    for f in tbox_files(directory):
        try:
            g.parse(f, format="turtle")
        except Exception as exc:  # name the file: rdflib's messages omit it
            raise ValueError(f"{f.name}: not valid Turtle: {exc}") from exc
    return g


def export_graph(merged: Graph) -> Graph:
    """``merged`` with all module headers folded into the single top ontology header.

    Drops ``owl:imports`` and the triples about module ontology IRIs (titles, comments of
    modules); everything else, including the top ontology's header, is kept unchanged.
    """
    modules = {s for s in merged.subjects(RDF.type, OWL.Ontology) if s != TOP_IRI}
    out = Graph()
    for prefix, ns in merged.namespaces():
        out.bind(prefix, ns, override=False)
    for s, p, o in merged:
        if s in modules or p == OWL.imports:
            continue
        out.add((s, p, o))
    out.add((TOP_IRI, RDF.type, OWL.Ontology))
    return out


# ----- deterministic RDF/XML ---------------------------------------------------------------
class _XmlWriter:
    """Sorted RDF/XML: rdf:Description per subject, inline single-use blank nodes and lists."""

    def __init__(self, g: Graph) -> None:
        self.g = g
        self.ns = dict(DEFAULT_PREFIXES)
        self.ns["vann"] = "http://purl.org/vocab/vann/"
        refs: dict[BNode, int] = {}
        for _, _, o in g:
            if isinstance(o, BNode):
                refs[o] = refs.get(o, 0) + 1
        self.inline = {b for b, n in refs.items() if n == 1}
        self.orphans = {s for s in g.subjects() if isinstance(s, BNode) and s not in refs}
        shared = {b for b, n in refs.items() if n > 1}
        self.ids = {b: f"b{i}" for i, b in enumerate(sorted(shared, key=lambda b: self._key(b)))}
        self.used: set[str] = set()

    def _key(self, b: BNode) -> str:
        return str(sorted((str(p), str(o)) for p, o in self.g.predicate_objects(b) if not isinstance(o, BNode)))

    def qname(self, iri: URIRef) -> str:
        s = str(iri)
        for p, ns in sorted(self.ns.items(), key=lambda t: -len(t[1])):
            local = s[len(ns):]
            if s.startswith(ns) and local and (local[0].isalpha() or local[0] == "_") and all(
                c.isalnum() or c in "_-." for c in local
            ):
                self.used.add(p)
                return f"{p}:{local}"
        # Split at the last '#' or '/' and invent a stable prefix for predicates outside the table.
        cut = max(s.rfind("#"), s.rfind("/")) + 1
        ns, local = s[:cut], s[cut:]
        prefix = f"ns{len([k for k in self.ns if k.startswith('ns')]) + 1}"
        self.ns[prefix] = ns
        self.used.add(prefix)
        return f"{prefix}:{local}"

    def as_list(self, head) -> list | None:
        items, node = [], head
        while node != RDF.nil:
            if not isinstance(node, BNode) or node not in self.inline and node != head:
                return None
            firsts = list(self.g.objects(node, RDF.first))
            rests = list(self.g.objects(node, RDF.rest))
            if len(firsts) != 1 or len(rests) != 1 or len(list(self.g.predicate_objects(node))) != 2:
                return None
            items.append(firsts[0])
            node = rests[0]
        return items

    def node(self, s, depth: int) -> list[str]:
        pad = "  " * depth
        if isinstance(s, URIRef):
            head = f"{pad}<rdf:Description rdf:about={quoteattr(str(s))}>"
        elif s in self.ids:
            head = f'{pad}<rdf:Description rdf:nodeID="{self.ids[s]}">'
        else:
            head = f"{pad}<rdf:Description>"
        body: list[tuple[str, list[str]]] = []
        for p, o in self.g.predicate_objects(s):
            body.append(self.prop(p, o, depth + 1))
        body.sort(key=lambda t: (t[0] != "rdf:type", t[0], t[1]))
        self.used.add("rdf")
        lines = [head]
        for _, chunk in body:
            lines += chunk
        lines.append(f"{pad}</rdf:Description>")
        return lines

    def prop(self, p: URIRef, o, depth: int) -> tuple[str, list[str]]:
        pad = "  " * depth
        q = self.qname(p)
        if isinstance(o, URIRef):
            return q, [f"{pad}<{q} rdf:resource={quoteattr(str(o))}/>"]
        if isinstance(o, Literal):
            attr = ""
            if o.language:
                attr = f' xml:lang="{o.language}"'
            elif o.datatype is not None and o.datatype != XSD.string:
                attr = f" rdf:datatype={quoteattr(str(o.datatype))}"
            return q, [f"{pad}<{q}{attr}>{escape(str(o))}</{q}>"]
        if o in self.ids:
            return q, [f'{pad}<{q} rdf:nodeID="{self.ids[o]}"/>']
        items = self.as_list(o) if o in self.inline else None
        if items is not None:
            lines = [f'{pad}<{q} rdf:parseType="Collection">']
            for it in items:
                if isinstance(it, URIRef):
                    lines.append(f"{pad}  <rdf:Description rdf:about={quoteattr(str(it))}/>")
                else:
                    lines += self.node(it, depth + 1)
            lines.append(f"{pad}</{q}>")
            return q, lines
        return q, [f"{pad}<{q}>", *self.node(o, depth + 1), f"{pad}</{q}>"]

    def write(self) -> str:
        subjects = {s for s in self.g.subjects() if not (isinstance(s, BNode) and s in self.inline)}
        first = sorted(s for s in subjects if (s, RDF.type, OWL.Ontology) in self.g)
        named = sorted(s for s in subjects if isinstance(s, URIRef) and s not in first)
        blocks = [self.node(s, 1) for s in first + named]
        blocks += sorted((self.node(s, 1) for s in subjects if isinstance(s, BNode)), key="\n".join)
        self.used.add("rdf")
        decl = "\n".join(f"    xmlns:{p}={quoteattr(self.ns[p])}" for p in sorted(self.used))
        out = ['<?xml version="1.0" encoding="utf-8"?>',
               "<!-- Generated from ontology/*.ttl by `python -m sdt_kg.owl_export`; do not edit. -->",
               f"<rdf:RDF\n{decl}\n    xml:base={quoteattr(str(TOP_IRI))}>"]
        for b in blocks:
            out += b
        out.append("</rdf:RDF>")
        return "\n".join(out) + "\n"


def to_rdfxml(graph: Graph) -> str:
    """Deterministic RDF/XML text of ``graph`` (sorted subjects and properties)."""
    return _XmlWriter(graph).write()


def owl_document(texts: Mapping[str, str]) -> str:
    """The RDF/XML ``sdt.owl`` of the Turtle modules ``texts`` (``{name: text}``), carrying their digest."""
    from rdflib.namespace import RDFS

    from sdt_kg.transaction import texts_digest

    merged = Graph()
    for name in sorted(texts):
        try:
            merged.parse(data=texts[name], format="turtle")
        except Exception as exc:  # name the file: rdflib's messages omit it
            raise ValueError(f"{name}: not valid Turtle: {exc}") from exc
    g = export_graph(merged)
    g.add((TOP_IRI, SOURCE_DIGEST, Literal(texts_digest(texts))))
    g.add((SOURCE_DIGEST, RDF.type, OWL.AnnotationProperty))
    g.add((SOURCE_DIGEST, RDFS.comment, Literal("SHA-256 of the Turtle modules this file was generated from "
                                                "(keep it: the importer merges against that Turtle)", lang="en")))
    return to_rdfxml(g)


def strip_provenance(g: Graph) -> Graph:
    """``g`` without the source-digest annotation (provenance of the file, not ontology content)."""
    for t in list(g.triples((None, SOURCE_DIGEST, None))) + list(g.triples((SOURCE_DIGEST, None, None))):
        g.remove(t)
    return g


def source_digest_of(source: "Graph | Path | str") -> str | None:
    """The Turtle digest an exported file (or its graph) says it was made from; None if it says none."""
    if not isinstance(source, Graph):
        source = Graph().parse(Path(source), format="xml")
    values = {str(o) for o in source.objects(None, SOURCE_DIGEST)}
    return values.pop() if len(values) == 1 else None


def write_owl(directory: Path | str = ONTOLOGY_DIR) -> Path:
    """Regenerate ``<directory>/sdt.owl`` from the Turtle modules, as a transaction under the edit lock."""
    from sdt_kg.transaction import commit, edit_lock

    with edit_lock(directory):
        commit(directory, {}, what="regenerate sdt.owl")
    return Path(directory) / OWL_FILE


def owl_is_up_to_date(directory: Path | str = ONTOLOGY_DIR) -> bool:
    """True when ``sdt.owl`` was made from the current Turtle (its recorded digest; else by content)."""
    from sdt_kg.transaction import turtle_digest

    path = Path(directory) / OWL_FILE
    if not path.exists():
        return False
    on_disk = Graph().parse(path, format="xml")
    recorded = source_digest_of(on_disk)
    if recorded is not None:
        return recorded == turtle_digest(directory)
    return same_graph(on_disk, export_graph(load_tbox(directory)))


def same_graph(a: Graph, b: Graph) -> bool:
    """Graph equality up to blank-node names and the source-digest annotation.

    Fast for the TBox's tree-shaped blank nodes: the sorted Turtle text is a canonical form
    when every blank node is inlined (used once), which holds for OWL restrictions and lists;
    otherwise fall back to rdflib's isomorphism test.
    """
    if any(True for _ in a.triples((None, SOURCE_DIGEST, None))):
        a = strip_provenance(_copy(a))
    if any(True for _ in b.triples((None, SOURCE_DIGEST, None))):
        b = strip_provenance(_copy(b))
    if len(a) != len(b):
        return False
    ta, tb = serialize_sorted(a), serialize_sorted(b)
    if "_:" not in ta and "_:" not in tb:
        return ta == tb
    return isomorphic(a, b)


def _copy(g: Graph) -> Graph:
    out = Graph()
    for t in g:
        out.add(t)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Regenerate ontology/sdt.owl from ontology/*.ttl")
    ap.add_argument("--dir", type=Path, default=ONTOLOGY_DIR, help="ontology folder (default: the package's)")
    ap.add_argument("--check", action="store_true", help="only check; exit 1 when sdt.owl is stale")
    args = ap.parse_args(argv)
    if args.check:
        ok = owl_is_up_to_date(args.dir)
        print("sdt.owl is up to date" if ok else "sdt.owl is stale: run python -m sdt_kg.owl_export")
        return 0 if ok else 1
    print(f"wrote {write_owl(args.dir)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
