"""SDT sync time per emulator step (delta update) against a full ABox rebuild of the same metadata.

Each step of a fixed kitchen cycle (go to the fridge, open, close, go to an apple, pick it up, go to
the counter, put it back) is applied in the emulator; the new metadata is then synced into the SDT
(``sdt.sync``: only changed triples) and, as the baseline in the same run, rebuilt from scratch into
another graph (``sdt.load_scene``).

    python benchmarks/bench_sync.py [--scene FloorPlan1] [--cycles 20] [--json OUT]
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


def _ms(xs: list[float]) -> dict[str, float]:
    s = sorted(xs)
    return {"median_ms": statistics.median(s) * 1e3, "p95_ms": s[int(0.95 * (len(s) - 1))] * 1e3, "n": len(s)}


def run(scene: str = "FloorPlan1", cycles: int = 20) -> dict[str, Any]:
    from sdt_kg import SDT
    from sim.emulator import Emulator

    sdt = SDT.load()
    emu = Emulator()
    ev = emu.reset(scene)
    objs = ev.metadata["objects"]
    fridge = next(o["objectId"] for o in objs if o["objectType"] == "Fridge")
    apple = next(o["objectId"] for o in objs if o["objectType"] == "Apple")
    counter = emu.world.parent[apple]
    cycle = [dict(action="GoToObject", objectId=fridge), dict(action="OpenObject", objectId=fridge, forceAction=True),
             dict(action="CloseObject", objectId=fridge, forceAction=True), dict(action="GoToObject", objectId=apple),
             dict(action="PickupObject", objectId=apple, forceAction=True), dict(action="GoToObject", objectId=counter),
             dict(action="PutObject", objectId=counter, forceAction=True)]
    sdt.load_scene(ev.metadata, graph="bench")
    delta: list[float] = []
    full: list[float] = []
    changed: list[int] = []
    for _ in range(cycles):
        for a in cycle:
            ev = emu.step(a)
            md = ev.metadata
            t0 = time.perf_counter()
            st = sdt.sync(md, graph="bench")
            delta.append(time.perf_counter() - t0)
            changed.append(int(getattr(st, "added", 0)) + int(getattr(st, "removed", 0)))
            t0 = time.perf_counter()
            sdt.load_scene(md, graph="bench-full")  # the baseline: rebuild the whole ABox
            full.append(time.perf_counter() - t0)
            sdt.default_graph = "bench"
    d, f = _ms(delta), _ms(full)
    return {"scene": scene, "objects": len(objs), "steps": len(delta), "sync_delta": d, "full_rebuild": f,
            "median_triples_changed": statistics.median(changed), "speedup_median": f["median_ms"] / d["median_ms"]}


def report(r: dict[str, Any]) -> str:
    return "\n".join([
        f"SDT sync per step on {r['scene']} ({r['objects']} objects, {r['steps']} steps, "
        f"median {r['median_triples_changed']:g} triples changed per step)",
        f"  {'delta sync (sdt.sync)':34s} median {r['sync_delta']['median_ms']:8.2f} ms   p95 {r['sync_delta']['p95_ms']:8.2f} ms",
        f"  {'baseline: full rebuild (load_scene)':34s} median {r['full_rebuild']['median_ms']:8.2f} ms   p95 {r['full_rebuild']['p95_ms']:8.2f} ms",
        f"  delta is {r['speedup_median']:.1f}x faster than a rebuild (medians)",
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="FloorPlan1")
    ap.add_argument("--cycles", type=int, default=20, help="repetitions of the 7-step cycle")
    ap.add_argument("--json", default=None, help="write the figures as JSON")
    a = ap.parse_args(argv)
    r = run(a.scene, a.cycles)
    return finish(r, report, a.json)


if __name__ == "__main__":
    sys.exit(main())
