"""``sdt replay``: replay ALFRED's expert plans in the emulator and print the fidelity figure.

    sdt replay --split valid_seen                 # the vendored 251 valid_seen trajectories
    sdt replay --alfred-dir ~/alfred/data/json_2.1.0 --split valid_unseen --json
    sdt replay --task pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17 --steps

Exit code 0 when the rate reaches ``--min-rate`` (default 0.95), 1 otherwise.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def register(subparsers: Any, context: Any = None) -> None:
    """Add ``replay`` to the ``sdt`` CLI (called by planner/cli.py)."""
    p = subparsers.add_parser(
        "replay",
        help="replay ALFRED expert plans in the emulator and check their goals",
        description=(
            "Rebuild each ALFRED trajectory's initial state on the ai2thor 5.0.0 scene, replay the expert's "
            "interactions (navigation by GoToObject) with ALFRED's ThorEnv semantics, and check the goal with "
            "ALFRED's env/tasks.py check and a state-based check."
        ),
    )
    p.add_argument("--split", default="valid_seen", help="split name (default valid_seen; others need --alfred-dir)")
    p.add_argument("--alfred-dir", default=None, help="ALFRED json_2.1.0 directory (or a split dir, or one traj_data.json)")
    p.add_argument("--task", action="append", default=None, help="only this task key or prefix (repeatable)")
    p.add_argument("--limit", type=int, default=None, help="only the first N trajectories")
    p.add_argument("--json", action="store_true", help="print one JSON object {summary, failures}")
    p.add_argument("--results", action="store_true", help="with --json: include every trajectory's result")
    p.add_argument("--steps", action="store_true", help="print each replayed interaction (single tasks)")
    p.add_argument("--min-rate", type=float, default=0.95, help="exit 1 below this goal rate (default 0.95)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar on stderr (there is none when stderr is not a terminal)")
    p.set_defaults(func=run_replay)


def run_replay(args: argparse.Namespace) -> int:
    from sim.alfred.tasks import find_task, load_tasks
    from sim.replay import format_report

    try:
        tasks = load_tasks(args.split, args.alfred_dir)
        if args.task:
            tasks = [find_task(k, tasks) for k in args.task]
    except (ValueError, KeyError, FileNotFoundError) as exc:
        print(f"sdt replay: {exc}", file=sys.stderr)
        return 2
    if args.limit is not None:
        tasks = tasks[: args.limit]
    report = _replay_with_progress(tasks, args.split, enabled=not getattr(args, "no_progress", False))
    if args.json:
        print(json.dumps(report.to_dict(with_results=args.results), indent=2))
    else:
        print(format_report(report))
        if args.steps:
            for r in report.results:
                print(f"\n{r.task}")
                for s in r.steps:
                    mark = "ok " if s.success else "ERR"
                    print(f"  {mark} {s.action:<16} {s.thor_id or s.alfred_id}  {s.error}")
    return 0 if report.summary["rate"] >= args.min_rate else 1


def _replay_with_progress(tasks: list[Any], split: str, enabled: bool) -> Any:
    """Replay under a rich progress bar on a terminal; the bar is cleared at the end, none in a pipe or log."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from sim.replay import replay_tasks

    console = Console(stderr=True)
    if not enabled or not console.is_terminal:
        return replay_tasks(tasks, split=split)
    with Progress(TextColumn("[bold]sdt replay[/] " + split), BarColumn(), MofNCompleteColumn(),
                  TextColumn("goal {task.fields[ok]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                  console=console, transient=True) as bar:
        task_id = bar.add_task(split, total=len(tasks), ok=0)
        ok = {"n": 0}

        def tick(done: int, total: int, result: Any) -> None:
            ok["n"] += int(result.goal_reached)
            bar.update(task_id, completed=done, ok=ok["n"])

        return replay_tasks(tasks, split=split, progress=tick)
