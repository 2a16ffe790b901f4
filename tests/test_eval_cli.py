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


def _fake_eval(tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> str:
    from planner.cli import build_parser
    from planner.eval_cli import run
    from tests.test_evaluation import fake_solve

    args = build_parser().parse_args(["eval", "--limit", "2", "--no-progress", "--json", str(tmp_path / "r.json"),
                                      "--plot", str(tmp_path / "f.png"), "--noise", "0.4", *extra])
    assert run(args, solve_fn=fake_solve) == 0
    return capsys.readouterr().out


def test_default_tables_fit_100_columns_with_ours_beside_the_papers(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = _fake_eval(tmp_path, capsys)
    too_wide = [line for line in out.splitlines() if len(line.rstrip()) > 100]
    assert too_wide == []
    for needle in ("No.", "Fail.", "Repl.", "Succ.", "ours / the paper's", "Goal-", "Gate", "--wide",
                   "Ablation", "Failure Resolver", "emulated proposer error", "paper (reported)"):
        assert needle in out, needle
    assert "Place a cooked potato slice in" in out
    assert "…/" not in out and "/…" not in out  # no number cut by the squeeze
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["summary"]["noise_study"]["label"] == "emulated proposer error"
    assert (tmp_path / "f.png").stat().st_size > 1000


def test_wide_shows_every_column(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = _fake_eval(tmp_path, capsys, "--wide")
    for needle in ("State", "LLM", "Tokens", "Wall", "paper", "Place a cooked potato slice in the sink",
                   "+ Failure Resolver + Re-planner"):
        assert needle in out, needle
    assert max(len(line.rstrip()) for line in out.splitlines()) > 100


def test_an_unwritable_output_fails_before_any_episode(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from planner.eval_cli import run
    from planner.cli import build_parser

    ran: list[object] = []
    (tmp_path / "file").write_text("x")
    for option, path in (("--json", str(tmp_path)), ("--plot", str(tmp_path / "file" / "f.png"))):
        args = build_parser().parse_args(["eval", "--limit", "1", option, path])
        assert run(args, solve_fn=lambda *a, **k: ran.append(a)) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and option in err
    assert ran == []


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
    assert "Place a cooked potato slice in" in capsys.readouterr().out  # cut to fit 100 columns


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


def test_every_figure_title_names_suite_goal_faults_and_proposer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    import matplotlib.figure

    titles: list[str] = []
    real_savefig = matplotlib.figure.Figure.savefig

    def spy(fig: matplotlib.figure.Figure, *a: object, **k: object) -> None:
        titles.extend(ax.get_title() for ax in fig.axes)
        real_savefig(fig, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    _fake_eval(tmp_path, capsys, "--goal", "oracle", "--faults", "in_closed")
    assert len(titles) == 2  # ablation and noise panels
    for t in titles:
        for needle in ("suite paper-table1", "goal oracle", "faults in_closed", "proposer symbolic"):
            assert needle in t, (needle, t)


@pytest.mark.parametrize("terminal", [False, True], ids=["pipe", "terminal"])
def test_progress_bars_draw_only_on_a_terminal(terminal: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    from planner.cli import build_parser
    from planner.eval_cli import run
    from tests.test_evaluation import fake_solve

    monkeypatch.delenv("FORCE_COLOR", raising=False)
    if terminal:
        monkeypatch.setenv("FORCE_COLOR", "1")  # rich then treats stderr as a terminal
    assert run(build_parser().parse_args(["eval", "--limit", "2", "--setups", "replanner"]), solve_fn=fake_solve) == 0
    eval_err = capsys.readouterr().err
    assert main(["replay", "--limit", "2", "--min-rate", "0"]) in (0, 1)
    replay_err = capsys.readouterr().err
    if terminal:
        assert "sdt eval" in eval_err and "sdt replay" in replay_err
        for err in (eval_err, replay_err):
            assert err.endswith("\x1b[1A\x1b[2K")  # transient: the finished bar's line is erased
    else:
        assert eval_err == "" and replay_err == ""


def test_default_tables_fit_100_columns_without_the_papers_numbers(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import io

    from planner.eval_cli import print_report, report_console

    _fake_eval(tmp_path, capsys)
    res = json.loads((tmp_path / "r.json").read_text())
    for t in res["tasks"]:  # as on valid_seen or an ALFRED directory: no paper row, long failure reasons
        t["paper"], t["failure_reason"] = None, "unresolved execution failure: not_visible, then the object moved"
    res["summary"]["paper"] = None
    buf = io.StringIO()
    print_report(res, report_console(file=buf))
    out = buf.getvalue()
    assert max(len(line.rstrip()) for line in out.splitlines()) <= 100
    assert "Failure reason" in out and "not_visible" in out and "--wide" in out
    header = next(line for line in out.splitlines() if "Instruction" in line)
    assert "#" in header and "…" not in header
