"""``sdt eval``: run a suite of ALFRED tasks, print the paper's Table 1 beside ours, the ablation, and plot it.

Examples::

    sdt eval --suite paper-table1 --faults paper --json out/table1.json --plot out/table1.png
    sdt eval --suite valid_seen-chc --goal oracle --setups replanner --workers 2
    sdt eval --suite paper-table1 --faults paper --noise 0,0.1,0.2,0.3 --plot out/noise.png
    sdt eval --suite /data/alfred/json_2.1.0/valid_unseen

``--noise`` results are **emulated proposer error** (a seeded NoisyProposer), never an LLM result.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any, Mapping, Sequence

from planner.evaluation import (
    DEFAULT_TYPES,
    GOAL_MODES,
    NOISE_LABEL,
    SETUP_LABELS,
    SETUPS,
    SUITES,
    EvalConfig,
    EvalError,
    evaluate,
    make_config,
    plot_results,
    write_json,
)

_MARK = {True: "✓", False: "✗"}


def register(subparsers: Any, context: Any) -> None:
    """Add ``sdt eval`` to the top-level CLI."""
    p = subparsers.add_parser(
        "eval",
        help="evaluate the planner on ALFRED suites: Table 1 beside the paper, the ablation, the noise study",
        description="Run ALFRED instructions through the planner under the paper's three setups and report the "
                    "paper's Table 1 columns, success and goal-condition rates by both goal checks, and the ablation. "
                    f"--noise results are labelled '{NOISE_LABEL}', never an LLM result.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("Examples::", 1)[1].split("``--noise``", 1)[0] if __doc__ else None,
    )
    p.add_argument("--suite", default="paper-table1",
                   help=f"{' | '.join(SUITES)} | PATH to an ALFRED json_2.1.0 split directory (default: paper-table1)")
    p.add_argument("--types", default=",".join(DEFAULT_TYPES),
                   help="task types, comma-separated: clean,heat,cool,simple,two,look,movable or all (default: clean,heat,cool)")
    p.add_argument("--goal", default="nl", choices=GOAL_MODES,
                   help="nl: the proposer sees only the instruction; oracle: it also gets ALFRED's pddl_params goal")
    p.add_argument("--faults", default="none",
                   help="none | paper (the per-task preset of sim/data/alfred/PAPER_FAULTS.md) | all | a comma list")
    p.add_argument("--seed", type=int, default=0, help="seed of faults and noise (default 0)")
    p.add_argument("--proposer", default="symbolic", help="symbolic (offline, default) | claude (needs ANTHROPIC_API_KEY)")
    p.add_argument("--setups", default=",".join(SETUPS),
                   help="comma list of planner (triplets only), resolver (+ failure resolver), replanner (+ both)")
    p.add_argument("--noise", default=None, metavar="P[,P...]",
                   help=f"{NOISE_LABEL}: wrap the proposer in a seeded NoisyProposer with probability P per triplet "
                        "(one P or a list such as 0,0.1,0.2,0.3; the clean baseline P=0 always runs)")
    p.add_argument("--workers", type=int, default=1, help="parallel processes (results do not depend on it)")
    p.add_argument("--limit", type=int, default=None, metavar="K", help="only the first K instructions of the suite")
    p.add_argument("--json", dest="json_out", default=None, metavar="OUT", help="write the results (docs/RESULTS_SCHEMA.md)")
    p.add_argument("--plot", default=None, metavar="OUT.png", help="write the ablation (and noise) figure")
    p.add_argument("--max-resolver-iterations", type=int, default=4, help="resolver iterations per failure (default 4)")
    p.add_argument("--max-replans", type=int, default=3, help="replanner iterations (default 3)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-per-task", action="store_true", help="print only the aggregate tables")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> EvalConfig:
    """Validate the parsed options into an EvalConfig (EvalError with a clear message otherwise)."""
    return make_config(suite=args.suite, types=args.types, goal=args.goal, faults=args.faults, seed=args.seed,
                       proposer=args.proposer, setups=args.setups, noise=args.noise, workers=args.workers,
                       limit=args.limit, max_resolver_iterations=args.max_resolver_iterations,
                       max_replans=args.max_replans)


def _fail(msg: str) -> int:
    print(f"sdt eval: error: {msg}", file=sys.stderr)
    return 2


def _check_proposer(name: str) -> None:
    """Build the proposer once up front, so a missing API key or unknown name fails before any episode."""
    from planner.proposers import get_proposer

    get_proposer(name)


def run(args: argparse.Namespace, solve_fn: Any = None) -> int:
    """Entry point of ``sdt eval``; 0 when it ran (whatever the success rate), 2 on a bad option."""
    from planner.proposers.base import ProposerError

    try:
        config = config_from_args(args)
        _check_proposer(config.proposer)
    except (EvalError, ValueError, ProposerError) as exc:  # FaultError is a ValueError too
        return _fail(str(exc))
    from rich.console import Console

    out = Console(width=None if sys.stdout.isatty() else 200, highlight=False)  # pipes: no 80-column squeeze
    err = Console(stderr=True)
    try:
        results = _run_with_progress(config, solve_fn, err, enabled=not args.no_progress)
    except EvalError as exc:
        return _fail(str(exc))
    print_report(results, out, per_task=not args.no_per_task)
    if args.json_out:
        p = write_json(results, args.json_out)
        out.print(f"results written to {p}")
    if args.plot:
        p = plot_results(results, args.plot)
        out.print(f"figure written to {p}")
    return 0


def _run_with_progress(config: EvalConfig, solve_fn: Any, console: Any, enabled: bool) -> dict[str, Any]:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    if not enabled:
        return evaluate(config, solve_fn)
    if not console.is_terminal:  # a pipe or a log file: plain lines every 5 %, no live bar
        seen = {"n": 0, "ok": 0}

        def line(total: int, rec: Mapping[str, Any] | None) -> None:
            if rec is None:
                console.print(f"sdt eval: {total} episodes ({config.suite}, {config.workers} worker(s))")
                return
            seen["n"] += 1
            seen["ok"] += int(rec["metrics"]["success"])
            if seen["n"] == total or seen["n"] % max(1, total // 20) == 0:
                console.print(f"sdt eval: {seen['n']}/{total} done, {seen['ok']} succeeded")

        return evaluate(config, solve_fn, line)
    with Progress(TextColumn("[bold]sdt eval[/] {task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("ok {task.fields[ok]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                  console=console, transient=False) as bar:
        state: dict[str, Any] = {"id": None, "ok": 0}

        def tick(total: int, rec: Mapping[str, Any] | None) -> None:
            if state["id"] is None:
                state["id"] = bar.add_task(f"{config.suite} ({config.workers} worker{'s' * (config.workers > 1)})",
                                           total=total, ok=0)
            if rec is not None:
                state["ok"] += int(rec["metrics"]["success"])
                bar.update(state["id"], advance=1, ok=state["ok"],
                           description=f"{config.suite} · {rec['setup']}" + (f" · P={rec['noise']:g}" if rec["noise"] else ""))

        return evaluate(config, solve_fn, tick)


# ---------------------------------------------------------------------------- printing


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _ipf(xs: Sequence[int]) -> str:
    return ",".join(str(i) for i in xs) if xs else "0"


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return _MARK[v]
    return "–" if v is None else str(v)


def per_task_table(results: Mapping[str, Any]) -> Any:
    """Table 1: one row per instruction (primary setup, no noise); the paper's columns beside ours."""
    from rich.table import Table

    summary, cfg = results["summary"], results["config"]
    primary = summary["primary_setup"]
    setups = [a["setup"] for a in summary["ablation"]]
    clean = [r for r in results["tasks"] if r["noise"] == 0.0]
    rows = [r for r in clean if r["setup"] == primary]
    by_setup = {(r["key"], r["setup"]): r for r in clean}
    has_paper = any(r.get("paper") for r in rows)
    t = Table(title=f"Per task — setup {primary} ({SETUP_LABELS[primary]}), suite {cfg['suite']}, "
                    f"faults {cfg['faults']}, goal {cfg['goal']}, proposer {cfg['proposer']}",
              title_justify="left", show_lines=False)
    t.add_column("#", justify="right")
    t.add_column("Instruction", max_width=40, overflow="ellipsis", no_wrap=True)
    for name in ("No.\nFail.", "Iter./\nFail.", "Repl.\nIter.", "Succ."):  # the paper's Table 1 columns
        t.add_column(name, justify="center", header_style="bold cyan", no_wrap=True)
    for name in ("State\ncheck", "Goal\ncond.", "Gate\nrej.", "LLM\ncalls", "Tokens\nin/out", "Wall\ns"):
        t.add_column(name, justify="right", no_wrap=True)
    if len(setups) > 1:
        t.add_column("Abl.\n" + "/".join(s[:2] for s in setups), justify="center", no_wrap=True)
    if has_paper:  # the paper's own numbers, a separate column group
        for name in ("paper\nNo.F.", "paper\nIt./F.", "paper\nRepl.", "paper\nSucc."):
            t.add_column(name, justify="center", header_style="bold magenta", no_wrap=True)
    else:
        t.add_column("Failure reason", max_width=40, overflow="ellipsis", no_wrap=True)
    for i, r in enumerate(rows, 1):
        m = r["metrics"]
        cells = [str(r["paper_task_id"] or i), r["instruction"], str(m["no_failures"]), _ipf(m["iterations_per_failure"]),
                 str(m["replanner_iterations"]), _MARK[m["success"]], _MARK[m["state_success"]],
                 f"{m['goal_condition_rate']:.2f}", str(m["gate_rejections"]), str(m["llm_calls"]),
                 f"{m['input_tokens']}/{m['output_tokens']}", f"{m['wall_time']:.2f}"]
        if len(setups) > 1:
            cells.append(" ".join(_MARK[by_setup[(r["key"], s)]["metrics"]["success"]] if (r["key"], s) in by_setup else "–"
                                  for s in setups))
        if has_paper:
            p = r.get("paper") or {}
            cells += [_cell(p.get("no_failure")), _cell(p.get("iteration_per_failure")),
                      _cell(p.get("replanner_iteration")), _cell(p.get("success"))]
        else:
            cells.append(r.get("failure_reason") or "")
        t.add_row(*cells)
    if has_paper:
        t.caption = "paper columns: the paper's reported Table 1 numbers (read from paper_table1_tasks.json), not measured here"
    return t


