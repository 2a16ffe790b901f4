"""ActionSearch Graph build time per scene, against building the same graph from a precomputed edge list.

For each scene, the graph is built over the objects a failure concerns (each pickupable object in
turn: what the failure resolver asks for) and over every pickupable object at once. The baseline
in the same run adds the same nodes and edges to an empty networkx MultiDiGraph: the floor any
graph construction pays, so the difference is the SDT's querying (C_a checks and relations).

The failure resolver builds its graph with the refused steps (``include_invalid=True``) and
decides pair steps by their single compiled ASK (``explain="lazy"``); that graph is timed
against the same graph with every step explained part by part (``explain="all"``, the way it
was built before), with the agent holding each object in turn. With ``--paper-tasks N`` the
first N paper tasks run with the paper's faults both ways, and the resolver stage per failure
is set against the rest of the episode (identical episodes are checked).

    python benchmarks/bench_graph.py [--scenes FloorPlan1,FloorPlan201,FloorPlan301,FloorPlan401]
                                     [--paper-tasks 14] [--json OUT]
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


def _held(md: dict[str, Any], oid: str) -> dict[str, Any]:
    import copy

    md = copy.deepcopy(md)
    for o in md["objects"]:
        if o["objectId"] == oid:
            o["isPickedUp"], o["parentReceptacles"] = True, None
    md["inventoryObjects"] = [{"objectId": oid, "objectType": oid.split("|")[0]}]
    return md


def resolver_graphs(sdt: Any, md: dict[str, Any], scene: str, picks: list[str]) -> dict[str, Any]:
    """The resolver's graph (held object + its receptacle) with pair steps decided by one ASK vs all explained."""
    lean, full = [], []
    for oid in picks:
        held = _held(md, oid)
        sdt.load_scene(held, graph="held")
        parent = next((o["parentReceptacles"] or [None])[0] for o in md["objects"] if o["objectId"] == oid)
        seeds = [oid] + ([parent] if parent else [])
        for mode, out in (("lazy", lean), ("all", full)):
            t0 = time.perf_counter()
            g = sdt.action_search_graph(seeds, graph="held", include_invalid=True, explain=mode)
            out.append(time.perf_counter() - t0)
        sdt.drop_scene("held")
    return {"resolver_graph_lazy_ms": statistics.median(lean) * 1e3, "resolver_graph_all_ms": statistics.median(full) * 1e3,
            "resolver_graph_nodes": g.number_of_nodes()}


def paper_episodes(limit: int) -> dict[str, Any]:
    """Resolver stage per failure against the rest of the episode, pair steps by one ASK vs all explained."""
    from planner.solver import default_sdt, solve
    from sdt_kg import SDT
    from sim.alfred.tasks import iter_paper_tasks

    sdt = default_sdt()
    tasks = list(iter_paper_tasks())[:limit]
    original = SDT.action_search_graph
    out: dict[str, Any] = {"tasks": len(tasks)}
    traces: dict[str, list[Any]] = {}
    for mode in ("lazy", "all"):
        def build(self, objects, actions=None, graph=None, _mode=mode, **options):  # type: ignore[no-untyped-def]
            options["explain"] = _mode
            return original(self, objects, actions, graph=graph, **options)

        SDT.action_search_graph = build  # type: ignore[method-assign]
        try:
            eps = [solve(t, goal="oracle", faults="paper", sdt=sdt) for t in tasks]
        finally:
            SDT.action_search_graph = original  # type: ignore[method-assign]
        failures = sum(len(e.failures) for e in eps)
        resolve = sum(e.timings.get("resolve", 0.0) for e in eps)
        rest = sum(e.wall_time for e in eps) - resolve
        with_failures = [e for e in eps if e.failures]
        out[mode] = {"failures": failures, "resolve_s": resolve,
                     "resolve_per_failure_ms": resolve / failures * 1e3 if failures else 0.0,
                     "rest_per_episode_with_failure_ms": (sum(e.wall_time - e.timings.get("resolve", 0.0) for e in with_failures)
                                                          / len(with_failures) * 1e3) if with_failures else 0.0,
                     "rest_of_episodes_s": rest}
        traces[mode] = [{k: v for k, v in e.to_dict().items() if k not in ("timings", "wall_time")} for e in eps]
    out["identical_episodes"] = traces["lazy"] == traces["all"]
    return out


def run(scenes: list[str], per_object_limit: int = 12, paper_tasks: int = 0) -> dict[str, Any]:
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
            **resolver_graphs(sdt, md, scene, picks),
        })
        sdt.drop_scene(scene)
    out = {"scenes": rows, "one_object_median_ms": statistics.median(r["one_object_median_ms"] for r in rows)}
    if paper_tasks:
        out["paper_episodes"] = paper_episodes(paper_tasks)
    return out


def report(r: dict[str, Any]) -> str:
    out = ["ActionSearch Graph build time per scene (SDT) vs copying the same graph into networkx (floor)",
           f"  {'scene':12s} {'objs':>5s} {'1-object ms':>12s} {'floor ms':>9s} {'nodes/edges':>12s}   "
           f"{'all-pickupable ms':>17s} {'floor ms':>9s} {'nodes/edges':>12s}"]
    for s in r["scenes"]:
        out.append(f"  {s['scene']:12s} {s['objects']:5d} {s['one_object_median_ms']:12.2f} {s['one_object_floor_median_ms']:9.3f} "
                   f"{s['one_object_median_nodes']:5g}/{s['one_object_median_edges']:<6g}   "
                   f"{s['all_objects_ms']:17.1f} {s['all_objects_floor_ms']:9.3f} {s['all_objects_nodes']:5d}/{s['all_objects_edges']:<6d}")
    out.append(f"  median over scenes, graph for one failing object: {r['one_object_median_ms']:.2f} ms")
    out.append("the resolver's graph (agent holding each object; refused steps kept), median per scene:")
    out.append(f"  {'scene':12s} {'refusals explained lazily':>25s} {'baseline: all explained':>24s} {'speed-up':>9s}")
    for s in r["scenes"]:
        out.append(f"  {s['scene']:12s} {s['resolver_graph_lazy_ms']:22.1f} ms {s['resolver_graph_all_ms']:21.1f} ms "
                   f"{s['resolver_graph_all_ms'] / s['resolver_graph_lazy_ms']:8.1f}x")
    p = r.get("paper_episodes")
    if p:
        out.append(f"paper tasks with the paper's faults ({p['tasks']} tasks), identical episodes both ways: {p['identical_episodes']}")
        for mode, title in (("lazy", "refusals explained lazily"), ("all", "baseline: all explained")):
            m = p[mode]
            out.append(f"  {title:24s} resolver {m['resolve_per_failure_ms']:8.1f} ms per failure ({m['failures']} failures); "
                       f"rest of an episode with a failure {m['rest_per_episode_with_failure_ms']:8.1f} ms")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=DEFAULT_SCENES)
    ap.add_argument("--per-object", type=int, default=12, help="pickupable objects per scene (each its own graph)")
    ap.add_argument("--paper-tasks", type=int, default=0, help="also run the first N paper tasks with faults both ways")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    r = run([s for s in a.scenes.split(",") if s], a.per_object, a.paper_tasks)
    return finish(r, report, a.json)


if __name__ == "__main__":
    sys.exit(main())
