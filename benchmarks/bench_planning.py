"""The planning step (compile + search) per task, for each engine, beside the old template planner.

For ALFRED valid_seen trajectories (the first annotation, ``--per-type`` of each task type, oracle
goal, ALFRED's policies), in the same run and on the same initial states:

* ``gbfs`` — compile the SDT's action model and search it in process (the default engine);
* ``fast-downward`` — the same task through Unified Planning and Fast Downward;
* ``template`` — the baseline: the old one-shape planner (``benchmarks/baseline_template.py``),
  context building + plan construction, i.e. what the planning step cost before the search.

Then whole episodes on the paper's 14 tasks with the paper's faults, new planner against the old
template proposer, in the same run.

    python benchmarks/bench_planning.py [--per-type 10] [--no-fd] [--episodes] [--json OUT]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import finish  # noqa: E402


def _stats(xs: list[float]) -> dict[str, float]:
    xs = sorted(xs)
    return {"n": len(xs), "median_ms": 1e3 * statistics.median(xs) if xs else 0.0,
            "p95_ms": 1e3 * xs[int(0.95 * (len(xs) - 1))] if xs else 0.0}


def run(per_type: int = 10, fd: bool = True, episodes: bool = True) -> dict[str, Any]:
    from baseline_template import plan_for

    from planner.context import build_context
    from planner.goal.oracle import goal_from_pddl
    from planner.knowledge import Knowledge
    from planner.model.compile import _GROUND_CACHE, compile_task
    from planner.model.engines import get_engine
    from planner.model.search import SearchFailed
    from planner.solver import default_sdt
    from sdt_kg.conditions import policies_of
    from sim.alfred.initial_state import build_initial_state
    from sim.alfred.tasks import load_compact_valid_seen

    sdt = default_sdt()
    knowledge = Knowledge.of(sdt)
    sdt.policies = policies_of(sdt.actions, "alfred")
    by_type: dict[str, list[Any]] = {}
    for t in load_compact_valid_seen():
        by_type.setdefault(t.task_type, []).append(t)
    times: dict[str, list[float]] = {"gbfs": [], "fast-downward": [], "template": [], "compile": []}
    solved = {"gbfs": 0, "fast-downward": 0, "template": 0}
    tasks = 0
    for tt, ts in sorted(by_type.items()):
        for task in ts[:per_type]:
            sdt.load_scene(build_initial_state(task).metadata, graph="bench")
            try:
                goal = goal_from_pddl(task.pddl_params, task.task_type, knowledge)
            except ValueError:
                continue
            tasks += 1
            produced = [s for s in goal.states if not knowledge.transforms(s)]
            for engine in ("gbfs", "fast-downward") if fd else ("gbfs",):
                _GROUND_CACHE.clear()  # every engine pays its own compile
                t0 = time.perf_counter()
                try:
                    plan_task = compile_task(sdt, goal, policies=sdt.policies, produced=produced)
                    t1 = time.perf_counter()
                    get_engine(engine)(plan_task)
                    solved[engine] += 1
                except (SearchFailed, ValueError):
                    t1 = time.perf_counter()
                times[engine].append(time.perf_counter() - t0)
                if engine == "gbfs":
                    times["compile"].append(t1 - t0)
            t0 = time.perf_counter()
            ctx = build_context(sdt, task.annotation(0).task_desc, oracle_goal=goal)
            triplets, _ = plan_for(ctx, goal, goal.states)
            times["template"].append(time.perf_counter() - t0)
            solved["template"] += int(bool(triplets))
    out: dict[str, Any] = {"tasks": tasks, "per_type": per_type, "solved": solved,
                           "planning_step": {k: _stats(v) for k, v in times.items() if v}}
    if episodes:
        out["episodes"] = _episodes(sdt)
    return out


def _episodes(sdt: Any) -> dict[str, Any]:
    from baseline_template import TemplateProposer

    from planner.solver import solve
    from sim.alfred import iter_paper_tasks

    res: dict[str, Any] = {}
    items = list(iter_paper_tasks())
    for name, make in (("search", lambda: "symbolic"), ("template", TemplateProposer)):
        walls, ok = [], 0
        for it in items:
            ep = solve(it, proposer=make(), faults="paper", setup="replanner", goal="oracle", sdt=sdt)
            walls.append(ep.wall_time)
            ok += int(ep.success)
        res[name] = {"succeeded": ok, "episodes": len(items), **_stats(walls)}
    return res


def report(r: dict[str, Any]) -> str:
    out = [f"Planning step per task (compile + search), {r['tasks']} valid_seen trajectories "
           f"({r['per_type']} per type), oracle goals, ALFRED policies; solved: "
           + ", ".join(f"{k} {v}/{r['tasks']}" for k, v in r["solved"].items())]
    for k, s in r["planning_step"].items():
        label = {"gbfs": "gbfs (compile + in-process search)", "fast-downward": "fast-downward (compile + UP + FD)",
                 "template": "baseline: old template planner", "compile": "  of which compile (gbfs)"}[k]
        out.append(f"  {label:40s} median {s['median_ms']:8.1f} ms   p95 {s['p95_ms']:8.1f} ms")
    if "episodes" in r:
        out.append("Episodes, paper's 14 tasks with the paper's faults, oracle goal, setup replanner:")
        for k, s in r["episodes"].items():
            out.append(f"  {k:40s} median {s['median_ms']:8.1f} ms   p95 {s['p95_ms']:8.1f} ms   "
                       f"success {s['succeeded']}/{s['episodes']}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-type", type=int, default=10)
    ap.add_argument("--no-fd", action="store_true", help="skip Fast Downward (it starts two processes per task)")
    ap.add_argument("--no-episodes", action="store_true")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    return finish(run(a.per_type, not a.no_fd, not a.no_episodes), report, a.json)


if __name__ == "__main__":
    sys.exit(main())