def aggregate_table(results: Mapping[str, Any]) -> Any:
    """Success and goal-condition rates by both goal checks, per setup, with each component's contribution."""
    from rich.table import Table

    summary = results["summary"]
    t = Table(title="Ablation — success and goal-condition rate per setup (ALFRED check | state check)",
              title_justify="left")
    for c in ("Setup", "Tasks", "Succ.", "Success", "Δ succ.", "Goal-cond.", "State succ.", "State g-c.",
              "Fail. (resolved)", "Replans", "Gate rej.", "LLM calls", "Tokens in/out", "Median wall s"):
        t.add_column(c, justify="left" if c == "Setup" else "right", no_wrap=c == "Setup")
    for a in summary["ablation"]:
        s = summary["setups"][a["setup"]]
        d = a["delta_success_rate"]
        t.add_row(SETUP_LABELS[a["setup"]], str(s["tasks"]), str(s["succeeded"]), _pct(s["success_rate"]),
                  "" if d is None else f"{100 * d:+.1f} pp", _pct(s["goal_condition_rate"]),
                  _pct(s["state_check"]["success_rate"]), _pct(s["state_check"]["goal_condition_rate"]),
                  f"{s['failures']} ({s['resolved_failures']})", str(s["replanner_iterations"]), str(s["gate_rejections"]),
                  str(s["llm_calls"]), f"{s['input_tokens']}/{s['output_tokens']}", f"{s['wall_time_median']:.2f}")
    paper = summary.get("paper")
    if paper:
        t.add_row("paper (reported)", str(paper["tasks"]), str(paper["succeeded"]), _pct(paper["success_rate"]),
                  "", "", "", "", str(paper["failures"]), str(paper["replanner_iterations"]), "", "", "", "",
                  style="magenta")
    return t


