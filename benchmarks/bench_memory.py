"""Peak memory: process RSS (psutil) and Python-heap peak (tracemalloc) of loading the SDT and running episodes.

The baseline in the same run is the interpreter with the project imported but no SDT loaded.
Stages: after imports; after ``SDT.load`` (TBox, closure); after N episodes of the paper's tasks
with their fault preset (offline proposer, setup replanner). tracemalloc's peak is measured over
the episodes alone (the heap one episode needs on top of the loaded SDT); the store's native
(Rust) memory shows in RSS only.

    python benchmarks/bench_memory.py [--episodes 14] [--json OUT]
"""
from __future__ import annotations

import argparse
import sys
import tracemalloc
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import finish  # noqa: E402


def _rss_mib() -> float:
    import psutil

    return psutil.Process().memory_info().rss / 2**20


def _peak_rss_mib() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux reports KiB


def run(episodes: int = 14) -> dict[str, Any]:
    import planner.solver  # noqa: F401  (the imports an evaluation needs, without the SDT)
    import sim.alfred  # noqa: F401

    base = _rss_mib()
    from planner.solver import default_sdt, solve
    from sim.alfred import iter_paper_tasks

    default_sdt()
    after_load = _rss_mib()
    items = list(iter_paper_tasks())
    tracemalloc.start()
    for i in range(episodes):
        solve(items[i % len(items)], faults="paper", setup="replanner")
    _, heap_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {"baseline_rss_mib": base, "after_sdt_load_rss_mib": after_load, "after_episodes_rss_mib": _rss_mib(),
            "peak_rss_mib": _peak_rss_mib(), "episodes": episodes, "episode_heap_peak_mib": heap_peak / 2**20}


def report(r: dict[str, Any]) -> str:
    return "\n".join([
        "Peak memory (one process)",
        f"  {'baseline: interpreter + project imports':44s} RSS {r['baseline_rss_mib']:7.1f} MiB",
        f"  {'after SDT.load (TBox + closure)':44s} RSS {r['after_sdt_load_rss_mib']:7.1f} MiB",
        f"  {'after ' + str(r['episodes']) + ' episodes':44s} RSS {r['after_episodes_rss_mib']:7.1f} MiB",
        f"  {'peak RSS of the process (ru_maxrss)':44s}     {r['peak_rss_mib']:7.1f} MiB",
        f"  {'tracemalloc peak during the episodes':44s}     {r['episode_heap_peak_mib']:7.1f} MiB (Python heap)",
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=14)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    r = run(a.episodes)
    return finish(r, report, a.json)


if __name__ == "__main__":
    sys.exit(main())
