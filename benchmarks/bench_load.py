"""Warm ``SDT.load()``: the native N-Quads snapshot against today's Turtle path, in the same run.

Both paths find the closure in the cache (a warm start); they differ in how the TBox reaches
the store:

* ``SDT.load()``: the cached snapshot (N-Quads of the TBox and inferred graphs, keyed by the
  hash of the TBox file bytes) is loaded by pyoxigraph's native parser; no Turtle is parsed;
* baseline, the path before the snapshot: rdflib parses the Turtle files, and every triple is
  converted to a pyoxigraph term and added.

The two are alternated ``--n`` times; the figures are medians. A third figure is a fresh
process (interpreter start + imports + ``SDT.load()``), what a spawned evaluation worker pays.

    python benchmarks/bench_load.py [--n 15] [--json OUT]
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import finish  # noqa: E402


def turtle_load():  # type: ignore[no-untyped-def]
    """The baseline: today's load path before the snapshot (rdflib Turtle parse + term-by-term add)."""
    from sdt_kg import SDT
    from sdt_kg.reasoning import compute_closure
    from sdt_kg.sdt import _parse_tbox, _tbox_content, default_ontology_dir, tbox_files
    from sdt_kg.store import open_store

    directory = default_ontology_dir()
    files = tbox_files(directory)
    tbox = _parse_tbox(files, [])
    closure = compute_closure(tbox, "hermit", content=_tbox_content(files, []))
    return SDT(open_store(None), tbox, closure, directory, "hermit")


def run(n: int = 15) -> dict[str, Any]:
    from sdt_kg import SDT

    SDT.load()  # make sure the closure and the snapshot are cached (a warm start)
    snap: list[float] = []
    turtle: list[float] = []
    for _ in range(n):
        t0 = time.perf_counter()
        a = SDT.load()
        snap.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        b = turtle_load()
        turtle.append(time.perf_counter() - t0)
    if sorted(a.actions) != sorted(b.actions) or a.label_index() != b.label_index() or len(a.tbox) != len(b.tbox):
        raise AssertionError("the snapshot load and the Turtle load disagree")
    procs: list[float] = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "from sdt_kg import SDT; SDT.load()"], cwd=ROOT, check=True)
        procs.append(time.perf_counter() - t0)
    ms = lambda xs: statistics.median(xs) * 1e3  # noqa: E731
    return {"n": n, "snapshot_ms": ms(snap), "snapshot_min_ms": min(snap) * 1e3, "turtle_ms": ms(turtle),
            "turtle_min_ms": min(turtle) * 1e3, "speedup": ms(turtle) / ms(snap), "fresh_process_ms": ms(procs),
            "tbox_triples": len(a.tbox)}


def report(r: dict[str, Any]) -> str:
    return "\n".join([
        f"warm SDT.load() ({r['tbox_triples']} TBox triples, {r['n']} alternated runs)",
        f"  {'SDT.load() (native N-Quads snapshot)':44s} median {r['snapshot_ms']:8.1f} ms   min {r['snapshot_min_ms']:8.1f} ms",
        f"  {'baseline: rdflib Turtle parse + add':44s} median {r['turtle_ms']:8.1f} ms   min {r['turtle_min_ms']:8.1f} ms",
        f"  the snapshot load is {r['speedup']:.1f}x faster (medians)",
        f"  {'fresh process: start + imports + load':44s} median {r['fresh_process_ms']:8.1f} ms",
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=15, help="alternated runs of each path")
    ap.add_argument("--json", default=None, help="write the figures as JSON")
    a = ap.parse_args(argv)
    return finish(run(a.n), report, a.json)


if __name__ == "__main__":
    sys.exit(main())
