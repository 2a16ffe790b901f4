"""Expert replay of ALFRED valid_seen in the emulator: the fidelity figure and the CLI."""
from __future__ import annotations

import json

import pytest

from planner.cli import main as sdt_main
from sim.alfred.tasks import find_task, load_compact_valid_seen
from sim.replay import format_report, replay_task, replay_tasks


@pytest.fixture(scope="module")
def full_report():
    return replay_tasks(load_compact_valid_seen())


def test_full_valid_seen_replay_reaches_95_percent(full_report) -> None:
    s = full_report.summary
    assert s["trajectories"] == 251
    failures = "\n".join(f"{f['task']}: {f['failure']}" for f in full_report.failures)
    assert s["rate"] >= 0.95, f"{s['goal_reached']}/251\n{failures}"


def test_full_replay_is_fast(full_report) -> None:
    assert full_report.seconds < 60


def test_every_failure_has_a_reason(full_report) -> None:
    for f in full_report.failures:
        assert f["reason"] and f["failure"]
    assert sum(full_report.summary["failure_reasons"].values()) == len(full_report.failures)


def test_cool_trajectory_replays_with_alfreds_bookkeeping() -> None:
    r = replay_task(find_task("pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17"))
    assert r.goal_reached and r.alfred.conditions_met == r.alfred.conditions_total == 3
    assert r.state.satisfied  # the bottle really is Cold and on the table
    assert [s.action for s in r.steps][:4] == ["PickupObject", "OpenObject", "PutObject", "CloseObject"]


def test_clean_trajectory_cleans_through_the_faucet() -> None:
    r = replay_task(find_task("pick_clean_then_place_in_recep-ButterKnife-None-Drawer-30"))
    assert r.goal_reached and r.state.satisfied
    assert "ToggleObjectOn" in [s.action for s in r.steps]


def test_unmappable_receptacle_is_reported_not_skipped() -> None:
    r = replay_task(find_task("pick_and_place_simple-SoapBar-None-Cart-401"))
    assert not r.goal_reached
    assert "no Cart in the 5.0.0 scene" in r.failure and r.reason.startswith("unmapped id")


def test_readable_report_lists_every_failure(full_report) -> None:
    text = format_report(full_report)
    assert f"/{full_report.summary['trajectories']} trajectories reach the goal" in text
    for f in full_report.failures:
        assert f["task"] in text


def test_cli_json_prints_summary_and_failures(capsys: pytest.CaptureFixture[str]) -> None:
    rc = sdt_main(["replay", "--split", "valid_seen", "--limit", "12", "--json", "--min-rate", "0"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["summary"]["trajectories"] == 12
    assert {"goal_reached", "rate", "state_goal_reached"} <= set(out["summary"])
    assert isinstance(out["failures"], list)
    assert out["summary"]["goal_reached"] == 12 - len(out["failures"])


def test_cli_rejects_unvendored_split_without_dir(capsys: pytest.CaptureFixture[str]) -> None:
    assert sdt_main(["replay", "--split", "valid_unseen"]) == 2
    assert "--alfred-dir" in capsys.readouterr().err
