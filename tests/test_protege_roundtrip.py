"""The Protégé workflow: the export opens offline, and an edit saved by Protégé comes back as only that edit."""
from __future__ import annotations

import difflib
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, RDFS

from ontology import ONTOLOGY_DIR
from sdt_kg.errors import EditRefused, SDTError
from sdt_kg.namespaces import SDT
from sdt_kg.owl_export import export_graph, load_tbox, owl_document, strip_provenance, to_rdfxml, write_owl
from sdt_kg.protege import import_ontology_file, read_ontology_file, statements
from sdt_kg.transaction import EDIT_DIR, module_texts

THERMOS = SDT.Thermos


@pytest.fixture()
def onto(tmp_path: Path) -> Path:
    """A scratch copy of the ontology (the package data is never edited), its sdt.owl in step with its Turtle."""
    d = Path(shutil.copytree(ONTOLOGY_DIR, tmp_path / "ontology", ignore=shutil.ignore_patterns("__pycache__", EDIT_DIR)))
    write_owl(d)
    return d


def _thermos_edit(g: Graph) -> list[tuple]:
    """A new class as a Protégé user adds it: label, comment, thorType and one axiom."""
    r = BNode()
    triples = [(THERMOS, RDF.type, OWL.Class), (THERMOS, RDFS.subClassOf, SDT.ThorObject),
               (THERMOS, RDFS.label, Literal("thermos", lang="en")),
               (THERMOS, RDFS.comment, Literal("A vacuum flask that keeps drinks hot or cold.", lang="en")),
               (THERMOS, SDT.thorType, Literal("Thermos")),
               (THERMOS, RDFS.subClassOf, r), (r, RDF.type, OWL.Restriction), (r, OWL.onProperty, SDT.hasDisposition),
               (r, OWL.someValuesFrom, SDT.Pickupable)]
    for t in triples:
        g.add(t)
    return triples


def _protege_save(onto: Path, path: Path, edit, how: str) -> Graph:  # type: ignore[no-untyped-def]
    """Write what Protégé would save after opening sdt.owl (as exported now) and making ``edit``."""
    g = Graph().parse(data=owl_document(module_texts(onto)), format="xml")
    edit(g)
    if how == "rdflib":
        g.serialize(path, format="xml")  # plain RDF/XML (pretty-xml drops typed list cells)
    else:  # owlready2 reads the RDF/XML and writes its own RDF/XML, as another OWL tool would
        import owlready2

        src = path.with_suffix(".in.owl")
        g.serialize(src, format="xml")
        world = owlready2.World()
        o = world.get_ontology(src.resolve().as_uri()).load()
        o.save(file=str(path), format="rdfxml")
        world.close()
    return g


def test_export_and_catalog_open_offline() -> None:
    catalog = ONTOLOGY_DIR / "catalog-v001.xml"
    ns = {"c": "urn:oasis:names:tc:entity:xmlns:xml:catalog"}
    mapped = {e.get("name"): e.get("uri") for e in ET.parse(catalog).getroot().iter() if e.get("name")}
    imports = set()
    for f in ONTOLOGY_DIR.glob("*.ttl"):
        imports |= {str(o) for o in Graph().parse(f, format="turtle").objects(None, OWL.imports)}
    imports |= {str(o) for o in Graph().parse(ONTOLOGY_DIR / "sdt.owl", format="xml").objects(None, OWL.imports)}
    assert imports <= set(mapped), f"imports without a local file in the catalog: {sorted(imports - set(mapped))}"
    for iri in imports:
        assert (catalog.parent / mapped[iri]).exists(), mapped[iri]
    root = ET.parse(catalog).getroot()
    assert root.tag == f"{{{ns['c']}}}catalog"  # the OASIS catalog namespace is the one Protégé reads


def test_export_has_no_remote_imports() -> None:
    g = Graph().parse(ONTOLOGY_DIR / "sdt.owl", format="xml")
    assert list(g.objects(None, OWL.imports)) == []  # one merged ontology: opens without a network


