"""The ontology files: every CSV type is a labelled class, the Turtle is canonical, the
OWL export is complete and current, the catalog covers every module, SHACL passes."""
from __future__ import annotations

import csv
import xml.etree.ElementTree as ET

import pytest
from pyshacl import validate
from rdflib import Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, RDFS

from sdt_kg.canonical import canonical_ntriples
from sdt_kg.owl_export import ONTOLOGY_DIR, export_graph, load_tbox, same_graph, tbox_files, to_rdfxml
from sdt_kg.turtle import read_header, serialize_sorted

SDT = "https://w3id.org/sdt-planner/ontology#"
CSV_TYPES = [r["type"] for r in csv.DictReader((ONTOLOGY_DIR / "source_object_types.csv").open(encoding="utf-8"))]
MY_MODULES = ["sdt.ttl", "sdt-core.ttl", "sdt-states.ttl", "sdt-abox.ttl", "sdt-objects.ttl",
              "sdt-receptacles.ttl", "sdt-rules.ttl"]


@pytest.fixture(scope="module")
def tbox() -> Graph:
    return load_tbox()


def test_csv_lists_130_types():
    assert len(CSV_TYPES) == 130 and len(set(CSV_TYPES)) == 130


@pytest.mark.parametrize("t", CSV_TYPES)
def test_every_csv_type_is_a_thor_object_class_with_label_comment_and_thortype(tbox, t):
    c = URIRef(SDT + t)
    assert (c, RDF.type, OWL.Class) in tbox
    assert (c, RDFS.subClassOf, URIRef(SDT + "ThorObject")) in tbox
    labels = list(tbox.objects(c, RDFS.label))
    assert len(labels) == 1 and str(labels[0]) == str(labels[0]).lower()
    assert len(str(tbox.value(c, RDFS.comment) or "")) > 10
    assert tbox.value(c, URIRef(SDT + "thorType")) == Literal(t)


def test_no_word_labels_two_different_classes_or_states(tbox):
    """A goal parser maps words to IRIs; each label/altLabel must name one thing only."""
    owner: dict[str, set[str]] = {}
    q = """SELECT ?x ?l WHERE { { ?x rdfs:label ?l } UNION { ?x skos:altLabel ?l } UNION { ?x skos:hiddenLabel ?l }
           { ?x rdfs:subClassOf sdt:ThorObject } UNION { ?x a sdt:ObjectState } }"""
    for x, lab in tbox.query(q, initNs={"rdfs": RDFS, "skos": URIRef("http://www.w3.org/2004/02/skos/core#"),
                                        "sdt": URIRef(SDT)}):
        owner.setdefault(str(lab).lower(), set()).add(str(x))
    clashes = {w: sorted(v) for w, v in owner.items() if len(v) > 1}
    assert not clashes, f"ambiguous words: {clashes}"


@pytest.mark.parametrize("name", MY_MODULES)
def test_turtle_module_is_in_sorted_canonical_form(name):
    """Each module is exactly what serialize_sorted writes (so diffs stay minimal)."""
    text = (ONTOLOGY_DIR / name).read_text(encoding="utf-8")
    g = Graph().parse(data=text, format="turtle")
    assert serialize_sorted(g, header=read_header(text)) == text


@pytest.mark.parametrize("path", tbox_files(), ids=lambda p: p.name)
def test_each_module_declares_one_ontology_under_the_sdt_iri(path):
    g = Graph().parse(path, format="turtle")
    onts = list(g.subjects(RDF.type, OWL.Ontology))
    assert len(onts) == 1 and str(onts[0]).startswith("https://w3id.org/sdt-planner/ontology")


def test_top_ontology_imports_every_module(tbox):
    top = URIRef("https://w3id.org/sdt-planner/ontology")
    imported = {str(o) for o in tbox.objects(top, OWL.imports)}
    modules = {str(s) for s in tbox.subjects(RDF.type, OWL.Ontology)} - {str(top)}
    assert modules <= imported


def test_catalog_maps_every_module_iri_to_an_existing_local_file(tbox):
    root = ET.parse(ONTOLOGY_DIR / "catalog-v001.xml").getroot()
    entries = {e.get("name"): e.get("uri") for e in root if e.tag.endswith("uri")}
    for f in tbox_files():
        iri = str(next(Graph().parse(f, format="turtle").subjects(RDF.type, OWL.Ontology)))
        assert entries.get(iri) == f.name, f"catalog lacks {iri} -> {f.name}"
    for uri in entries.values():
        assert (ONTOLOGY_DIR / uri).exists(), f"catalog points at missing {uri}"


