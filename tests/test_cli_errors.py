"""Bad input to the ``sdt`` CLI: every error is one line on stderr and exit 2, with no traceback unless --debug."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from planner.cli import main

ROOT = Path(__file__).resolve().parents[1]
WINE = "pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17"


def _corpus(tmp: Path) -> list[tuple[str, list[str], str]]:
    """(case, argv, a word the message must contain)."""
    (tmp / "a_file").write_text("x")
    (tmp / "out_dir").mkdir()
    bad_types = tmp / "bad_types.json"
    bad_types.write_text(json.dumps({"objects": [{"objectId": 3, "objectType": "Apple"}]}))
    bad_objects = tmp / "bad_objects.json"
    bad_objects.write_text(json.dumps({"objects": "Apple"}))
    bad_position = tmp / "bad_position.json"
    bad_position.write_text(json.dumps({"objects": [{"objectId": "Apple|1", "objectType": "Apple", "position": [1]}]}))
    broken_owl = tmp / "broken.owl"
    broken_owl.write_text('<?xml version="1.0"?>\n<Ontology xmlns="http://www.w3.org/2002/07/owl#">'
                          '<Declaration><Class IRI="#A"/></Declaration', encoding="utf-8")
    onto = tmp / "ontology"
    shutil.copytree(ROOT / "ontology", onto)
    return [
        ("json is a directory", ["eval", "--limit", "1", "--json", str(tmp / "out_dir")], "directory"),
        ("json under a file", ["eval", "--limit", "1", "--json", str(tmp / "a_file" / "r.json")], "a_file"),
        ("plot under a device", ["eval", "--limit", "1", "--plot", "/dev/null/f.png"], "/dev/null"),
        ("export to a directory", ["onto", "export", "-o", str(tmp / "out_dir")], "out_dir"),
        ("export under a file", ["onto", "export", "-o", str(tmp / "a_file" / "sdt.owl")], "a_file"),
        ("missing store directory", ["query", "--backend", f"oxigraph:{tmp / 'no' / 'such' / 'dir'}", "ASK {}"], "such"),
        ("ann out of range", ["plan", "--alfred", WINE, "--ann", "99"], "out of range"),
        ("negative ann", ["plan", "--alfred", WINE, "--ann", "-1"], "--ann"),
        ("missing ALFRED directory (plan)", ["plan", "--alfred", WINE, "--alfred-dir", str(tmp / "nope")], "not found"),
        ("missing ALFRED directory (replay)", ["replay", "--alfred-dir", str(tmp / "nope")], "not found"),
        ("missing ALFRED directory (eval)", ["eval", "--suite", str(tmp / "nope")], "no such path"),
        ("state-json: id not a string", ["check", "OpenObject", "Fridge", "--state-json", str(bad_types)], "objectId"),
        ("state-json: objects not a list", ["check", "OpenObject", "Fridge", "--state-json", str(bad_objects)], "objects"),
        ("state-json: position not an object", ["check", "PickupObject", "Apple", "--state-json", str(bad_position)],
         "position"),
        ("state-json: not JSON", ["check", "OpenObject", "Fridge", "--state-json", str(tmp / "a_file")], "state-json"),
        ("OWL/XML parse error", ["onto", "import", str(broken_owl), "--dir", str(onto), "--reasoner", "none"], ""),
        ("unknown action", ["check", "Fly", "Apple", "--scene", "FloorPlan1"], "valid actions: CloseObject"),
        ("holding an unknown object", ["check", "PutObject", "Apple", "Fridge", "--scene", "FloorPlan1",
                                       "--holding", "Zorblax"], "Zorblax"),
        ("malformed proposer spec", ["plan", "x", "--scene", "FloorPlan1", "--proposer", "noisy:lots"], "noisy:P"),
        ("bad integer option", ["eval", "--workers", "many"], "--workers"),
        ("unknown subcommand option", ["check", "OpenObject", "--frobnicate"], "frobnicate"),
    ]


def test_every_bad_input_gives_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad: list[str] = []
    for case, argv, needle in _corpus(tmp_path):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse's usage errors
            rc = int(exc.code or 0)
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if line.strip()]
        if rc != 2 or len(lines) != 1 or "Traceback" in err or needle.lower() not in err.lower():
            bad.append(f"{case}: rc={rc} stderr={err!r}")
    assert bad == []


def test_a_failed_import_leaves_the_ontology_files_unchanged(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    onto = tmp_path / "ontology"
    shutil.copytree(ROOT / "ontology", onto)
    before = {p.name: p.read_bytes() for p in onto.glob("*.ttl")}
    broken = tmp_path / "broken.owl"
    broken.write_text("<rdf:RDF xmlns:rdf='http://www.w3.org/1999/02/22-rdf-syntax-ns#'><oops", encoding="utf-8")
    assert main(["onto", "import", str(broken), "--dir", str(onto), "--reasoner", "none"]) != 0
    assert {p.name: p.read_bytes() for p in onto.glob("*.ttl")} == before


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    with pytest.raises(IsADirectoryError):
        main(["onto", "export", "-o", str(tmp_path), "--debug"])


def test_the_unknown_action_error_lists_every_valid_action(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "Fly", "Apple", "--scene", "FloorPlan1"]) == 2
    err = capsys.readouterr().err
    assert "unknown action 'Fly'" in err
    for action in ("PickupObject", "PutObject", "OpenObject", "SliceObject", "GoToObject", "Crouch"):
        assert action in err


@pytest.mark.parametrize("argv", [["plan", "Put a chilled apple on the counter", "--scene", "FloorPlan1", "--proposer",
                                   "claude"],
                                  ["eval", "--proposer", "claude"],
                                  ["plan", "x", "--scene", "FloorPlan1", "--proposer", "noisy:0.2:claude"]],
                         ids=["plan", "eval", "noisy-claude"])
def test_a_missing_api_key_is_reported_before_the_sdk_or_the_sdt_loads(argv: list[str]) -> None:
    import subprocess
    import sys

    code = ("import sys\nfrom planner.cli import main\n"
            f"rc = main({argv!r})\n"
            "print(rc, *[m in sys.modules for m in ('anthropic', 'pyoxigraph', 'sim.emulator')])")  # SDK, store, world
    env = {k: v for k, v in __import__("os").environ.items() if k != "ANTHROPIC_API_KEY"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120, cwd=ROOT)
    assert p.stdout.split() == ["2", "False", "False", "False"], (p.stdout, p.stderr)
    assert p.stderr.count("\n") == 1 and "ANTHROPIC_API_KEY is not set" in p.stderr


def test_a_goal_of_two_classes_read_from_words_is_planned_and_checked(capsys) -> None:
    """The planner searches the SDT's action model for any goal the reader builds, not a fixed plan shape."""
    assert main(["plan", "Put a knife and a fork in the sink", "--scene", "FloorPlan1"]) == 0
    out = capsys.readouterr().out
    assert "satisfied 2/2" in out and "Fork|" in out and "Knife|" in out