def noise_table(results: Mapping[str, Any]) -> Any | None:
    """Success against P for each setup; every cell is emulated proposer error, never an LLM result."""
    from rich.table import Table

    study = results["summary"].get("noise_study")
    if not study:
        return None
    setups = [a["setup"] for a in results["summary"]["ablation"]]
    t = Table(title=f"Noise study — task success vs P ({NOISE_LABEL}: seeded NoisyProposer, not an LLM result)",
              title_justify="left")
    t.add_column("P")
    for s in setups:
        t.add_column(SETUP_LABELS[s] + "\nsuccess (goal-cond.)", justify="right")
    for p in study["levels"]:
        row = study["by_level"][f"{p:g}"]
        t.add_row(f"{p:g}", *[f"{_pct(row[s]['success_rate'])} ({_pct(row[s]['goal_condition_rate'])})" for s in setups])
    return t


def reasons_table(results: Mapping[str, Any]) -> Any | None:
    """Failure reasons grouped, counted per setup (no-noise episodes)."""
    from rich.table import Table

    setups = results["summary"]["setups"]
    reasons = sorted({k for s in setups.values() for k in s["failure_reasons"]},
                     key=lambda k: -sum(s["failure_reasons"].get(k, 0) for s in setups.values()))
    if not reasons:
        return None
    t = Table(title="Failure reasons (grouped)", title_justify="left")
    t.add_column("Reason")
    for s in setups:
        t.add_column(s, justify="right")
    for k in reasons:
        t.add_row(k, *[str(setups[s]["failure_reasons"].get(k, 0)) for s in setups])
    return t


def print_report(results: Mapping[str, Any], console: Any, per_task: bool = True) -> None:
    """Everything ``sdt eval`` prints to stdout."""
    if per_task:
        console.print(per_task_table(results))
    console.print(aggregate_table(results))
    for t in (noise_table(results), reasons_table(results)):
        if t is not None:
            console.print(t)
    s = results["summary"]
    console.print(f"[bold]{SETUP_LABELS[s['primary_setup']]}[/]: success {s['succeeded']}/{s['tasks']} = "
                  f"{_pct(s['success_rate'])} (ALFRED check), {s['state_check']['succeeded']}/{s['tasks']} = "
                  f"{_pct(s['state_check']['success_rate'])} (state check); goal-condition rate "
                  f"{_pct(s['goal_condition_rate'])} / {_pct(s['state_check']['goal_condition_rate'])}")