def test_owl_export_reimports_isomorphic_to_the_merged_turtle(tbox):
    exported = export_graph(tbox)
    back = Graph().parse(data=to_rdfxml(exported), format="xml")
    assert canonical_ntriples(back) == canonical_ntriples(exported)  # isomorphism, by RDFC-1.0 canonical form
    # Only module headers/imports are folded away; every other Turtle triple survives.
    top = URIRef("https://w3id.org/sdt-planner/ontology")
    modules = set(tbox.subjects(RDF.type, OWL.Ontology)) - {top}
    kept = sum(1 for s, p, _ in tbox if s not in modules and p != OWL.imports)
    assert len(back) == kept + (0 if (top, RDF.type, OWL.Ontology) in tbox else 1)


def test_sdt_owl_on_disk_is_up_to_date_with_the_turtle(tbox):
    on_disk = Graph().parse(ONTOLOGY_DIR / "sdt.owl", format="xml")
    assert same_graph(on_disk, export_graph(tbox)), "ontology/sdt.owl is stale: run `python -m sdt_kg.owl_export`"


def test_staleness_check_notices_a_turtle_edit(tbox):
    on_disk = Graph().parse(ONTOLOGY_DIR / "sdt.owl", format="xml")
    edited = export_graph(tbox)
    edited.add((URIRef(SDT + "Mug"), RDFS.label, Literal("beaker", lang="en")))
    assert not same_graph(on_disk, edited)


def test_rdfxml_export_is_byte_deterministic(tbox):
    assert to_rdfxml(export_graph(tbox)) == to_rdfxml(export_graph(load_tbox()))


def test_tbox_conforms_to_the_tbox_shapes(tbox):
    shapes = Graph().parse(ONTOLOGY_DIR / "shapes" / "tbox-shapes.ttl", format="turtle")
    conforms, _, text = validate(tbox, shacl_graph=shapes, inference="none")
    assert conforms, text


@pytest.mark.parametrize("breakage", ["no label", "two labels", "no thorType", "rule without placedIn",
                                      "disposition not a Disposition"])
def test_tbox_shapes_reject_a_broken_edit(tbox, breakage):
    g = Graph()
    g += tbox
    sdt = lambda n: URIRef(SDT + n)  # noqa: E731
    if breakage == "no label":
        g.add((sdt("Widget"), RDF.type, OWL.Class))
        g.add((sdt("Widget"), RDFS.subClassOf, sdt("ThorObject")))
        g.add((sdt("Widget"), RDFS.comment, Literal("A widget.", lang="en")))
        g.add((sdt("Widget"), sdt("thorType"), Literal("Widget")))
    elif breakage == "two labels":
        g.add((sdt("Mug"), RDFS.label, Literal("beaker", lang="en")))
    elif breakage == "no thorType":
        g.remove((sdt("Apple"), sdt("thorType"), None))
    elif breakage == "rule without placedIn":
        g.remove((sdt("FridgeCoolingRule"), sdt("placedIn"), None))
    else:
        r = next(iter(g.subjects(URIRef(str(OWL) + "someValuesFrom"), sdt("Pickupable"))))
        g.set((r, OWL.someValuesFrom, sdt("Apple")))
    shapes = Graph().parse(ONTOLOGY_DIR / "shapes" / "tbox-shapes.ttl", format="turtle")
    conforms, _, text = validate(g, shacl_graph=shapes, inference="none")
    assert not conforms


def test_a_disposition_filler_that_is_no_disposition_is_reported_by_its_class(tbox):
    from sdt_kg.edits import validate_shacl

    g = Graph()
    g += tbox
    r = next(iter(g.subjects(OWL.someValuesFrom, URIRef(SDT + "Pickupable"))))
    g.set((r, OWL.someValuesFrom, URIRef(SDT + "Apple")))
    report = validate_shacl(g, ONTOLOGY_DIR / "shapes")
    assert report is not None
    assert "Apple [subClassOf]: is the filler of an sdt:hasDisposition restriction" in report
    # a restriction on another property may point anywhere (the receptacle restrictions do)
    other = next(s for s, o in g.subject_objects(OWL.onProperty) if o != URIRef(SDT + "hasDisposition"))
    g.set((r, OWL.someValuesFrom, URIRef(SDT + "Pickupable")))
    g.add((other, OWL.someValuesFrom, URIRef(SDT + "Apple")))
    assert validate_shacl(g, ONTOLOGY_DIR / "shapes") is None
