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
TABLE_WIDTH = 100  # the default tables fit a 100-column terminal; --wide prints every column
WIDE_WIDTH = 220
SHORT_SETUP = {"planner": "triplets only", "resolver": "+ resolver", "replanner": "+ resolver + replanner"}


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
    p.add_argument("--no-steps", dest="steps", action="store_false",
                   help="with --goal nl, read only the instruction, not ALFRED's step-by-step descriptions (high_descs)")
    p.add_argument("--reader", default="offline",
                   help="with --goal nl, the goal reader: offline (default; ALFRED's train annotations as the prior on what "
                        "a text means) | offline-open (a user's own words, no ALFRED task prior) | claude | a registered name")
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
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr (there is none when stderr "
                                                                 "is not a terminal)")
    p.add_argument("--no-per-task", action="store_true", help="print only the aggregate tables")
    p.add_argument("--wide", action="store_true",
                   help=f"every column (gate rejections, LLM calls, tokens, wall time, ...); the default tables fit "
                        f"{TABLE_WIDTH} columns")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> EvalConfig:
    """Validate the parsed options into an EvalConfig (EvalError with a clear message otherwise).

    ``--proposer noisy:P[:NAME]`` (the spec ``sdt plan`` and ``/plan`` take) means NAME with P added to ``--noise``.
    """
    from planner.proposers import parse_proposer_spec

    proposer, noise = args.proposer, args.noise
    try:
        spec = parse_proposer_spec(args.proposer)
    except ValueError as exc:
        raise EvalError(str(exc)) from None
    if str(args.proposer).startswith("noisy"):
        proposer = spec.name
        noise = ",".join(x for x in (noise, f"{spec.noise:g}") if x)
    return make_config(suite=args.suite, types=args.types, goal=args.goal, faults=args.faults, seed=args.seed,
                       proposer=proposer, setups=args.setups, noise=noise, workers=args.workers,
                       limit=args.limit, max_resolver_iterations=args.max_resolver_iterations,
                       max_replans=args.max_replans, steps=args.steps, reader=args.reader)


