"""Median/p95 latency of emulator interaction steps on a kitchen scene, against a trivial baseline.

Run: ``python benchmarks/bench_emulator.py [--scene FloorPlan1] [--n 2000]``. Target: median ≤ 1 ms.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.emulator import Emulator  # noqa: E402


def _stats(samples: list[float]) -> tuple[float, float]:
    s = sorted(samples)
    return statistics.median(s) * 1e3, s[int(0.95 * (len(s) - 1))] * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="FloorPlan1")
    ap.add_argument("--n", type=int, default=2000, help="steps per measured action pair")
    args = ap.parse_args()
    emu = Emulator()
    emu.reset(args.scene)
    fridge = next(o["objectId"] for o in emu.last_event.metadata["objects"] if o["objectType"] == "Fridge")
    apple = next(o["objectId"] for o in emu.last_event.metadata["objects"] if o["objectType"] == "Apple")
    counter = emu.world.parent[apple]
    pairs = {
        "Open/Close Fridge": [dict(action="OpenObject", objectId=fridge, forceAction=True),
                              dict(action="CloseObject", objectId=fridge, forceAction=True)],
        "Pickup/Put Apple": [dict(action="PickupObject", objectId=apple, forceAction=True),
                             dict(action="PutObject", objectId=counter, forceAction=True)],
    }
    one = emu.world.objects[apple]
    base = []
    for _ in range(args.n):
        t = time.perf_counter()
        dict(one)
        base.append(time.perf_counter() - t)
    bm, bp = _stats(base)
    print(f"scene {args.scene}: {len(emu.world.objects)} objects, n={args.n} per action pair")
    print(f"  baseline dict(copy of one object): median {bm * 1e3:.2f} us   p95 {bp * 1e3:.2f} us")
    worst = 0.0
    for name, seq in pairs.items():
        times = []
        for i in range(args.n):
            a = seq[i % 2]
            t = time.perf_counter()
            ev = emu.step(a)
            times.append(time.perf_counter() - t)
            assert ev, ev.metadata["errorMessage"]
        m, p = _stats(times)
        worst = max(worst, m)
        print(f"  {name:18s} median {m:.3f} ms   p95 {p:.3f} ms   ({m / bm:.0f}x baseline)")
    print(f"target median <= 1 ms: {'met' if worst <= 1.0 else 'NOT met'} (worst median {worst:.3f} ms)")


if __name__ == "__main__":
    main()
