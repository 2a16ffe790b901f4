"""Episode wall time with the offline (symbolic) proposer: median, and where it goes per stage.

Each of the paper's 14 Table 1 tasks (with the paper's fault preset) runs through
``planner.solve`` in the full setup (failure resolver and replanner). The baseline in the same
run is the ALFRED expert's own trajectory replayed in the same emulator (``sim.replay``): the
time the world alone takes for the task, with no planning, grounding or reasoning.

    python benchmarks/bench_episode.py [--faults paper] [--repeat 1] [--json OUT]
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


def run(faults: str = "paper", repeat: int = 1, limit: int | None = None) -> dict[str, Any]:
    from planner.solver import default_sdt, solve
    from sim.alfred import iter_paper_tasks
    from sim.replay import replay_task

    t0 = time.perf_counter()
    default_sdt()
    sdt_load = time.perf_counter() - t0
    items = list(iter_paper_tasks())[:limit]
    walls: list[float] = []
    stages: dict[str, list[float]] = {}
    steps: list[int] = []
    ok = 0
    for _ in range(repeat):
        for it in items:
            ep = solve(it, proposer="symbolic", faults=faults, setup="replanner")
            walls.append(ep.wall_time)
            steps.append(ep.sim_steps)
            ok += int(ep.success)
            for k, v in ep.timings.items():
                stages.setdefault(k, []).append(v)
            # outside the runner's stages: initial state, reset, SDT scene load, faults, goal checks
            stages.setdefault("setup+checks", []).append(max(0.0, ep.wall_time - sum(ep.timings.values())))
    replay = []
    for it in items:
        t1 = time.perf_counter()
        replay_task(it.task)
        replay.append(time.perf_counter() - t1)
    med = statistics.median(walls)
    stage_med = {k: statistics.median(v + [0.0] * (len(walls) - len(v))) for k, v in stages.items()}
    stage_mean = {k: sum(v) / len(walls) for k, v in stages.items()}
    total_mean = sum(walls) / len(walls)
    return {
        "episodes": len(walls), "succeeded": ok, "faults": faults, "sdt_load_s": sdt_load,
        "episode_median_s": med, "episode_p95_s": sorted(walls)[int(0.95 * (len(walls) - 1))],
        "median_sim_steps": statistics.median(steps),
        "stage_median_s": dict(sorted(stage_med.items(), key=lambda kv: -kv[1])),
        "stage_share_of_mean": {k: v / total_mean for k, v in sorted(stage_mean.items(), key=lambda kv: -kv[1])},
        "expert_replay_median_s": statistics.median(replay),
    }


def report(r: dict[str, Any]) -> str:
    out = [f"Episode wall time, offline symbolic proposer, setup replanner, faults {r['faults']} "
           f"({r['episodes']} episodes, {r['succeeded']} succeeded; SDT load once: {r['sdt_load_s']:.1f} s)",
           f"  {'planner episode':40s} median {r['episode_median_s'] * 1e3:8.1f} ms   p95 {r['episode_p95_s'] * 1e3:8.1f} ms"
           f"   (median {r['median_sim_steps']:g} simulator steps)",
           f"  {'baseline: expert replay, same tasks':40s} median {r['expert_replay_median_s'] * 1e3:8.1f} ms",
           "  per stage (median ms per episode; share of mean episode time):"]
    for k, v in r["stage_median_s"].items():
        out.append(f"    {k:10s} {v * 1e3:8.1f} ms   {100 * r['stage_share_of_mean'][k]:5.1f}%")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faults", default="paper")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    r = run(a.faults, a.repeat, a.limit)
    return finish(r, report, a.json)


if __name__ == "__main__":
    sys.exit(main())
