"""Make the edit the README Tour imports, the way Protégé would save it: read an exported ``sdt.owl``,
add one statement, write the whole ontology back as RDF/XML.

    sdt onto export --format owl -o out/sdt.owl
    python examples/protege_edit.py out/sdt.owl out/edited.owl    # Mug gets the synonym "teacup"
    sdt onto import out/edited.owl

The edit is made on a fresh export rather than shipped as a file: an ``.owl`` saved from an older
ontology names the Turtle it came from, and ``sdt onto import`` rightly refuses a stale file whose
base it does not have (its missing statements could be edits made since).
"""
from __future__ import annotations

import sys
from pathlib import Path

from rdflib import Graph, Literal, URIRef
from rdflib.namespace import SKOS

from sdt_kg.owl_export import to_rdfxml

MUG = URIRef("https://w3id.org/sdt-planner/ontology#Mug")


def edit(source: Path, target: Path, synonym: str = "teacup") -> int:
    """Add ``sdt:Mug skos:altLabel "<synonym>"@en`` to the ontology in ``source``; return the triple count."""
    g = Graph()
    g.parse(source, format="xml")
    g.add((MUG, SKOS.altLabel, Literal(synonym, lang="en")))
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(to_rdfxml(g), encoding="utf-8")  # RDF/XML as the export writes it (rdflib's pretty-xml drops list nodes' extra triples)
    return len(g)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python examples/protege_edit.py EXPORTED.owl EDITED.owl")
    n = edit(Path(sys.argv[1]), Path(sys.argv[2]))
    print(f"wrote {sys.argv[2]}: {n} triples, with sdt:Mug skos:altLabel \"teacup\"@en added")
