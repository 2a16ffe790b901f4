"""Throughput in episodes per second over ALFRED valid_seen's 345 clean/heat/cool instructions, 1 vs 2 workers.

Runs ``planner.evaluation.evaluate`` (what ``sdt eval`` runs) with the offline proposer, setup
replanner, once with one worker (the baseline) and once with two; checks that both give the same
results (modulo timings). Episodes/second counts the episodes only (the one-off SDT load is reported
apart).

    python benchmarks/bench_throughput.py [--goal oracle] [--limit K] [--workers 1,2] [--json OUT]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import finish  # noqa: E402


def run(goal: str = "oracle", limit: int | None = None, workers: tuple[int, ...] = (1, 2)) -> dict[str, Any]:
    from planner import evaluation as ev
    from planner.solver import default_sdt

    t0 = time.perf_counter()
    default_sdt()  # loaded once here; forked workers share it
    load = time.perf_counter() - t0
    rows = []
    ref = None
    for w in workers:
        cfg = ev.make_config(suite="valid_seen-chc", goal=goal, setups="replanner", workers=w, limit=limit)
        t1 = time.perf_counter()
        res = ev.evaluate(cfg)
        dt = time.perf_counter() - t1
        n = len(res["tasks"])
        stripped = json.dumps(ev.without_timings(res), sort_keys=True)
        ref = ref or stripped
        rows.append({"workers": w, "episodes": n, "seconds": dt, "episodes_per_s": n / dt,
                     "success_rate": res["summary"]["success_rate"], "same_results_as_first": stripped == ref})
    base = rows[0]["episodes_per_s"]
    for r in rows:
        r["speedup"] = r["episodes_per_s"] / base
    return {"goal": goal, "sdt_load_s": load, "runs": rows}


def report(r: dict[str, Any]) -> str:
    out = [f"Throughput on valid_seen-chc (goal {r['goal']}, setup replanner, offline proposer; SDT load {r['sdt_load_s']:.1f} s apart)"]
    for x in r["runs"]:
        out.append(f"  {x['workers']} worker{'s' if x['workers'] > 1 else ' '}: {x['episodes']} episodes in {x['seconds']:7.1f} s = "
                   f"{x['episodes_per_s']:.2f} episodes/s ({x['speedup']:.2f}x the 1-worker baseline), success "
                   f"{100 * x['success_rate']:.1f}%, same results: {x['same_results_as_first']}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goal", default="oracle", choices=("nl", "oracle"))
    ap.add_argument("--limit", type=int, default=None, help="first K instructions only (default: all 345)")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    r = run(a.goal, a.limit, tuple(int(w) for w in a.workers.split(",")))
    return finish(r, report, a.json)


if __name__ == "__main__":
    sys.exit(main())
