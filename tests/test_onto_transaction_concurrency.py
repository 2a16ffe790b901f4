"""Two editors at once: both edits land, or one is refused with its reason; no edit is lost silently."""
from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path
from typing import Callable

import pytest
from rdflib import Graph, Literal
from rdflib.namespace import RDFS, SKOS

from ontology import ONTOLOGY_DIR
from sdt_kg.edits import OntologyEditor
from sdt_kg.namespaces import SDT
from sdt_kg.owl_export import owl_document, write_owl
from sdt_kg.protege import import_ontology_file
from sdt_kg.transaction import EDIT_DIR, module_texts, owl_source_digest, turtle_digest

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


@pytest.fixture()
def onto(tmp_path: Path) -> Path:
    d = Path(shutil.copytree(ONTOLOGY_DIR, tmp_path / "ontology", ignore=shutil.ignore_patterns("__pycache__", EDIT_DIR)))
    write_owl(d)
    return d


def _at_once(tmp_path: Path, *edits: Callable[[], object]) -> list[dict]:
    """Run each edit in its own process, released together; return what each said (ok, or the refusal)."""
    go = tmp_path / "go"
    pids = []
    for i, edit in enumerate(edits):
        pid = os.fork()
        if pid == 0:
            try:
                while not go.exists():
                    time.sleep(0.001)
                try:
                    edit()
                    out = {"ok": True}
                except Exception as exc:  # noqa: BLE001 - reported to the parent
                    out = {"ok": False, "type": type(exc).__name__, "message": str(exc)}
                (tmp_path / f"result-{i}.json").write_text(json.dumps(out))
            finally:
                os._exit(0)
        pids.append(pid)
    go.touch()
    for pid in pids:
        os.waitpid(pid, 0)
    return [json.loads((tmp_path / f"result-{i}.json").read_text()) for i in range(len(edits))]


def _tbox(d: Path) -> Graph:
    g = Graph()
    for text in module_texts(d).values():
        g.parse(data=text, format="turtle")
    return g


def test_three_api_edits_at_once_land_on_top_of_each_other_or_are_refused_with_the_reason(onto: Path, tmp_path: Path) -> None:
    def add(name: str, description: str):  # type: ignore[no-untyped-def]
        return lambda: OntologyEditor(onto, reasoner="none").add_class(name, description=description,
                                                                       affordances=["Pickupable"])

    results = _at_once(tmp_path, add("Thermos", "A vacuum flask."), add("IceBox", "A portable cooler."),
                       add("Thermos", "A flask for soup."))
    assert results[1] == {"ok": True}  # a different class: applied on top of whichever came first
    assert sorted(r["ok"] for r in (results[0], results[2])) == [False, True]
    refused = next(r for r in results if not r["ok"])
    assert refused["type"] == "EditRefused" and "sdt:Thermos already exists" in refused["message"]
    g = _tbox(onto)
    assert (SDT.Thermos, RDFS.subClassOf, SDT.ThorObject) in g and (SDT.IceBox, RDFS.subClassOf, SDT.ThorObject) in g
    assert len(set(g.objects(SDT.Thermos, RDFS.comment))) == 1  # exactly one of the two Thermos edits, whole
    assert owl_source_digest(onto) == turtle_digest(onto)


def _protege_file(onto: Path, path: Path, edit: Callable[[Graph], None]) -> Path:
    g = Graph().parse(data=owl_document(module_texts(onto)), format="xml")  # what sdt.owl holds now
    edit(g)
    g.serialize(path, format="xml")
    return path


def test_two_imports_from_the_same_export_at_once_merge_or_refuse_naming_the_statement(onto: Path, tmp_path: Path) -> None:
    mug_comment = next(iter(_tbox(onto).objects(SDT.Mug, RDFS.comment)))

    def synonym(subject, word):  # type: ignore[no-untyped-def]
        return lambda g: g.add((subject, SKOS.altLabel, Literal(word, lang="en")))

    def recomment(text):  # type: ignore[no-untyped-def]
        def edit(g: Graph) -> None:
            g.remove((SDT.Mug, RDFS.comment, mug_comment))
            g.add((SDT.Mug, RDFS.comment, Literal(text, lang="en")))
        return edit

    a = _protege_file(onto, tmp_path / "a.owl", synonym(SDT.Mug, "beaker"))
    b = _protege_file(onto, tmp_path / "b.owl", synonym(SDT.Bowl, "basin dish"))
    results = _at_once(tmp_path, lambda: import_ontology_file(a, onto, reasoner="none"),
                       lambda: import_ontology_file(b, onto, reasoner="none"))
    assert results == [{"ok": True}, {"ok": True}]  # the second merged on top of the first
    g = _tbox(onto)
    assert Literal("beaker", lang="en") in set(g.objects(SDT.Mug, SKOS.altLabel))
    assert Literal("basin dish", lang="en") in set(g.objects(SDT.Bowl, SKOS.altLabel))

    for f in tmp_path.glob("result-*.json"):
        f.unlink()
    (tmp_path / "go").unlink()
    c = _protege_file(onto, tmp_path / "c.owl", recomment("A cup for hot drinks."))
    d = _protege_file(onto, tmp_path / "d.owl", recomment("A drinking vessel with a handle."))
    results = _at_once(tmp_path, lambda: import_ontology_file(c, onto, reasoner="none"),
                       lambda: import_ontology_file(d, onto, reasoner="none"))
    assert sorted(r["ok"] for r in results) == [False, True]
    refused = next(r for r in results if not r["ok"])
    assert refused["type"] == "EditConflict" and "sdt:Mug rdfs:comment" in refused["message"], refused
    comments = set(_tbox(onto).objects(SDT.Mug, RDFS.comment))
    assert len(comments) == 1 and comments != {mug_comment}  # one whole edit, never a blend or a revert
    assert owl_source_digest(onto) == turtle_digest(onto)
