"""One proposer syntax, NAME or noisy:P[:NAME], parsed by one function for the CLI (sdt plan, sdt eval) and POST /plan."""
from __future__ import annotations

import pytest

from planner.proposers import ProposerSpec, get_proposer, parse_proposer_spec


@pytest.mark.parametrize("spec,parsed", [("symbolic", ProposerSpec("symbolic")), ("claude", ProposerSpec("claude")),
                                         ("noisy:0.2", ProposerSpec("symbolic", 0.2)),
                                         ("noisy:0:claude", ProposerSpec("claude", 0.0)),
                                         ("noisy:1:scripted", ProposerSpec("scripted", 1.0))])
def test_valid_specs_parse(spec: str, parsed: ProposerSpec) -> None:
    assert parse_proposer_spec(spec) == parsed


@pytest.mark.parametrize("spec,words", [("symbolc", "symbolic"), ("noisy", "noisy:P"), ("noisy:x", "not a number"),
                                        ("noisy:1.5", "outside [0, 1]"), ("noisy:0.2:gpt", "unknown inner proposer"),
                                        ("noisy:0.1:claude:extra", "noisy:P")])
def test_invalid_specs_name_the_syntax(spec: str, words: str) -> None:
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
        parse_proposer_spec(spec)


def test_a_noisy_spec_wraps_the_named_proposer_with_the_seed() -> None:
    p = get_proposer("noisy:0.3:symbolic", seed=7)
    assert (p.name, p.p, p.seed, p.inner.name, p.label) == ("noisy", 0.3, 7, "symbolic", "emulated proposer error")


def test_sdt_eval_reads_a_noisy_proposer_as_a_noise_level() -> None:
    from planner.cli import build_parser
    from planner.eval_cli import config_from_args

    c = config_from_args(build_parser().parse_args(["eval", "--proposer", "noisy:0.2"]))
    assert (c.proposer, c.noise) == ("symbolic", (0.2,))


@pytest.mark.timeout(300)
def test_post_plan_takes_the_same_syntax() -> None:
    from fastapi.testclient import TestClient

    from planner.service_routes import plan_router
    from sdt_kg import SDT
    from sdt_kg.service import create_app
    from sim.scenes import list_scenes, load_scene_metadata

    app = create_app(SDT.load(), scene_loader=load_scene_metadata, scene_names=list_scenes, routers=[plan_router()])
    client = TestClient(app, raise_server_exceptions=False)
    r = client.post("/plan", json={"paper_task": 5, "proposer": "noisy:0.5", "seed": 3})
    assert r.status_code == 200, r.text
    assert r.json()["proposer"] == "noisy"
    bad = client.post("/plan", json={"paper_task": 5, "proposer": "noisy:2"})
    assert bad.status_code == 422 and "outside [0, 1]" in bad.json()["detail"]
