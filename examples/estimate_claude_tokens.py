"""Estimate what ``--proposer claude`` costs in tokens, from the prompts the claude proposer builds.

    python examples/estimate_claude_tokens.py            # the paper's 14 Table-1 tasks, --faults paper
    python examples/estimate_claude_tokens.py --limit 3

No API call is made and no key is needed. Each task runs once with the offline symbolic
proposer, wrapped so that every call the planner makes (propose, repair, replan, rank) is
recorded with its planning context; the claude proposer then renders the exact system prompt,
user message and tool schema it would send for that call. Sizes are counted in characters
and converted at 4 characters per token, a rule of thumb: the figures are an **estimate**,
not a measured LLM run (Claude's answers would change the trajectory and the number of
calls). A proposer that does not plan from the current state is asked once more at each gate
rejection, execution failure and replan; those calls are counted at the size of the task's
recorded calls. Output tokens are estimated from the size of the symbolic proposer's answer
written as the tool's JSON input.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import Any, Sequence

CHARS_PER_TOKEN = 4.0  # rule of thumb for English prose and JSON; the real tokenizer differs


def _tokens(chars: int) -> int:
    return round(chars / CHARS_PER_TOKEN)


def _recording_proposer() -> Any:
    from planner.proposers.symbolic import SymbolicProposer

    class Recording(SymbolicProposer):
        """The symbolic proposer, recording each call's inputs and its answer."""

        def __init__(self) -> None:
            super().__init__()
            self.calls: list[tuple[str, Any, Any, Any]] = []

        def propose(self, context):  # type: ignore[no-untyped-def]
            out = super().propose(context)
            self.calls.append(("propose", context, None, {"goal": out.goal.to_dict() if out.goal else None,
                                                          "triplets": [t.to_list() for t in out.triplets]}))
            return out

        def repair(self, context, rejected, explanation, done):  # type: ignore[no-untyped-def]
            out = super().repair(context, rejected, explanation, done)
            self.calls.append(("repair", context, (rejected, explanation, list(done)),
                               {"triplets": [t.to_list() for t in out]}))
            return out

        def replan(self, context, goal, unmet, done):  # type: ignore[no-untyped-def]
            out = super().replan(context, goal, unmet, done)
            self.calls.append(("replan", context, (goal, list(unmet), list(done)), {"triplets": [t.to_list() for t in out]}))
            return out

        def rank(self, failure, candidates):  # type: ignore[no-untyped-def]
            out = super().rank(failure, candidates)
            self.calls.append(("rank", failure, list(candidates), {"ranking": list(out), "reason": ""}))
            return out

    return Recording()


def call_sizes(kind: str, ctx: Any, extra: Any, answer: Any) -> tuple[int, int, int]:
    """(cacheable system chars, other input chars, output chars) of the request claude would send."""
    from planner import prompts
    from planner.proposers.claude import ClaudeProposer
    from planner.types import PlanningContext

    claude = ClaudeProposer(client=object())  # never called: only its prompt building is used
    if kind == "rank":
        system = claude.system_blocks(PlanningContext(instruction=ctx.instruction))
        message, tool = prompts.rank_message(ctx, extra), prompts.RANK_TOOL
    else:
        system = claude.system_blocks(ctx)
        tool = prompts.PLAN_TOOL
        message = (prompts.propose_message(ctx) if kind == "propose" else
                   prompts.repair_message(ctx, *extra) if kind == "repair" else prompts.replan_message(ctx, *extra))
    stable = len(system[0]["text"]) + len(json.dumps(tool))  # the tool schema and the stable part form the cached prefix
    rest = sum(len(b["text"]) for b in system[1:]) + len(message if isinstance(message, str) else json.dumps(message))
    return stable, rest, len(json.dumps(answer))


def estimate(limit: int | None = None, faults: str = "paper") -> dict[str, Any]:
    from planner.solver import solve
    from sim.alfred.tasks import iter_paper_tasks

    per_task = []
    for task in list(iter_paper_tasks())[:limit]:
        prop = _recording_proposer()
        ep = solve(task, proposer=prop, faults=faults, goal="nl")
        sizes = [call_sizes(*c) for c in prop.calls]
        # A proposer that does not plan from the state is also asked at each gate rejection (repair), each
        # execution failure (rank) and each replan: count those calls at the size of this task's calls.
        asked = 1 + ep.rejections + ep.no_failures + ep.replanner_iterations
        extra = max(0, asked - len(sizes))
        per_call_in = statistics.mean(_tokens(s + r) for s, r, _ in sizes) if sizes else 0
        per_call_out = statistics.mean(_tokens(o) for _, _, o in sizes) if sizes else 0
        per_task.append({
            "task": task.paper_task_id, "calls_recorded": len(sizes), "calls": len(sizes) + extra,
            "kinds": {k: sum(1 for c in prop.calls if c[0] == k) for k in ("propose", "repair", "replan", "rank")},
            "gate_rejections": ep.rejections, "failures": ep.no_failures, "replans": ep.replanner_iterations,
            "input_tokens": sum(_tokens(s + r) for s, r, _ in sizes) + round(extra * per_call_in),
            "cacheable_input_tokens": sum(_tokens(s) for s, _, _ in sizes) * (len(sizes) + extra) // max(1, len(sizes)),
            "output_tokens": sum(_tokens(o) for _, _, o in sizes) + round(extra * per_call_out),
        })
    calls = sum(t["calls"] for t in per_task)
    total_in = sum(t["input_tokens"] for t in per_task)
    return {
        "label": "estimate from prompt sizes (4 characters per token), not a measured LLM run",
        "tasks": len(per_task), "calls": calls,
        "input_tokens": total_in, "output_tokens": sum(t["output_tokens"] for t in per_task),
        "cacheable_input_tokens": sum(t["cacheable_input_tokens"] for t in per_task),
        "input_tokens_per_call": round(total_in / calls) if calls else 0,
        "per_task": per_task,
    }


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python examples/estimate_claude_tokens.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--limit", type=int, default=None, help="only the first N of the paper's tasks")
    ap.add_argument("--faults", default="paper")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    r = estimate(args.limit, args.faults)
    if args.json:
        print(json.dumps(r, indent=1))
        return 0
    print(f"{r['label']}:")
    print(f"  {r['tasks']} tasks (faults {args.faults}, goal nl, full setup): {r['calls']} calls, "
          f"~{r['input_tokens']:,} input tokens (~{r['cacheable_input_tokens']:,} of them a cacheable prefix), "
          f"~{r['output_tokens']:,} output tokens; ~{r['input_tokens_per_call']:,} input tokens per call")
    for t in r["per_task"]:
        print(f"  task {t['task']:>2}: {t['calls']} calls (1 propose + {t['gate_rejections']} gate rejections + "
              f"{t['failures']} failures + {t['replans']} replans), ~{t['input_tokens']:,} in / ~{t['output_tokens']:,} out")
    return 0


if __name__ == "__main__":
    sys.exit(main())