@pytest.mark.parametrize("how", ["rdflib", "owlready2"])
def test_a_protege_edit_round_trips_as_exactly_that_edit(onto: Path, tmp_path: Path, how: str) -> None:
    before_texts = {f.name: f.read_text(encoding="utf-8") for f in onto.glob("*.ttl")}
    before = export_graph(load_tbox(onto))
    saved = tmp_path / "sdt-edited.owl"
    _protege_save(onto, saved, _thermos_edit, how)

    report = import_ontology_file(saved, onto, reasoner="none")

    assert report.written and report.changed == ["sdt-objects.ttl"], report.text()
    after = export_graph(load_tbox(onto))
    edit = Graph()
    _thermos_edit(edit)
    # nothing lost, nothing but the edit gained (blank-node trees compared by content, as isomorphism would)
    assert set(statements(before + edit)) == set(statements(after)) and len(before) + len(edit) == len(after)
    for name, text in before_texts.items():  # every other module byte-identical
        if name != "sdt-objects.ttl":
            assert (onto / name).read_text(encoding="utf-8") == text, name
    diff = list(difflib.unified_diff(before_texts["sdt-objects.ttl"].splitlines(),
                                     (onto / "sdt-objects.ttl").read_text(encoding="utf-8").splitlines(), lineterm="", n=0))
    changes = [d for d in diff if d[:1] in "+-" and not d.startswith(("+++", "---"))]
    assert changes and all(c.startswith("+") for c in changes), changes  # only additions
    assert any("sdt:Thermos" in c for c in changes) and any("vacuum flask" in c for c in changes)
    regenerated = strip_provenance(Graph().parse(onto / "sdt.owl", format="xml"))
    assert set(statements(regenerated)) == set(statements(after))


def test_importing_the_unchanged_export_changes_nothing(onto: Path, tmp_path: Path) -> None:
    saved = tmp_path / "same.owl"
    saved.write_text(to_rdfxml(export_graph(load_tbox(onto))), encoding="utf-8")  # without the digest: two-way
    report = import_ontology_file(saved, onto, reasoner="none")
    assert report.changed == [] and not report.written


def test_a_deleted_axiom_leaves_its_module(onto: Path, tmp_path: Path) -> None:
    saved = tmp_path / "deleted.owl"

    from rdflib.namespace import SKOS

    synonyms = sorted(Graph().parse(onto / "sdt-objects.ttl", format="turtle").objects(SDT.Mug, SKOS.altLabel))
    assert synonyms, "the fixture expects sdt:Mug to have synonyms"

    def drop_a_synonym(g: Graph) -> None:
        g.remove((SDT.Mug, SKOS.altLabel, synonyms[0]))

    _protege_save(onto, saved, drop_a_synonym, "rdflib")
    report = import_ontology_file(saved, onto, reasoner="none")
    assert (report.removed, report.added, report.changed) == (1, 0, ["sdt-objects.ttl"])
    assert sorted(load_tbox(onto).objects(SDT.Mug, SKOS.altLabel)) == synonyms[1:]


def test_a_broken_edit_is_refused_with_its_message_and_no_file_changes(onto: Path, tmp_path: Path) -> None:
    before = {f.name: f.read_bytes() for f in onto.rglob("*") if f.is_file()}

    def broken(g: Graph) -> None:
        _thermos_edit(g)
        r = BNode()  # a disposition restriction whose filler is not a disposition
        g.add((THERMOS, RDFS.subClassOf, r))
        g.add((r, RDF.type, OWL.Restriction))
        g.add((r, OWL.onProperty, SDT.hasDisposition))
        g.add((r, OWL.someValuesFrom, SDT.Fridge))

    saved = tmp_path / "broken.owl"
    _protege_save(onto, saved, broken, "rdflib")
    with pytest.raises(EditRefused, match="does not validate") as err:
        import_ontology_file(saved, onto, reasoner="none")
    assert "disposition" in str(err.value)
    assert {f.name: f.read_bytes() for f in onto.rglob("*") if f.is_file()} == before


