"""Ontology edits: validated by SHACL and the reasoner, saved atomically, refused edits leave files byte-identical."""
from __future__ import annotations

import copy
import hashlib
import shutil
from pathlib import Path

import pytest

from ontology import ONTOLOGY_DIR
from sdt_kg import SDT, EditRefused
from sdt_kg.edits import OntologyEditor
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, hold


def digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(Path(directory).rglob("*.ttl"))}


@pytest.fixture()
def onto(tmp_path: Path) -> Path:
    return Path(shutil.copytree(ONTOLOGY_DIR, tmp_path / "onto", ignore=shutil.ignore_patterns("__pycache__", ".sdt-edit")))


def test_new_class_is_saved_and_usable_by_queries_and_ca(onto: Path) -> None:
    sdt = SDT.load(reasoner="none", ontology_dir=onto)
    before = digest(onto)
    sdt.edits.add_class("Thermos", parent="ThorObject", label="thermos", synonyms=["vacuum flask"],
                        description="A vacuum flask that keeps drinks hot or cold.",
                        affordances=["Pickupable", "CanFillWithLiquid"])
    sdt.edits.add_receptacle("Fridge", "Thermos")
    after = digest(onto)
    assert {k for k in after if after[k] != before[k]} == {"sdt-objects.ttl", "sdt-receptacles.ttl"}
    assert sdt.ask("ASK { sdt:Thermos rdfs:subClassOf sdt:PickupableObject . sdt:Fridge sdt:accepts sdt:Thermos }")
    assert sdt.label_index()["vacuum flask"].endswith("#Thermos")
    md = load_scene_metadata("FloorPlan1")
    fridge = find(md, "Fridge")
    thermos = copy.deepcopy(find(md, "Mug"))
    thermos.update(objectId="Thermos|+00.10|+00.90|-01.00", objectType="Thermos")
    md["objects"].append(thermos)
    md = hold(md, thermos["objectId"])
    for o in md["objects"]:
        if o["objectId"] == fridge["objectId"]:
            o["isOpen"] = True
    sdt.load_scene(md)
    assert sdt.check("PutObject", "Thermos", "Fridge").valid
    assert sdt.check("PickupObject", "Thermos").failed == ["hand is empty"]
    # a fresh load from the edited directory sees the same knowledge
    assert SDT.load(reasoner="none", ontology_dir=onto).affordances("Thermos") == ["CanFillWithLiquid", "Pickupable"]


def test_new_rule_is_readable_by_query(onto: Path) -> None:
    ed = OntologyEditor(onto, reasoner="none")
    ed.add_class("IceBox", label="ice box", description="A portable cooler.", affordances=["Receptacle", "Openable"])
    ed.add_rule("IceBoxCools", produces="Cold", applies_to="Coolable", placed_in=["IceBox"],
                comment="Objects placed in an ice box become cold.", priority=1)
    sdt = SDT.load(reasoner="none", ontology_dir=onto)
    assert [r["rule"] for r in sdt.rules_producing("Cold") if r.get("placedIn") == "IceBox"] == ["IceBoxCools"]


@pytest.mark.parametrize("edit, message", [
    (lambda ed: ed.add_class("Thermos", parent="ThorObjekt"), "ThorObject"),
    (lambda ed: ed.add_class("thermos bottle"), "CamelCase"),
    (lambda ed: ed.add_class("Mug"), "already exists"),
    (lambda ed: ed.add_affordance("Mug", "Flyable"), "unknown disposition"),
    (lambda ed: ed.add_receptacle("Fridge", "Unicorn"), "unknown object type"),
    (lambda ed: ed.add_rule("BadRule", produces="Chilly", applies_to="Coolable", comment="x"), "unknown state"),
])
def test_bad_edit_is_refused_and_files_stay_byte_identical(onto: Path, edit, message: str) -> None:
    before = digest(onto)
    with pytest.raises(EditRefused, match=message):
        edit(OntologyEditor(onto, reasoner="none"))
    assert digest(onto) == before


def test_shacl_violation_is_refused_with_the_shape_message(onto: Path) -> None:
    before = digest(onto)
    ed = OntologyEditor(onto, reasoner="none")
    with pytest.raises(EditRefused) as e:  # activatedBy without activatorRelation breaks a TBox shape
        ed.add_rule("HalfRule", produces="Hot", applies_to="Heatable", placed_in=["Pot"],
                    activated_by="StoveKnob", comment="Heats things, but how is unclear.")
    assert "SHACL" in str(e.value) and "activatorRelation" in str(e.value)
    assert digest(onto) == before


def test_inconsistent_edit_is_refused_by_hermit(onto: Path) -> None:
    before = digest(onto)
    ed = OntologyEditor(onto, reasoner="hermit")
    with pytest.raises(EditRefused, match="inconsistent|unsatisfiable"):
        ed.add_class("SelfDenyingMug", parent="Mug", description="Both a mug and not a mug.", disjoint_with=["Mug"])
    assert digest(onto) == before


def test_editing_an_action_template_changes_the_condition_without_code(onto: Path) -> None:
    md = load_scene_metadata("FloorPlan1")
    md = hold(md, find(md, "Apple")["objectId"])
    mug = find(md, "Mug")["objectId"]
    sdt = SDT.load(reasoner="none", ontology_dir=onto)
    sdt.load_scene(md)
    assert not sdt.check("PickupObject", mug).valid
    path = onto / "sdt-actions.ttl"
    text = path.read_text(encoding="utf-8")
    assert text.count("ASK { ?agent sdt:handEmpty true }") == 1
    path.write_text(text.replace("ASK { ?agent sdt:handEmpty true }", "ASK { ?agent a sdt:Agent }"), encoding="utf-8")
    relaxed = SDT.load(reasoner="none", ontology_dir=onto)
    relaxed.load_scene(md)
    assert relaxed.check("PickupObject", mug).valid


