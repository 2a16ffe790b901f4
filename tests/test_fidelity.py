"""``sdt fidelity``: the random-walk agreement of C_a with the emulated world, in a small configuration."""
from __future__ import annotations

import json

import pytest

from planner.cli import main
from planner.fidelity import ACTIONS, format_report, gated_replay, run_fidelity
from sdt_kg import SDT


@pytest.fixture(scope="module")
def sdt() -> SDT:
    return SDT.load()


@pytest.fixture(scope="module")
def report(sdt: SDT):
    return run_fidelity(["FloorPlan1", "FloorPlan301"], 120, seed=3, sdt=sdt)


def test_random_walk_agreement_meets_the_target(report) -> None:
    s = report.summary()
    assert s["trials"] == 240 and s["scored"] >= 230
    assert s["agreement"] >= 0.99 and s["valid_then_success"] >= 0.995
    for a, d in report.per_action().items():
        assert d["agreement"] is None or d["agreement"] >= 0.97, (a, d)


def test_the_walk_draws_every_action_and_reports_no_ops(report) -> None:
    per = report.per_action()
    assert set(per) == set(ACTIONS) and all(per[a]["n"] > 0 for a in ACTIONS)
    assert per["OpenObject"]["no_op"] + per["CloseObject"]["no_op"] > 0


def test_the_walk_is_deterministic_per_seed(sdt: SDT, report) -> None:
    again = run_fidelity(["FloorPlan1"], 120, seed=3, sdt=sdt)
    first = [t.to_dict() for t in report.trials if t.scene == "FloorPlan1"]
    assert [t.to_dict() for t in again.trials] == first
    other = run_fidelity(["FloorPlan1"], 120, seed=4, sdt=sdt)
    assert [t.to_dict() for t in other.trials] != first


def test_the_report_prints_the_table_and_the_confusion_counts(report) -> None:
    text = format_report(report)
    assert "overall agreement" in text and "V→fail" in text
    for a in ACTIONS:
        assert a in text


def test_cli_prints_json(capsys) -> None:
    assert main(["fidelity", "--scenes", "FloorPlan201", "--steps", "15", "--seed", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["summary"]["trials"] == 15 and set(out["per_action"]) == set(ACTIONS)


def test_cli_refuses_an_unknown_scene(capsys) -> None:
    assert main(["fidelity", "--scenes", "FloorPlan9999", "--steps", "5"]) == 2
    assert "FloorPlan9999" in capsys.readouterr().err


def test_gated_expert_replay_refuses_no_step_that_succeeds(sdt: SDT) -> None:
    out = gated_replay("valid_seen", limit=6, sdt=sdt)
    sdt.policies = frozenset()
    assert out["trajectories"] == 6 and out["checked_steps"] > 20
    assert out["refused_steps_that_succeed"] == 0
    assert out["goal_reached_with_gate"] == out["goal_reached"]
