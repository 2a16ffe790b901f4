"""The sdt query / check / onto CLI: output and exit codes."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from planner.cli import main
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, hold


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_check_valid_exits_0(capsys) -> None:
    rc, out, _ = run(capsys, "check", "OpenObject", "Fridge", "--scene", "FloorPlan1")
    assert rc == 0 and out.startswith("valid: OpenObject Fridge|")


def test_check_invalid_exits_1_with_explanation(capsys, tmp_path: Path) -> None:
    md = load_scene_metadata("FloorPlan1")
    apple, fridge = find(md, "Apple")["objectId"], find(md, "Fridge")["objectId"]
    state = tmp_path / "state.json"
    state.write_text(json.dumps(hold(md, apple)))
    rc, out, _ = run(capsys, "check", "PutObject", apple, "Fridge", "--state-json", str(state), "--json")
    assert rc == 1
    res = json.loads(out)
    assert res["valid"] is False and res["target"] == fridge and "closed" in res["explanation"]


def test_check_unknown_object_exits_2_with_close_matches(capsys) -> None:
    rc, _, err = run(capsys, "check", "OpenObject", "Frige", "--scene", "FloorPlan1")
    assert rc == 2 and "Fridge" in err


def test_check_unknown_scene_exits_2(capsys) -> None:
    rc, _, err = run(capsys, "check", "OpenObject", "Fridge", "--scene", "FloorPlan9999")
    assert rc == 2 and "unknown scene" in err


def test_query_formats(capsys) -> None:
    q = "SELECT ?id ?open WHERE { ?f a sdt:Fridge ; sdt:objectId ?id ; sdt:isOpen ?open }"
    rc, out, _ = run(capsys, "query", "--scene", "FloorPlan1", "--format", "json", q)
    assert rc == 0 and json.loads(out) == [{"id": "Fridge|-02.10|+00.00|+01.07", "open": False}]
    rc, out, _ = run(capsys, "query", "--scene", "FloorPlan1", "--format", "csv", q)
    assert out.splitlines() == ["id,open", "Fridge|-02.10|+00.00|+01.07,false"]
    rc, out, _ = run(capsys, "query", "--scene", "FloorPlan1", q)
    assert "Fridge|-02.10|+00.00|+01.07" in out and "(1 row)" in out


def test_query_malformed_exits_2(capsys) -> None:
    rc, _, err = run(capsys, "query", "SELEC ?x WHERE { ?x ?p ?o }")
    assert rc == 2 and "SPARQL error" in err


def test_onto_validate_and_export(capsys, tmp_path: Path) -> None:
    rc, out, _ = run(capsys, "onto", "validate", "--reasoner", "none")
    assert rc == 0 and out.startswith("valid")
    target = tmp_path / "sdt.owl"
    rc, _, _ = run(capsys, "onto", "export", "--format", "owl", "-o", str(target))
    from rdflib import Graph

    assert rc == 0 and len(Graph().parse(target, format="xml")) > 1000


def test_check_holding_and_open_set_up_the_state(capsys) -> None:
    rc, _, _ = run(capsys, "check", "PutObject", "Apple", "Fridge", "--scene", "FloorPlan1")
    assert rc == 1  # nothing held
    rc, out, _ = run(capsys, "check", "PutObject", "Apple", "Fridge", "--scene", "FloorPlan1", "--holding", "Apple")
    assert rc == 1 and "is closed" in out  # held now; the fridge is still closed
    rc, out, _ = run(capsys, "check", "PutObject", "Apple", "Fridge", "--scene", "FloorPlan1", "--holding", "Apple",
                     "--open", "Fridge")
    assert rc == 0 and out.startswith("valid: PutObject Apple|")


def test_check_on_switches_an_appliance_on(capsys) -> None:
    rc, out, _ = run(capsys, "check", "ToggleObjectOn", "Microwave", "--scene", "FloorPlan1")
    assert rc == 0
    rc, out, _ = run(capsys, "check", "ToggleObjectOn", "Microwave", "--scene", "FloorPlan1", "--on", "Microwave")
    assert rc == 1 and "already on" in out


def test_check_state_options_refuse_what_the_metadata_forbids(capsys) -> None:
    rc, _, err = run(capsys, "check", "PutObject", "Apple", "Fridge", "--scene", "FloorPlan1", "--holding", "Fridge")
    assert rc == 2 and "cannot be picked up" in err
    rc, _, err = run(capsys, "check", "OpenObject", "Fridge", "--scene", "FloorPlan1", "--open", "Apple")
    assert rc == 2 and "cannot be opened" in err


def test_check_of_a_no_op_is_valid_and_says_it_changes_nothing(capsys) -> None:
    rc, out, _ = run(capsys, "check", "OpenObject", "Fridge", "--scene", "FloorPlan1", "--open", "Fridge")
    assert rc == 0 and "no-op:" in out and "already open" in out
