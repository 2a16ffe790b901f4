"""ActionSearch Graph build time per scene, against building the same graph from a precomputed edge list.

For each scene, the graph is built over the objects a failure concerns (each pickupable object in
turn: what the failure resolver asks for) and over every pickupable object at once. The baseline
in the same run adds the same nodes and edges to an empty networkx MultiDiGraph: the floor any
graph construction pays, so the difference is the SDT's querying (C_a checks and relations).

    python benchmarks/bench_graph.py [--scenes FloorPlan1,FloorPlan201,FloorPlan301,FloorPlan401] [--json OUT]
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

DEFAULT_SCENES = "FloorPlan1,FloorPlan201,FloorPlan301,FloorPlan401"  # one kitchen, living room, bedroom, bathroom


def _copy_graph(g: Any) -> Any:
    import networkx as nx

    h = nx.MultiDiGraph()
    h.add_nodes_from(g.nodes(data=True))
    h.add_edges_from(g.edges(keys=True, data=True))
    return h


def run(scenes: list[str], per_object_limit: int = 12) -> dict[str, Any]:
    from sdt_kg import SDT
    from sim.scenes import load_scene_metadata

    sdt = SDT.load()
    rows = []
    for scene in scenes:
        md = load_scene_metadata(scene)
        sdt.load_scene(md, graph=scene)
        picks = [o["objectId"] for o in md["objects"] if o.get("pickupable")][:per_object_limit]
        one, floor_one, sizes = [], [], []
        for oid in picks:
            t0 = time.perf_counter()
            g = sdt.action_search_graph([oid], graph=scene)
            one.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            _copy_graph(g)
            floor_one.append(time.perf_counter() - t0)
            sizes.append((g.number_of_nodes(), g.number_of_edges()))
        all_ts, all_floors = [], []
        for _ in range(3):  # medians of three: one-shot timings are noisy
            t0 = time.perf_counter()
            g_all = sdt.action_search_graph(picks, graph=scene)
            all_ts.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            _copy_graph(g_all)
            all_floors.append(time.perf_counter() - t0)
        all_t, all_floor = statistics.median(all_ts), statistics.median(all_floors)
        rows.append({
            "scene": scene, "objects": len(md["objects"]), "failure_objects": len(picks),
            "one_object_median_ms": statistics.median(one) * 1e3, "one_object_floor_median_ms": statistics.median(floor_one) * 1e3,
            "one_object_median_nodes": statistics.median(s[0] for s in sizes),
            "one_object_median_edges": statistics.median(s[1] for s in sizes),
            "all_objects_ms": all_t * 1e3, "all_objects_floor_ms": all_floor * 1e3,
            "all_objects_nodes": g_all.number_of_nodes(), "all_objects_edges": g_all.number_of_edges(),
        })
        sdt.drop_scene(scene)
    return {"scenes": rows, "one_object_median_ms": statistics.median(r["one_object_median_ms"] for r in rows)}


def report(r: dict[str, Any]) -> str:
    out = ["ActionSearch Graph build time per scene (SDT) vs copying the same graph into networkx (floor)",
           f"  {'scene':12s} {'objs':>5s} {'1-object ms':>12s} {'floor ms':>9s} {'nodes/edges':>12s}   "
           f"{'all-pickupable ms':>17s} {'floor ms':>9s} {'nodes/edges':>12s}"]
    for s in r["scenes"]:
        out.append(f"  {s['scene']:12s} {s['objects']:5d} {s['one_object_median_ms']:12.2f} {s['one_object_floor_median_ms']:9.3f} "
                   f"{s['one_object_median_nodes']:5g}/{s['one_object_median_edges']:<6g}   "
                   f"{s['all_objects_ms']:17.1f} {s['all_objects_floor_ms']:9.3f} {s['all_objects_nodes']:5d}/{s['all_objects_edges']:<6d}")
    out.append(f"  median over scenes, graph for one failing object: {r['one_object_median_ms']:.2f} ms")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=DEFAULT_SCENES)
    ap.add_argument("--per-object", type=int, default=12, help="pickupable objects per scene (each its own graph)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    r = run([s for s in a.scenes.split(",") if s], a.per_object)
    return finish(r, report, a.json)


if __name__ == "__main__":
    sys.exit(main())
