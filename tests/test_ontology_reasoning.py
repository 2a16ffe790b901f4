"""The ontology loads in owlready2 from sdt.owl and HermiT finds it consistent and classifies it."""
from __future__ import annotations

import shutil
import time

import pytest

from sdt_kg.owl_export import ONTOLOGY_DIR

owlready2 = pytest.importorskip("owlready2")
pytestmark = pytest.mark.skipif(shutil.which("java") is None,
                                reason="HermiT needs a Java runtime (`java` not on PATH)")


@pytest.fixture(scope="module")
def reasoned():
    world = owlready2.World()
    onto = world.get_ontology((ONTOLOGY_DIR / "sdt.owl").resolve().as_uri()).load()
    t0 = time.perf_counter()
    with onto:
        owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
    print(f"HermiT classification: {time.perf_counter() - t0:.2f} s")
    return world, onto


def _cls(onto, name):
    c = onto.search_one(iri=f"https://w3id.org/sdt-planner/ontology#{name}")
    assert c is not None, name
    return c


def test_owlready2_loads_every_object_class_from_sdt_owl(reasoned):
    _, onto = reasoned
    thor = _cls(onto, "ThorObject")
    assert len([c for c in thor.subclasses()]) >= 130


def test_hermit_reports_the_ontology_consistent_with_no_unsatisfiable_class(reasoned):
    world, _ = reasoned  # an inconsistent ontology raises OwlReadyInconsistentOntologyError in the fixture
    assert list(world.inconsistent_classes()) == []


@pytest.mark.parametrize("sub,sup", [("Mug", "PickupableObject"), ("Mug", "ReceptacleObject"),
                                     ("Fridge", "OpenableObject"), ("Potato", "CookableObject"),
                                     ("Apple", "SliceableObject"), ("Faucet", "ToggleableObject")])
def test_hermit_classifies_types_under_the_defined_disposition_classes(reasoned, sub, sup):
    _, onto = reasoned
    assert _cls(onto, sup) in _cls(onto, sub).ancestors()


@pytest.mark.parametrize("sub,sup", [("StoveBurner", "ToggleableObject"), ("Egg", "CookableObject"),
                                     ("Fridge", "PickupableObject")])
def test_hermit_does_not_infer_dispositions_the_metadata_denies(reasoned, sub, sup):
    _, onto = reasoned
    assert _cls(onto, sup) not in _cls(onto, sub).ancestors()
