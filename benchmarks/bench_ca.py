"""C_a latency on FloorPlan1's full kitchen ABox, for each store backend, against a dict lookup.

The floor is a plain-Python dict lookup of the same fact (is the Fridge open?) in the same
run. ``valid`` checks take the fast path (one compiled ASK); ``invalid`` checks also evaluate
the parts one by one and fill the explanation.

    python benchmarks/bench_ca.py [--n 3000] [--scene FloorPlan1]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sdt_kg import SDT  # noqa: E402
from sim.scenes import load_scene_metadata  # noqa: E402


def measure(fn: Callable[[], object], n: int) -> tuple[float, float]:
    """(median, p95) in microseconds over n calls, after a warm-up."""
    for _ in range(min(200, n)):
        fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn()
        ts.append((time.perf_counter_ns() - t0) / 1000.0)
    ts.sort()
    return statistics.median(ts), ts[int(0.95 * (len(ts) - 1))]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3000, help="calls per measurement")
    ap.add_argument("--scene", default="FloorPlan1")
    args = ap.parse_args(argv)
    md = load_scene_metadata(args.scene)
    by_type = {o["objectType"]: o for o in md["objects"]}
    fridge, apple, mug = by_type["Fridge"]["objectId"], by_type["Apple"]["objectId"], by_type["Mug"]["objectId"]
    facts = {o["objectId"]: o for o in md["objects"]}
    rows = [("dict lookup (floor)", *measure(lambda: facts[fridge]["openable"] and not facts[fridge]["isOpen"], args.n))]
    for backend in ("oxigraph", "rdflib"):
        sdt = SDT.load(backend=backend)
        sdt.load_scene(md)
        n_triples = len(sdt.store)
        assert sdt.check("OpenObject", fridge).valid and not sdt.check("PutObject", apple, fridge).valid
        rows.append((f"{backend}: C_a valid (OpenObject Fridge)", *measure(lambda: sdt.check("OpenObject", fridge), args.n)))
        rows.append((f"{backend}: C_a valid (PickupObject Mug)", *measure(lambda: sdt.check("PickupObject", mug), args.n)))
        k = max(200, args.n // 10)
        rows.append((f"{backend}: C_a invalid + explanation (PutObject Apple Fridge)", *measure(lambda: sdt.check("PutObject", apple, fridge), k)))
    print(f"C_a latency on {args.scene} ({len(md['objects'])} objects, {n_triples} triples in the store)")
    print(f"{'measurement':62s} {'median µs':>10s} {'p95 µs':>10s}")
    for name, med, p95 in rows:
        print(f"{name:62s} {med:10.1f} {p95:10.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