def test_an_unreadable_file_is_an_error_naming_it(onto: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.owl"
    bad.write_text("<rdf:RDF this is not xml", encoding="utf-8")
    with pytest.raises(SDTError, match="bad.owl"):
        import_ontology_file(bad, onto, reasoner="none")
    with pytest.raises(SDTError, match="no such file"):
        read_ontology_file(tmp_path / "missing.owl")


def test_sdt_onto_import_cli_dry_run_prints_the_diff(onto: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import argparse

    from sdt_kg.protege import register_cli

    saved = tmp_path / "edited.owl"
    _protege_save(onto, saved, _thermos_edit, "rdflib")
    parser = argparse.ArgumentParser()
    register_cli(parser.add_subparsers())
    args = parser.parse_args(["import", str(saved), "--dir", str(onto), "--reasoner", "none", "--dry-run"])
    before = (onto / "sdt-objects.ttl").read_text(encoding="utf-8")
    assert args.func(args) == 0
    out = capsys.readouterr()
    assert "+sdt:Thermos" in out.out and "would update sdt-objects.ttl" in out.err
    assert (onto / "sdt-objects.ttl").read_text(encoding="utf-8") == before


def test_owlready2_sees_the_imported_class(onto: Path, tmp_path: Path) -> None:
    import owlready2

    saved = tmp_path / "edited.owl"
    _protege_save(onto, saved, _thermos_edit, "rdflib")
    import_ontology_file(saved, onto, reasoner="none")
    world = owlready2.World()
    o = world.get_ontology((onto / "sdt.owl").resolve().as_uri()).load()
    thermos = o.search_one(iri=str(THERMOS))
    assert thermos is not None and "thermos" in [str(x) for x in thermos.label]
    world.close()
    assert URIRef(str(THERMOS)) == THERMOS


# ---------------------------------------------------------------------------------- sdt.owl is derived state


def _synonym(word: str):  # type: ignore[no-untyped-def]
    from rdflib.namespace import SKOS

    return lambda g: g.add((SDT.Bowl, SKOS.altLabel, Literal(word, lang="en")))


def _has_thermos_and_synonym(onto: Path, word: str) -> bool:
    from rdflib.namespace import SKOS

    g = load_tbox(onto)
    return (THERMOS, RDFS.subClassOf, SDT.ThorObject) in g and Literal(word, lang="en") in set(g.objects(SDT.Bowl, SKOS.altLabel))


def test_an_api_edit_then_a_protege_round_trip_of_the_exported_owl_keeps_both(onto: Path, tmp_path: Path) -> None:
    from sdt_kg.edits import OntologyEditor

    OntologyEditor(onto, reasoner="none").add_class("Thermos", description="A vacuum flask.", affordances=["Pickupable"])
    exported = Graph().parse(onto / "sdt.owl", format="xml")  # the API edit regenerated it, in the same transaction
    assert (THERMOS, RDFS.subClassOf, SDT.ThorObject) in exported
    saved = tmp_path / "protege.owl"
    g = Graph().parse(onto / "sdt.owl", format="xml")
    _synonym("salad dish")(g)
    g.serialize(saved, format="xml")
    report = import_ontology_file(saved, onto, reasoner="none")
    assert report.written and (report.added, report.removed) == (1, 0), report.text()
    assert _has_thermos_and_synonym(onto, "salad dish")


def test_a_stale_owl_opened_before_an_api_edit_merges_three_way_and_reverts_nothing(onto: Path, tmp_path: Path) -> None:
    from sdt_kg.edits import OntologyEditor

    opened = Graph().parse(onto / "sdt.owl", format="xml")  # Protégé opens sdt.owl ...
    OntologyEditor(onto, reasoner="none").add_class("Thermos", description="A vacuum flask.", affordances=["Pickupable"])
    _synonym("salad dish")(opened)  # ... the user edits and saves the file made before the API edit
    saved = tmp_path / "stale.owl"
    opened.serialize(saved, format="xml")
    report = import_ontology_file(saved, onto, reasoner="none")
    assert report.merged and (report.added, report.removed) == (1, 0), report.text()
    assert _has_thermos_and_synonym(onto, "salad dish")


def test_a_hand_edit_to_the_turtle_survives_a_round_trip_of_the_older_owl(onto: Path, tmp_path: Path) -> None:
    from sdt_kg.transaction import owl_source_digest, turtle_digest

    opened = Graph().parse(onto / "sdt.owl", format="xml")
    path = onto / "sdt-objects.ttl"
    path.write_text(path.read_text(encoding="utf-8") + '\nsdt:Mug skos:altLabel "tankard"@en .\n', encoding="utf-8")
    assert owl_source_digest(onto) != turtle_digest(onto)  # sdt.owl is now stale (validate says so: test below)
    _synonym("salad dish")(opened)
    saved = tmp_path / "older.owl"
    opened.serialize(saved, format="xml")
    import_ontology_file(saved, onto, reasoner="none")
    from rdflib.namespace import SKOS

    assert {Literal("tankard", lang="en"), Literal("salad dish", lang="en")} <= (
        set(load_tbox(onto).objects(SDT.Mug, SKOS.altLabel)) | set(load_tbox(onto).objects(SDT.Bowl, SKOS.altLabel)))
    assert owl_source_digest(onto) == turtle_digest(onto)


def test_a_stale_owl_whose_base_is_unknown_is_refused_naming_what_it_would_revert(onto: Path, tmp_path: Path) -> None:
    from sdt_kg.edits import OntologyEditor
    from sdt_kg.transaction import EDIT_DIR, EditConflict

    opened = Graph().parse(onto / "sdt.owl", format="xml")
    OntologyEditor(onto, reasoner="none").add_class("Thermos", description="A vacuum flask.")
    shutil.rmtree(onto / EDIT_DIR / "bases")  # e.g. a fresh clone: the base is not kept
    _synonym("salad dish")(opened)
    saved = tmp_path / "stale.owl"
    opened.serialize(saved, format="xml")
    before = {f.name: f.read_bytes() for f in onto.iterdir() if f.is_file()}
    with pytest.raises(EditConflict, match="would revert") as err:
        import_ontology_file(saved, onto, reasoner="none")
    assert any("sdt:Thermos" in t for t in err.value.triples)
    assert {f.name: f.read_bytes() for f in onto.iterdir() if f.is_file()} == before


def test_validate_reports_an_owl_out_of_step(onto: Path) -> None:
    from sdt_kg.validate import validate

    assert validate(onto, reasoner="none").owl_in_step is True
    (onto / "sdt-rules.ttl").write_text((onto / "sdt-rules.ttl").read_text(encoding="utf-8") + "\n", encoding="utf-8")
    report = validate(onto, reasoner="none")
    assert report.owl_in_step is False and not report.conforms and "STALE" in report.text()


# ---------------------------------------------------------------------------------- hostile and odd files


def test_a_billion_laughs_file_is_refused_at_once(onto: Path, tmp_path: Path) -> None:
    import time

    lol = ['<!ENTITY a "aaaaaaaaaa">'] + [f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">' for i in range(8)]
    bomb = tmp_path / "laughs.owl"
    bomb.write_text('<?xml version="1.0"?>\n<!DOCTYPE rdf:RDF [\n' + "\n".join(lol) + "\n]>\n"
                    '<rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" '
                    'xmlns:rdfs="http://www.w3.org/2000/01/rdf-schema#">'
                    '<rdf:Description rdf:about="urn:x"><rdfs:label>&i;</rdfs:label></rdf:Description></rdf:RDF>\n')
    assert bomb.stat().st_size < 1500
    t0 = time.monotonic()
    with pytest.raises(SDTError, match="nested entity expansion"):
        import_ontology_file(bomb, onto, reasoner="none")
    assert time.monotonic() - t0 < 5


def test_protege_style_entities_are_still_read(tmp_path: Path) -> None:
    f = tmp_path / "entities.owl"
    f.write_text('<?xml version="1.0"?>\n<!DOCTYPE rdf:RDF [\n  <!ENTITY sdt "https://w3id.org/sdt-planner/ontology#" >\n'
                 '  <!ENTITY rdfs "http://www.w3.org/2000/01/rdf-schema#" >\n]>\n'
                 '<rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" xmlns:rdfs="&rdfs;">'
                 '<rdf:Description rdf:about="&sdt;Mug"><rdfs:label>mug</rdfs:label></rdf:Description></rdf:RDF>\n')
    assert (SDT.Mug, RDFS.label, Literal("mug")) in read_ontology_file(f)


def test_size_and_time_are_bounded(tmp_path: Path) -> None:
    f = tmp_path / "big.owl"
    f.write_text(to_rdfxml(export_graph(load_tbox(ONTOLOGY_DIR))), encoding="utf-8")
    with pytest.raises(SDTError, match="over the import limit"):
        read_ontology_file(f, max_bytes=1000)
    with pytest.raises(SDTError, match="took longer than"):
        read_ontology_file(f, timeout_s=0.01)


def test_ntriples_are_read_as_ntriples_and_a_misnamed_file_is_refused(tmp_path: Path) -> None:
    nt = tmp_path / "edit.nt"
    nt.write_text(f"<{SDT.Mug}> <{RDFS.label}> \"mug\"@en .\n", encoding="utf-8")
    assert (SDT.Mug, RDFS.label, Literal("mug", lang="en")) in read_ontology_file(nt)
    as_owl = tmp_path / "edit.owl"  # the same bytes under an .owl name: still N-Triples, by content
    as_owl.write_bytes(nt.read_bytes())
    assert len(read_ontology_file(as_owl)) == 1
    xml_nt = tmp_path / "xml.nt"
    xml_nt.write_text('<?xml version="1.0"?><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"/>')
    with pytest.raises(SDTError, match="the name says N-Triples but the content is RDF/XML"):
        read_ontology_file(xml_nt)


def test_reasoner_none_still_refuses_an_inconsistent_import(onto: Path, tmp_path: Path) -> None:
    def contradiction(g: Graph) -> None:
        _thermos_edit(g)
        g.add((THERMOS, RDFS.subClassOf, SDT.Mug))
        g.add((THERMOS, OWL.disjointWith, SDT.Mug))

    saved = tmp_path / "contradiction.owl"
    _protege_save(onto, saved, contradiction, "rdflib")
    before = {f.name: f.read_bytes() for f in onto.iterdir() if f.is_file()}
    with pytest.raises(EditRefused, match="inconsistent") as err:
        import_ontology_file(saved, onto, reasoner="none")
    assert "Thermos is under both Mug and Thermos, which are disjoint" in str(err.value)
    assert {f.name: f.read_bytes() for f in onto.iterdir() if f.is_file()} == before
