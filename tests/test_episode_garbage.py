"""An episode leaves no reference cycles: refcounting frees it, so the collector after it finds nothing to free."""
from __future__ import annotations

import gc
from collections import Counter

from planner.solver import solve
from sim.alfred.tasks import iter_paper_tasks


def _cyclic_garbage_of(run) -> Counter:  # type: ignore[no-untyped-def]
    gc.collect()
    gc.set_debug(gc.DEBUG_SAVEALL)  # what a collection would free stays in gc.garbage, for the test to read
    try:
        run()
        gc.collect()
        return Counter(f"{type(o).__module__}.{type(o).__qualname__}" for o in gc.garbage)
    finally:
        gc.set_debug(0)
        gc.garbage.clear()


def test_an_episode_with_faults_and_a_resolver_leaves_no_cyclic_garbage() -> None:
    tasks = list(iter_paper_tasks())
    solve(tasks[0], goal="oracle", faults="paper")  # first use: imports, parsed queries, caches
    garbage = _cyclic_garbage_of(lambda: solve(tasks[2], goal="oracle", faults="paper"))  # recep_small: the resolver runs
    ours = {k: n for k, n in garbage.items() if k.split(".")[0] in ("planner", "sim", "sdt_kg")}
    assert not ours, f"an episode left reference cycles: {ours}"
