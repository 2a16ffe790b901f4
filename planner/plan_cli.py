"""``sdt plan``: solve one task and print a readable trace (exit code 0 iff the task succeeded).

    sdt plan "Put a chilled bottle of wine on the table" --scene FloorPlan17
    sdt plan --alfred pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17/trial_T20190908_024426_412044 --ann 0 --faults needs_crouch
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from planner.episode import SETUPS, Episode


def register(subparsers: Any, context: Any) -> None:
    p = subparsers.add_parser("plan", help="plan and execute one task with the SDT-grounded planner",
                              description="Plan and execute one task; print the trace. Exit 0 iff the goal check succeeds.")
    p.add_argument("instruction", nargs="?", help="natural-language task (with --scene)")
    p.add_argument("--scene", help="FloorPlan name for a natural-language task")
    p.add_argument("--alfred", metavar="TASK_KEY", help="ALFRED task key <task>/<trial> (or a unique prefix)")
    p.add_argument("--ann", type=int, default=0, help="annotation index (repeat_idx) of the ALFRED task")
    p.add_argument("--alfred-dir", help="an ALFRED json_2.1.0 split directory (default: the vendored valid_seen set)")
    p.add_argument("--proposer", default="symbolic",
                   help="symbolic (offline, default) | claude (needs ANTHROPIC_API_KEY) | scripted | noisy:P[:NAME] "
                        "(NAME, default symbolic, wrapped in a seeded NoisyProposer: emulated proposer error)")
    p.add_argument("--faults", default=None, help="comma list of faults, 'paper', 'all' or 'none'")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--goal", choices=("nl", "oracle"), default="nl", help="oracle: give the proposer ALFRED's pddl_params goal")
    p.add_argument("--setup", choices=SETUPS, default="replanner")
    p.add_argument("--reader", default=None,
                   help="with --goal nl, the goal reader: offline (ALFRED's train annotations as the prior on what a "
                        "text means; the default for --alfred) | offline-open (your own words, read as the SDT's labels "
                        "say; the default for an instruction) | claude")
    p.add_argument("--max-resolver-iterations", type=int, default=4)
    p.add_argument("--max-replans", type=int, default=3)
    p.add_argument("--json", action="store_true", help="print the Episode as JSON instead of the trace")
    p.set_defaults(func=run)


def _task(args: argparse.Namespace) -> Any:
    from sim.alfred.tasks import AlfredInstruction, find_task, iter_paper_tasks, load_tasks

    tasks = load_tasks("valid_seen", args.alfred_dir) if args.alfred_dir else None
    task = find_task(args.alfred, tasks)
    for inst in iter_paper_tasks():  # keep the paper's task id (for --faults paper)
        if inst.task.key == task.key and inst.repeat_idx == args.ann:
            return inst
    return AlfredInstruction(task, args.ann)


def _fail(msg: object) -> int:
    from planner.cli import one_line

    print(f"sdt plan: error: {one_line(msg) if isinstance(msg, BaseException) else msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from planner.proposers import check_proposer_env, get_proposer
    from planner.proposers.base import ProposerError

    if not args.alfred and not (args.instruction and args.scene):
        return _fail("give an instruction with --scene, or --alfred TASK_KEY [--ann N]")
    if args.ann < 0:
        return _fail(f"--ann must be 0 or more, got {args.ann}")
    try:
        check_proposer_env(args.proposer)  # a missing key fails now, before the SDK and the SDT load
        proposer = get_proposer(args.proposer, seed=args.seed)
    except (ProposerError, ValueError) as exc:
        return _fail(exc)
    from planner.solver import solve

    try:
        task = _task(args) if args.alfred else args.instruction
        ep = solve(task, proposer=proposer, faults=args.faults, seed=args.seed, goal=args.goal, setup=args.setup,
                   max_resolver_iterations=args.max_resolver_iterations, max_replans=args.max_replans,
                   scene=None if args.alfred else args.scene, reader=args.reader)
    except (ProposerError, ValueError, LookupError, FileNotFoundError) as exc:
        return _fail(exc)
    if args.json:
        print(ep.to_json(indent=1))
    else:
        print(format_trace(ep))
    return 0 if ep.success else 1


def format_trace(ep: Episode) -> str:
    """The episode as text: goal, proposed triplets, each step's verdict, failures, replans, checks."""
    lines = [f"task: {ep.instruction}  [{ep.scene}; proposer {ep.proposer}; setup {ep.setup}]"]
    if ep.faults:
        lines.append("faults: " + ", ".join(f"{f['name']}{'' if f.get('applied') else ' (not applicable)'}" for f in ep.faults))
    lines.append(f"goal: {json.dumps(ep.goal)}")
    lines.append("proposed triplets:")
    lines += [f"  {t}" for t in ep.proposed]
    lines.append("trace:")
    fail_i = 0
    for s in ep.steps:
        verdict = "C_a ✓" if s.validated else ("C_a ✗ " + s.explanation if s.validated is False else "")
        result = ("ok" if s.success else f"FAILED: {s.error[:120]}") if s.executed else ("not executed" + (f" ({s.error})" if s.error else ""))
        lines.append(f"  [{s.index:3d}] {s.phase:9s} {s.grounded or s.proposed}  {verdict}  → {result}")
    for f in ep.failures:
        fail_i += 1
        lines.append(f"failure {fail_i}: {f.grounded} — {f.kind}: {f.error[:100]}")
        for a in f.attempts:
            lines.append(f"    resolver tried {a.pair}: {a.outcome[:100]}")
        lines.append(f"    {'resolved' if f.resolved else 'unresolved'} after {f.iterations} iteration(s)")
    for r in ep.replans:
        lines.append(f"replan {r.iteration}: unmet {r.unmet}")
        lines += [f"    + {t}" for t in r.triplets]
    for name, c in ep.checks.items():
        lines.append(f"goal check ({name}): {'satisfied' if c['satisfied'] else 'NOT satisfied'} {c['conditions_met']}/{c['conditions_total']}"
                     + (" — " + "; ".join(c.get("details") or []) if c.get("details") else ""))
    lines.append(f"success: {ep.success}   failures: {ep.no_failures} {ep.iterations_per_failure}   replans: {ep.replanner_iterations}"
                 f"   gate rejections: {ep.rejections}   wall: {ep.wall_time:.2f}s")
    if ep.error:
        lines.append(f"error: {ep.error}")
    return "\n".join(lines)
