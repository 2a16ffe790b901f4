"""Reasoning: HermiT classification, the on-disk closure cache, the OWL-RL fallback, ABox shapes."""
from __future__ import annotations

import logging
from pathlib import Path

import pytest
from rdflib import Graph, Literal

from sdt_kg import reasoning
from sdt_kg.edits import validate_shacl
from sdt_kg.namespaces import SDT

FIXTURE = Path(__file__).parent / "fixtures" / "tbox" / "fixture-tbox.ttl"
TINY = """
@prefix sdt: <https://w3id.org/sdt-planner/ontology#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
sdt:ThorObject a owl:Class . sdt:Disposition a owl:Class .
sdt:Pickupable a owl:Class ; rdfs:subClassOf sdt:Disposition .
sdt:hasDisposition a owl:ObjectProperty . sdt:canContain a owl:ObjectProperty .
sdt:PickupableObject a owl:Class ; owl:equivalentClass [ a owl:Class ; owl:intersectionOf ( sdt:ThorObject
    [ a owl:Restriction ; owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Pickupable ] ) ] .
sdt:Pot a owl:Class ; rdfs:subClassOf sdt:ThorObject ,
    [ a owl:Restriction ; owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Pickupable ] .
sdt:Kettle a owl:Class ; rdfs:subClassOf sdt:Pot .
sdt:StoveBurner a owl:Class ; rdfs:subClassOf sdt:ThorObject ,
    [ a owl:Restriction ; owl:onProperty sdt:canContain ; owl:allValuesFrom [ a owl:Class ; owl:unionOf ( sdt:Pot ) ] ] .
"""


@pytest.fixture()
def tbox() -> Graph:
    return Graph().parse(FIXTURE, format="turtle")


def test_hermit_classifies_defined_disposition_classes(tbox: Graph) -> None:
    c = reasoning.classify(tbox, "hermit")
    assert c.reasoner == "hermit"
    assert SDT.PickupableObject in c.superclasses[SDT.Mug]
    assert SDT.SliceableObject not in c.superclasses[SDT.Mug]
    assert c.accepts[SDT.StoveBurner] == {SDT.Pot, SDT.Pan, SDT.Kettle}


def test_structural_path_agrees_with_hermit(tbox: Graph) -> None:
    assert set(reasoning.classify(tbox, "none").triples()) == set(reasoning.classify(tbox, "hermit").triples())


def test_owlrl_path_agrees_with_hermit() -> None:
    tiny = Graph().parse(data=TINY, format="turtle")
    h = reasoning.classify(tiny, "hermit")
    assert SDT.PickupableObject in h.superclasses[SDT.Kettle] and h.accepts[SDT.StoveBurner] == {SDT.Pot, SDT.Kettle}
    assert set(reasoning.classify(tiny, "owlrl").triples()) == set(h.triples())


@pytest.mark.skipif(not reasoning.java_available(), reason="HermiT needs Java")
def test_hermit_runs_with_the_jvm_flags_and_classifies_the_same_without_them(tmp_path, monkeypatch) -> None:
    import os
    import shutil

    import owlready2

    seen = tmp_path / "jvm-options.txt"
    fake = tmp_path / "java"  # records the options the launcher was given, then runs the real java
    fake.write_text(f'#!/bin/sh\nprintf "%s\\n" "$JDK_JAVA_OPTIONS" >> {seen}\nexec {shutil.which("java")} "$@"\n')
    fake.chmod(0o755)
    monkeypatch.setattr(owlready2, "JAVA_EXE", str(fake))
    monkeypatch.setenv("JDK_JAVA_OPTIONS", "-Dsdt.user=1")
    tiny = Graph().parse(data=TINY, format="turtle")
    fast = reasoning.classify(tiny, "hermit")
    monkeypatch.setenv("SDT_HERMIT_JVM_OPTIONS", "")
    plain = reasoning.classify(tiny, "hermit")
    assert seen.read_text().splitlines() == [f"-Dsdt.user=1 {reasoning.HERMIT_JVM_OPTIONS}", "-Dsdt.user=1"]
    assert set(fast.triples()) == set(plain.triples())
    assert os.environ["JDK_JAVA_OPTIONS"] == "-Dsdt.user=1"  # this process's environment is never changed
    assert "env" not in owlready2.reasoning._subprocess_kargs


def test_missing_java_falls_back_to_owlrl_with_a_warning(monkeypatch, caplog) -> None:
    monkeypatch.setattr(reasoning.shutil, "which", lambda name: None)
    with caplog.at_level(logging.WARNING, logger="sdt_kg.reasoning"):
        c = reasoning.compute_closure(Graph().parse(data=TINY, format="turtle"), "hermit", use_cache=False)
    assert c.reasoner == "owlrl"
    assert any("Java not found" in r.message for r in caplog.records)


def test_closure_cache_hits_for_same_tbox_and_misses_after_a_change(tbox: Graph, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("SDT_CACHE_DIR", str(tmp_path))
    text = FIXTURE.read_text()
    first = reasoning.compute_closure(tbox, "hermit", content=text)
    again = reasoning.compute_closure(tbox, "hermit", content=text)
    assert not first.from_cache and again.from_cache and again.superclasses == first.superclasses
    changed = text + "\nsdt:Mug rdfs:subClassOf [ a owl:Restriction ; owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Sliceable ] .\n"
    recomputed = reasoning.compute_closure(Graph().parse(data=changed, format="turtle"), "hermit", content=changed)
    assert not recomputed.from_cache and SDT.SliceableObject in recomputed.superclasses[SDT.Mug]
    assert len(list(tmp_path.glob("closure-*.json"))) == 2


def test_abox_shapes_catch_a_contradictory_hand(tmp_path) -> None:
    from ontology import ONTOLOGY_DIR

    data = Graph()
    a = SDT["agentX"]
    from rdflib.namespace import RDF

    data.add((a, RDF.type, SDT.Agent))
    data.add((a, SDT.handEmpty, Literal(False)))  # claims to hold something but holds nothing
    report = validate_shacl(data, Path(ONTOLOGY_DIR) / "shapes")
    assert report is not None and "contradicts" in report
    data.add((a, SDT.handEmpty, Literal(True)))
    assert "exactly one boolean sdt:handEmpty" in validate_shacl(data, Path(ONTOLOGY_DIR) / "shapes")
