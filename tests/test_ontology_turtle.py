"""sdt_kg.turtle: deterministic serialization and atomic writes."""
from __future__ import annotations

import os
import random

import pytest
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.collection import Collection
from rdflib.compare import isomorphic
from rdflib.namespace import OWL, RDF, RDFS, XSD

from sdt_kg.owl_export import ONTOLOGY_DIR
from sdt_kg.turtle import normalize_file, read_header, serialize_sorted, write_atomic

SDT = "https://w3id.org/sdt-planner/ontology#"


def _sample() -> Graph:
    g = Graph()
    a, b = URIRef(SDT + "Apple"), URIRef(SDT + "Fridge")
    g.add((a, RDF.type, OWL.Class))
    g.add((a, RDFS.label, Literal("apple", lang="en")))
    g.add((a, RDFS.comment, Literal('multi\nline "quoted" \\ text')))
    g.add((a, URIRef(SDT + "priority"), Literal(10)))
    g.add((a, URIRef(SDT + "flag"), Literal(True)))
    g.add((a, URIRef(SDT + "x"), Literal("1.5", datatype=XSD.double)))
    r = BNode()
    g.add((b, RDFS.subClassOf, r))
    g.add((r, RDF.type, OWL.Restriction))
    g.add((r, OWL.onProperty, URIRef(SDT + "canContain")))
    g.add((r, OWL.someValuesFrom, a))
    u, head = BNode(), BNode()
    Collection(g, head, [a, b])
    g.add((u, OWL.unionOf, head))
    g.add((b, RDFS.subClassOf, u))
    orphan = BNode()
    g.add((orphan, RDF.type, OWL.AllDisjointClasses))
    g.add((orphan, OWL.members, Collection(g, BNode(), [a, b]).uri))
    g.add((URIRef(SDT + "1st"), RDFS.label, Literal("not a valid prefixed name")))
    return g


def test_serialization_roundtrips_to_an_isomorphic_graph():
    g = _sample()
    back = Graph().parse(data=serialize_sorted(g), format="turtle")
    assert isomorphic(g, back)


def test_reserializing_the_output_is_byte_identical():
    text = serialize_sorted(_sample(), header="a header\nsecond line")
    again = Graph().parse(data=text, format="turtle")
    assert serialize_sorted(again, header=read_header(text)) == text


def test_output_does_not_depend_on_insertion_order():
    triples = list(_sample())
    random.Random(7).shuffle(triples)
    g2 = Graph()
    for t in triples:
        g2.add(t)
    assert serialize_sorted(g2) == serialize_sorted(_sample())


def test_blank_restrictions_are_inlined_and_lists_use_parentheses():
    text = serialize_sorted(_sample())
    assert "[ a owl:Restriction ; owl:onProperty sdt:canContain ; owl:someValuesFrom sdt:Apple ]" in text
    assert "( sdt:Apple sdt:Fridge )" in text
    assert "_:" not in text


def test_only_used_prefixes_are_written_in_sorted_order():
    text = serialize_sorted(_sample())
    prefixes = [line.split()[1] for line in text.splitlines() if line.startswith("@prefix")]
    assert prefixes == sorted(prefixes) and "sh:" not in prefixes and "sdt:" in prefixes


def test_header_is_written_as_comment_lines_and_read_back():
    text = serialize_sorted(Graph(), header="line one\nline two")
    assert text.startswith("# line one\n# line two\n")
    assert read_header(text) == "line one\nline two"


@pytest.mark.parametrize("name", sorted(p.name for p in ONTOLOGY_DIR.glob("sdt*.ttl")))
def test_ontology_files_are_stable_under_reserialization(name, tmp_path):
    src = (ONTOLOGY_DIR / name).read_text(encoding="utf-8")
    once = serialize_sorted(Graph().parse(data=src, format="turtle"), header=read_header(src))
    twice = serialize_sorted(Graph().parse(data=once, format="turtle"), header=read_header(once))
    assert once == twice


def test_write_atomic_replaces_content_and_leaves_no_temp_files(tmp_path):
    p = tmp_path / "x.ttl"
    p.write_text("old")
    os.chmod(p, 0o640)
    write_atomic(p, "new text\n")
    assert p.read_text() == "new text\n"
    assert os.stat(p).st_mode & 0o777 == 0o640  # the old file's mode is kept
    assert [f.name for f in tmp_path.iterdir()] == ["x.ttl"]


def test_write_atomic_keeps_the_old_file_when_writing_fails(tmp_path):
    p = tmp_path / "x.ttl"
    p.write_text("old")
    with pytest.raises(TypeError):
        write_atomic(p, None)  # type: ignore[arg-type]
    assert p.read_text() == "old"
    assert [f.name for f in tmp_path.iterdir()] == ["x.ttl"]


def test_normalize_file_reports_change_once(tmp_path):
    p = tmp_path / "y.ttl"
    p.write_text("# keep me\n<urn:b> <urn:p> 2 . <urn:a> <urn:p> 1 .\n")
    assert normalize_file(p) is True
    assert p.read_text().startswith("# keep me\n")
    assert normalize_file(p) is False
