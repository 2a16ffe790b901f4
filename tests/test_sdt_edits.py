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
    return Path(shutil.copytree(ONTOLOGY_DIR, tmp_path / "onto"))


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
