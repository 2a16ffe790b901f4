"""The ontology's failure table: kinds, repairs and camera facts come from Turtle, not from Python."""
from __future__ import annotations

import pytest
from rdflib import Graph

from ontology import ONTOLOGY_DIR
from planner.recovery import _GraphSelect, default_recovery, read_recovery, recovery_of
from planner.resolver import classify

_NEW_KIND = """
@prefix sdt: <https://w3id.org/sdt-planner/ontology#> .
sdt:TooHotFailure a sdt:FailureKind ;
    sdt:failureKey "too_hot" ; sdt:order 0 ;
    sdt:errorPattern "is too hot to hold" ;
    sdt:persistentFailure true ;
    sdt:repairedBy [ a sdt:Repair ; sdt:repairAction sdt:ToggleObjectOff ; sdt:repairRole "controller" ; sdt:repairWeight 7 ] .
"""


def _table(extra: str = ""):
    g = Graph().parse(ONTOLOGY_DIR / "sdt-actions.ttl", format="turtle")
    if extra:
        g.parse(data=extra, format="turtle")
    return read_recovery(_GraphSelect(g))


def test_every_error_kind_the_resolver_knew_is_stated_in_the_ontology():
    rk = default_recovery()
    assert rk.classify("Target object not found within the specified visibility.") == "not_visible"
    assert rk.classify("Object not found") == "not_found"
    assert rk.classify("InvalidOperationException: Agent hand has something in it already! Can't pick up anything else") == "hand_full"
    assert rk.classify("Target must be OFF to open!") == "must_be_off"
    assert {"no_valid_position", "full", "wrong_type", "not_receptacle", "collision", "blocked"} == rk.persistent


def test_visibility_is_matched_before_the_shorter_not_found_pattern():
    # "Target object not found within ..." contains "object not found": sdt:order decides
    assert classify("Target object not found within the specified visibility.") == "not_visible"


def test_a_failure_kind_added_in_turtle_is_classified_and_repaired_without_code():
    rk = _table(_NEW_KIND)
    assert rk.classify("Mug|1 is too hot to hold") == "too_hot"
    assert "too_hot" in rk.persistent
    assert [(r.action, r.role, r.weight) for r in rk.spec("too_hot").repairs] == [("ToggleObjectOff", "controller", 7.0)]


def test_a_repair_role_outside_the_vocabulary_is_refused_with_the_valid_roles():
    bad = _NEW_KIND.replace('sdt:repairRole "controller"', 'sdt:repairRole "neighbour"')
    with pytest.raises(ValueError, match="neighbour.*focus, enclosing, controller, held, occupant, any"):
        _table(bad)


def test_viewpoint_actions_and_camera_facts_come_from_the_ontology():
    rk = default_recovery()
    assert rk.view["Crouch"].height < 0 < rk.view["Stand"].height
    assert rk.view["LookUp"].horizon < 0 < rk.view["LookDown"].horizon
    assert rk.is_view_action("Crouch") and not rk.is_view_action("GoToObject")
    assert rk.camera(0.9, True) == pytest.approx(1.575) and rk.camera(0.9, False) == pytest.approx(0.9)


def test_the_sdt_reads_the_same_table_as_the_bundled_file():
    from planner.solver import default_sdt

    assert recovery_of(default_sdt()) == default_recovery()