def check_output_path(path: str | None, option: str) -> None:
    """EvalError now, before any episode runs, if ``path`` cannot be written (a directory, a read-only place)."""
    import os
    from pathlib import Path

    if not path:
        return
    p = Path(path)
    if p.is_dir():
        raise EvalError(f"{option} {path} is a directory: give a file name, e.g. {p / ('results.json' if option == '--json' else 'figure.png')}")
    parent = next((d for d in [p.parent, *p.parent.parents] if d.exists()), Path("."))
    if not parent.is_dir():
        raise EvalError(f"{option} {path}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise EvalError(f"{option} {path}: permission denied (cannot write in {parent})")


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
        from planner.proposers import check_proposer_env

        check_proposer_env(args.proposer)  # a missing API key fails first, before anything loads
        config = config_from_args(args)
        check_output_path(args.json_out, "--json")
        check_output_path(args.plot, "--plot")
        _check_proposer(config.proposer)
    except (EvalError, ValueError, ProposerError) as exc:  # FaultError is a ValueError too
        return _fail(str(exc))
    out = report_console(wide=getattr(args, "wide", False))
    from rich.console import Console

    err = Console(stderr=True)
    try:
        results = _run_with_progress(config, solve_fn, err, enabled=not args.no_progress)
    except EvalError as exc:
        return _fail(str(exc))
    print_report(results, out, per_task=not args.no_per_task, wide=getattr(args, "wide", False))
    if args.json_out:
        p = write_json(results, args.json_out)
        out.print(f"results written to {p}")
    if args.plot:
        p = plot_results(results, args.plot)
        out.print(f"figure written to {p}")
    return 0


def report_console(wide: bool = False, file: Any = None) -> Any:
    """The stdout console: the terminal's width (at most 100 unless --wide), 100 or 220 columns in a pipe."""
    import shutil

    from rich.console import Console

    tty = (file or sys.stdout).isatty() if hasattr(file or sys.stdout, "isatty") else False
    term = shutil.get_terminal_size((TABLE_WIDTH, 24)).columns if tty else None
    width = max(term or 0, WIDE_WIDTH) if wide else min(term or TABLE_WIDTH, TABLE_WIDTH)
    return Console(width=width, highlight=False, file=file)


def _run_with_progress(config: EvalConfig, solve_fn: Any, console: Any, enabled: bool) -> dict[str, Any]:
    """Run the evaluation under a rich progress bar on a terminal; the bar is cleared at the end, and
    nothing is drawn when stderr is a pipe or a log file."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    if not enabled or not console.is_terminal:
        return evaluate(config, solve_fn)
    with Progress(TextColumn("[bold]sdt eval[/] {task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("ok {task.fields[ok]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                  console=console, transient=True) as bar:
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


def _ours_paper(ours: Any, paper: Any) -> str:
    return f"{_cell(ours)} / {_cell(paper)}"


def per_task_table(results: Mapping[str, Any], wide: bool = False) -> Any:
    """Table 1: one row per instruction (primary setup, no noise), the paper's columns beside ours.

    The default fits 100 columns: each of the paper's columns as ``ours / paper``; ``wide`` adds
    the state check, goal-condition rate, gate rejections, LLM calls, tokens and wall time.
    """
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
              title_justify="left", show_lines=False, pad_edge=False)
    # Narrow without the paper's columns: the failure reason takes the room of the gate and ablation columns.
    compact = not wide and not has_paper
    t.add_column("#", justify="right", no_wrap=True, min_width=2)
    t.add_column("Instruction", max_width=60 if wide else 30 if compact else 38, overflow="ellipsis", no_wrap=True)
    for name in ("No.\nFail.", "Iter./\nFail.", "Repl.\nIter.", "Succ."):  # the paper's Table 1 columns
        t.add_column(name, justify="center", header_style="bold cyan", no_wrap=True)
    if wide:
        for name in ("State\ncheck", "Goal\ncond.", "Gate\nrej.", "LLM\ncalls", "Tokens\nin/out", "Wall\ns"):
            t.add_column(name, justify="right", no_wrap=True)
    elif not compact:
        t.add_column("Gate\nrej.", justify="right", no_wrap=True)
    if len(setups) > 1 and not compact:
        t.add_column("Abl.\n" + "/".join(s[:2] for s in setups), justify="center", no_wrap=True)
    if has_paper and wide:  # the paper's own numbers, a separate column group
        for name in ("paper\nNo.F.", "paper\nIt./F.", "paper\nRepl.", "paper\nSucc."):
            t.add_column(name, justify="center", header_style="bold magenta", no_wrap=True)
    elif not has_paper:
        t.add_column("Failure reason", max_width=60 if wide else 28, overflow="fold")
    for i, r in enumerate(rows, 1):
        m = r["metrics"]
        pp = r.get("paper") or {}
        ours = [str(m["no_failures"]), _ipf(m["iterations_per_failure"]), str(m["replanner_iterations"]),
                _MARK[m["success"]]]
        if has_paper and not wide:
            cells = [str(r["paper_task_id"] or i), r["instruction"]]
            cells += [_ours_paper(o, pp.get(k)) for o, k in zip(
                ours, ("no_failure", "iteration_per_failure", "replanner_iteration", "success"))]
        else:
            cells = [str(r["paper_task_id"] or i), r["instruction"], *ours]
        if wide:
            cells += [_MARK[m["state_success"]], f"{m['goal_condition_rate']:.2f}", str(m["gate_rejections"]),
                      str(m["llm_calls"]), f"{m['input_tokens']}/{m['output_tokens']}", f"{m['wall_time']:.2f}"]
        elif not compact:
            cells.append(str(m["gate_rejections"]))
        if len(setups) > 1 and not compact:
            cells.append(" ".join(_MARK[by_setup[(r["key"], s)]["metrics"]["success"]] if (r["key"], s) in by_setup else "–"
                                  for s in setups))
        if has_paper and wide:
            cells += [_cell(pp.get("no_failure")), _cell(pp.get("iteration_per_failure")),
                      _cell(pp.get("replanner_iteration")), _cell(pp.get("success"))]
        elif not has_paper:
            cells.append(r.get("failure_reason") or "")
        t.add_row(*cells)
    if has_paper:
        t.caption = ("paper: the paper's reported Table 1 numbers (paper_table1_tasks.json), not measured here"
                     if wide else "Table 1 columns: ours / the paper's reported number (not measured here); "
                                  "--wide: every column")
    elif not wide:
        t.caption = "--wide: every column (gate rejections, ablation, LLM calls, tokens, wall time)"
    t.caption_justify = "left"
    return t


def aggregate_table(results: Mapping[str, Any], wide: bool = False) -> Any:
    """Success and goal-condition rates by both goal checks, per setup, with each component's contribution.

    The default fits 100 columns; ``wide`` adds the state check's goal-condition rate, LLM calls, tokens, wall time.
    """
    from rich.table import Table

    summary = results["summary"]
    t = Table(title="Ablation — success and goal-condition rate per setup (ALFRED check | state check)",
              title_justify="left", pad_edge=False)
    cols = ["Setup", "Success", "Δ succ.", "Goal-\ncond.", "State\nsucc."]
    cols += ["State\ng-c.", "Fail.\n(resolved)", "Replans", "Gate\nrej.", "LLM\ncalls", "Tokens\nin/out",
             "Median\nwall s"] if wide else ["Fail.\n(res.)", "Re-\nplans", "Gate\nrej."]
    for c in cols:
        t.add_column(c, justify="left" if c == "Setup" else "right", no_wrap=True)
    label = SETUP_LABELS if wide else SHORT_SETUP
    for a in summary["ablation"]:
        s = summary["setups"][a["setup"]]
        d = a["delta_success_rate"]
        row = [label[a["setup"]], f"{s['succeeded']}/{s['tasks']} = {_pct(s['success_rate'])}",
               "" if d is None else f"{100 * d:+.1f} pp", _pct(s["goal_condition_rate"]),
               _pct(s["state_check"]["success_rate"])]
        if wide:
            row += [_pct(s["state_check"]["goal_condition_rate"]), f"{s['failures']} ({s['resolved_failures']})",
                    str(s["replanner_iterations"]), str(s["gate_rejections"]), str(s["llm_calls"]),
                    f"{s['input_tokens']}/{s['output_tokens']}", f"{s['wall_time_median']:.2f}"]
        else:
            row += [f"{s['failures']} ({s['resolved_failures']})", str(s["replanner_iterations"]),
                    str(s["gate_rejections"])]
        t.add_row(*row)
    paper = summary.get("paper")
    if paper:
        row = ["paper (reported)", f"{paper['succeeded']}/{paper['tasks']} = {_pct(paper['success_rate'])}", "", "", ""]
        row += ["", str(paper["failures"]), str(paper["replanner_iterations"]), "", "", "", ""] if wide else \
            [str(paper["failures"]), str(paper["replanner_iterations"]), ""]
        t.add_row(*row, style="magenta")
    return t


def noise_table(results: Mapping[str, Any]) -> Any | None:
    """Success against P for each setup; every cell is emulated proposer error, never an LLM result."""
    from rich.table import Table

    study = results["summary"].get("noise_study")
    if not study:
        return None
    setups = [a["setup"] for a in results["summary"]["ablation"]]
    t = Table(title=f"Noise study — task success vs P ({NOISE_LABEL}: seeded NoisyProposer, not an LLM result)",
              title_justify="left", pad_edge=False)
    t.add_column("P")
    for s in setups:
        t.add_column(SHORT_SETUP[s] + "\nsuccess (goal-cond.)", justify="right", no_wrap=True)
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
    t = Table(title="Failure reasons (grouped)", title_justify="left", pad_edge=False)
    t.add_column("Reason", overflow="fold")
    for s in setups:
        t.add_column(s, justify="right")
    for k in reasons:
        t.add_row(k, *[str(setups[s]["failure_reasons"].get(k, 0)) for s in setups])
    return t


def type_table(results: Mapping[str, Any]) -> Any:
    """Success per ALFRED task type for the primary setup (None with a single type)."""
    from rich.table import Table

    by = results["summary"].get("by_type") or {}
    if len(by) < 2:
        return None
    t = Table(title=f"Per task type — setup {results['summary']['primary_setup']}", title_justify="left", pad_edge=False)
    for c in ("Task type", "Success (ALFRED)", "State check", "GC rate"):
        t.add_column(c, justify="left" if c == "Task type" else "right")
    for k, a in by.items():
        t.add_row(k, f"{a['succeeded']}/{a['tasks']} = {_pct(a['success_rate'])}",
                  f"{a['state_check']['succeeded']}/{a['tasks']}", _pct(a["goal_condition_rate"]))
    return t


def print_report(results: Mapping[str, Any], console: Any, per_task: bool = True, wide: bool = False) -> None:
    """Everything ``sdt eval`` prints to stdout (fits 100 columns unless ``wide``)."""
    if per_task:
        console.print(per_task_table(results, wide=wide))
    console.print(aggregate_table(results, wide=wide))
    for t in (type_table(results), noise_table(results), reasons_table(results)):
        if t is not None:
            console.print(t)
    s = results["summary"]
    console.print(f"[bold]{SETUP_LABELS[s['primary_setup']]}[/]: success {s['succeeded']}/{s['tasks']} = "
                  f"{_pct(s['success_rate'])} (ALFRED check), {s['state_check']['succeeded']}/{s['tasks']} = "
                  f"{_pct(s['state_check']['success_rate'])} (state check); goal-condition rate "
                  f"{_pct(s['goal_condition_rate'])} / {_pct(s['state_check']['goal_condition_rate'])}")