# ---------------------------------------------------------------------------------- where edits land


def _installed_copy(tmp_path: Path) -> Path:
    """An ontology folder laid out as `pip install .` leaves it (a site-packages copy, no checkout around it)."""
    return Path(shutil.copytree(ONTOLOGY_DIR, tmp_path / "venv/lib/python3.11/site-packages/ontology",
                                ignore=shutil.ignore_patterns("__pycache__", ".sdt-edit")))


def _protege_edit(onto_dir: Path, out: Path) -> Path:
    from rdflib import BNode, Graph, Literal
    from rdflib.namespace import OWL, RDF, RDFS

    from sdt_kg.namespaces import SDT as NS

    g = Graph().parse(onto_dir / "sdt.owl", format="xml")
    r = BNode()
    for t in [(NS.Thermos, RDF.type, OWL.Class), (NS.Thermos, RDFS.subClassOf, NS.ThorObject),
              (NS.Thermos, RDFS.label, Literal("thermos", lang="en")),
              (NS.Thermos, RDFS.comment, Literal("A vacuum flask.", lang="en")),
              (NS.Thermos, NS.thorType, Literal("Thermos")), (NS.Thermos, RDFS.subClassOf, r),
              (r, RDF.type, OWL.Restriction), (r, OWL.onProperty, NS.hasDisposition), (r, OWL.someValuesFrom, NS.Pickupable)]:
        g.add(t)
    g.serialize(out, format="xml")
    return out


def _onto_import(*argv: str) -> int:
    import argparse

    from sdt_kg.protege import register_cli

    parser = argparse.ArgumentParser()
    register_cli(parser.add_subparsers())
    args = parser.parse_args(["import", *argv])
    return args.func(args)


def test_an_installed_copy_is_refused_with_the_two_ways_out(tmp_path: Path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import ontology
    from sdt_kg.transaction import InstalledCopyError

    installed = _installed_copy(tmp_path)
    before = digest(installed)
    with pytest.raises(InstalledCopyError, match=r"pip install -e \.") as err:
        OntologyEditor(installed, reasoner="none")
    assert "--dir" in str(err.value)
    monkeypatch.setattr(ontology, "ONTOLOGY_DIR", installed)  # this process as a non-editable install sees it
    monkeypatch.chdir(tmp_path)  # and the user is not in a checkout
    saved = _protege_edit(installed, tmp_path / "edited.owl")
    assert _onto_import(str(saved), "--reasoner", "none") == 1
    msg = capsys.readouterr().err
    assert "installed copy" in msg and "pip install -e ." in msg and "--dir" in msg and str(installed) in msg
    assert digest(installed) == before
    own = Path(shutil.copytree(installed, tmp_path / "mine"))  # the second way out: --dir
    assert _onto_import(str(saved), "--reasoner", "none", "--dir", str(own)) == 0
    assert f"wrote {own.resolve() / 'sdt-objects.ttl'}" in capsys.readouterr().err


def test_in_an_editable_checkout_git_diff_shows_exactly_the_edit(tmp_path: Path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import subprocess

    from sdt_kg.owl_export import write_owl

    repo = tmp_path / "clone"
    shutil.copytree(ONTOLOGY_DIR, repo / "ontology", ignore=shutil.ignore_patterns("__pycache__", ".sdt-edit"))
    shutil.copy(ONTOLOGY_DIR.parent / "pyproject.toml", repo / "pyproject.toml")
    write_owl(repo / "ontology")

    def git(*a: str) -> str:
        return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@example.org", *a], cwd=repo,
                              check=True, capture_output=True, text=True).stdout

    git("init", "-q")
    git("add", ".")
    git("commit", "-q", "-m", "clone")
    saved = _protege_edit(repo / "ontology", tmp_path / "edited.owl")
    monkeypatch.chdir(repo / "ontology")  # anywhere inside the checkout
    assert _onto_import(str(saved), "--reasoner", "none") == 0
    err = capsys.readouterr().err
    assert f"wrote {(repo / 'ontology' / 'sdt-objects.ttl').resolve()}" in err
    assert git("status", "--porcelain").split() == ["M", "ontology/sdt-objects.ttl", "M", "ontology/sdt.owl"]
    diff = git("diff", "-U0", "ontology/sdt-objects.ttl").splitlines()
    changes = [ln for ln in diff if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]
    assert changes and all(ln.startswith("+") for ln in changes)  # only the edit, added
    assert changes[0].startswith("+sdt:Thermos") and any("vacuum flask" in ln for ln in changes)
    from ontology import source_dir

    assert source_dir() == (repo / "ontology").resolve()


def test_reasoner_none_still_refuses_an_explicit_contradiction(onto: Path) -> None:
    before = digest(onto)
    with pytest.raises(EditRefused, match="structural check") as e:
        OntologyEditor(onto, reasoner="none").add_class("SelfDenyingMug", parent="Mug", description="x",
                                                        disjoint_with=["Mug"])
    assert "SelfDenyingMug is under both Mug and SelfDenyingMug, which are disjoint" in str(e.value)
    assert digest(onto) == before


def test_an_api_edit_regenerates_sdt_owl_in_the_same_transaction(onto: Path) -> None:
    from sdt_kg.transaction import owl_source_digest, turtle_digest

    result = OntologyEditor(onto, reasoner="none").add_class("Thermos", description="A vacuum flask.")
    assert [p.name for p in result.paths] == ["sdt-objects.ttl", "sdt.owl"] and all(p.is_absolute() for p in result.paths)
    assert owl_source_digest(onto) == turtle_digest(onto)
