"""``sdt eval``: option errors, the printed tables, the files it writes, and the real planner end to end."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from planner import evaluation as ev
from planner.cli import main


def _err(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    rc = main(["eval", *argv])
    out = capsys.readouterr()
    assert rc == 2, out.out
    return out.err


@pytest.mark.parametrize("argv, needle", [
    (["--suite", "no-such-suite"], "unknown suite 'no-such-suite'"),
    (["--types", "clean,fry"], "unknown task type 'fry'"),
    (["--setups", "planner,oracle"], "unknown setup(s) 'oracle'"),
    (["--faults", "dirty,lava"], "unknown fault(s) 'lava'"),
    (["--noise", "2"], "outside [0, 1]"),
    (["--proposer", "gpt"], "unknown proposer 'gpt'"),
    (["--workers", "0"], "--workers must be at least 1"),
])
def test_bad_options_exit_2_with_a_clear_message(capsys: pytest.CaptureFixture[str], argv: list[str], needle: str) -> None:
    err = _err(capsys, argv)
    assert err.startswith("sdt eval: error:") and needle in err


def test_claude_without_a_key_fails_before_any_episode(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ANTHROPIC_API_KEY", raising=False)
    err = _err(capsys, ["--proposer", "claude", "--limit", "1"])
    assert "ANTHROPIC_API_KEY" in err and "--proposer symbolic" in err


def test_goal_mode_is_restricted_by_argparse(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--goal", "pddl"])
    assert exc.value.code == 2 and "invalid choice: 'pddl'" in capsys.readouterr().err


def test_options_reach_the_config() -> None:
    from planner.cli import build_parser
    from planner.eval_cli import config_from_args

    args = build_parser().parse_args(["eval", "--suite", "valid_seen-chc", "--types", "cool,heat", "--goal", "oracle",
                                      "--faults", "in_closed", "--seed", "5", "--setups", "replanner", "--noise",
                                      "0.2,0.1", "--workers", "2", "--limit", "7"])
    c = config_from_args(args)
    assert (c.suite, c.types, c.goal, c.faults, c.seed, c.setups, c.noise, c.workers, c.limit) == (
        "valid_seen-chc", ("cool", "heat"), "oracle", "in_closed", 5, ("replanner",), (0.1, 0.2), 2, 7)


# ---------------------------------------------------------------------------- with a fake solve


def test_table_prints_our_columns_beside_the_papers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from planner.cli import build_parser
    from planner.eval_cli import run
    from tests.test_evaluation import fake_solve

    args = build_parser().parse_args(["eval", "--limit", "2", "--no-progress", "--json", str(tmp_path / "r.json"),
                                      "--plot", str(tmp_path / "f.png"), "--noise", "0.4"])
    assert run(args, solve_fn=fake_solve) == 0
    out = capsys.readouterr().out
    for needle in ("No.", "Fail.", "Repl.", "Succ.", "paper", "Goal", "Gate", "LLM", "Tokens", "Wall",
                   "Ablation", "Failure Resolver", "emulated proposer error", "paper (reported)"):
        assert needle in out, needle
    assert "Place a cooked potato slice in the sink" in out
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["summary"]["noise_study"]["label"] == "emulated proposer error"
    assert (tmp_path / "f.png").stat().st_size > 1000


# ---------------------------------------------------------------------------- the real planner


@pytest.mark.timeout(300)
def test_real_eval_runs_offline_and_writes_json_and_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["eval", "--suite", "paper-table1", "--limit", "1", "--setups", "planner,replanner", "--faults", "paper",
               "--no-progress", "--json", str(tmp_path / "t.json"), "--plot", str(tmp_path / "t.png")])
    assert rc == 0
    res = json.loads((tmp_path / "t.json").read_text())
    rec = next(r for r in res["tasks"] if r["setup"] == "replanner")
    assert rec["paper_task_id"] == 1 and rec["paper"]["no_failure"] == 2
    assert rec["faults"] and {f["name"] for f in rec["faults"]} == {"in_closed", "hand_full"}
    assert rec["episode"]["steps"] and "alfred" in rec["episode"]["checks"]
    assert rec["episode"]["usage"]["calls"] == 0  # the offline proposer makes no LLM calls
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
    assert "Place a cooked potato slice in the sink" in capsys.readouterr().out


@pytest.mark.timeout(300)
def test_real_eval_with_two_workers_equals_one_worker() -> None:
    c1 = ev.make_config(suite="paper-table1", limit=3, setups="replanner", faults="paper", workers=1)
    c2 = ev.make_config(suite="paper-table1", limit=3, setups="replanner", faults="paper", workers=2)
    a, b = ev.evaluate(c1), ev.evaluate(c2)
    assert json.dumps(ev.without_timings(a), sort_keys=True) == json.dumps(ev.without_timings(b), sort_keys=True)


def test_real_path_suite_runs_on_an_alfred_directory(tmp_path: Path) -> None:
    from tests.test_evaluation import _alfred_split

    split = _alfred_split(tmp_path)
    res = ev.evaluate(ev.make_config(suite=str(split), setups="replanner", limit=1))
    rec: dict[str, Any] = res["tasks"][0]
    assert rec["task"].startswith("pick_") and rec["episode"]["checks"]["alfred"]["conditions_total"] > 0
