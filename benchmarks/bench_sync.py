"""SDT sync time per emulator step: the field-level delta against today's object-level delta and a rebuild.

Each step of a fixed kitchen cycle (go to the fridge, open, close, go to an apple, pick it up, go to
the counter, put it back) is applied in the emulator, and the new metadata is synced three ways,
all in the same run:

* ``SceneABox.delta`` (field level: rebuilds only the field groups whose metadata keys changed);
* the baseline *object-level delta* (the algorithm before field groups: any changed key of an
  object recomputes all of that object's triples), on the same metadata, checked to give the
  same triples to add and remove at every step (the two run in alternating order, since the
  first pays for the step's new literals);
* ``sdt.sync`` end to end: on the SDT as loaded, whose embedded store writes behind (a change waits until
  a query can see it), then followed by the C_a check the gate makes before the next step (which writes what
  that query reads), against an SDT that writes every change at once (``SDT.write_immediately``, the store
  before write-behind) followed by the same check; and against a full ABox rebuild (``sdt.load_scene``,
  written at once).

Navigation steps (``GoToObject``: every object's ``distance`` and many ``visible`` flags change)
are reported apart from the interaction steps.

    python benchmarks/bench_sync.py [--scene FloorPlan30] [--cycles 20] [--json OUT]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Mapping

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import finish  # noqa: E402


def _ms(xs: list[float]) -> dict[str, float]:
    s = sorted(xs)
    return {"median_ms": statistics.median(s) * 1e3, "p95_ms": s[int(0.95 * (len(s) - 1))] * 1e3, "n": len(s)}


def object_level_box(graph: str, types_of):  # type: ignore[no-untyped-def]
    """The baseline: a SceneABox whose delta recomputes every triple of each object with any changed key."""
    from sdt_kg.abox import OBJECT_KEYS, SceneABox, agent_triples, object_triples, objects_of

    def snapshot(obj: Mapping[str, Any]) -> tuple[Any, ...]:
        out = []
        for k in OBJECT_KEYS:
            v = obj.get(k)
            if isinstance(v, Mapping):
                v = tuple(sorted((kk, round(vv, 4) if type(vv) is float else vv) for kk, vv in v.items()))
            elif type(v) is list:
                v = tuple(sorted(v))
            elif type(v) is float:
                v = round(v, 4)
            out.append(v)
        return tuple(out)

    class ObjectLevelABox(SceneABox):
        def delta(self, metadata):  # type: ignore[no-untyped-def]
            added, removed, seen = set(), set(), set()
            for o in objects_of(metadata):
                oid = o["objectId"]
                seen.add(oid)
                snap = snapshot(o)
                if self.snapshots.get(oid) == snap:
                    continue
                new = object_triples(o, self.graph_name, self.types_of)
                old = self.object_triples.get(oid, set())
                added |= new - old
                removed |= old - new
                self.object_triples[oid] = new
                self.snapshots[oid] = snap  # type: ignore[assignment]
                self.types[oid] = o["objectType"]
            for gone in set(self.object_triples) - seen:
                removed |= self.object_triples.pop(gone)
                self.snapshots.pop(gone, None)
                self.types.pop(gone, None)
            new_agent = agent_triples(metadata, self.graph_name)
            added |= new_agent - self.agent
            removed |= self.agent - new_agent
            self.agent = new_agent
            return added, removed

    return ObjectLevelABox(graph, types_of)


def run(scene: str = "FloorPlan30", cycles: int = 20) -> dict[str, Any]:
    from sdt_kg import SDT
    from sdt_kg.abox import SceneABox
    from sim.emulator import Emulator

    sdt = SDT.load()
    direct = SDT.load()
    direct.write_immediately()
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
    direct.load_scene(ev.metadata, graph="bench")
    field, objlevel = SceneABox("f", sdt.types_of), object_level_box("f", sdt.types_of)
    field.delta(ev.metadata)
    objlevel.delta(ev.metadata)
    t_field: dict[str, list[float]] = {"nav": [], "other": []}
    t_obj: dict[str, list[float]] = {"nav": [], "other": []}
    t_sync: dict[str, list[float]] = {"nav": [], "other": []}
    t_gate: dict[str, list[float]] = {"nav": [], "other": []}
    t_direct: dict[str, list[float]] = {"nav": [], "other": []}
    t_direct_sync: list[float] = []  # sdt.sync alone, written at once: what a rebuild is compared with
    full: list[float] = []
    changed: list[int] = []
    for _ in range(cycles):
        for a in cycle:
            kind = "nav" if a["action"] == "GoToObject" else "other"
            md = emu.step(a).metadata
            # alternate which delta runs first: the first one pays for building the step's new literals
            # (the ABox caches them), so a fixed order would favour the second
            order = ((field, t_field), (objlevel, t_obj)) if len(full) % 2 == 0 else ((objlevel, t_obj), (field, t_field))
            got = {}
            for box, times in order:
                t0 = time.perf_counter()
                got[id(box)] = box.delta(md)
                times[kind].append(time.perf_counter() - t0)
            d_field, d_obj = got[id(field)], got[id(objlevel)]
            if d_field != d_obj:
                raise AssertionError(f"field-level and object-level deltas differ after {a}")
            t0 = time.perf_counter()
            st = sdt.sync(md, graph="bench")
            t1 = time.perf_counter()
            sdt.check("PickupObject", apple, graph="bench")  # what the gate asks before the next step
            t2 = time.perf_counter()
            t_sync[kind].append(t1 - t0)
            t_gate[kind].append(t2 - t0)
            changed.append(st.added + st.removed)
            t0 = time.perf_counter()
            direct.sync(md, graph="bench")
            t1 = time.perf_counter()
            direct.check("PickupObject", apple, graph="bench")
            t_direct[kind].append(time.perf_counter() - t0)
            t_direct_sync.append(t1 - t0)
            t0 = time.perf_counter()
            direct.load_scene(md, graph="bench-full")  # the baseline: rebuild the whole ABox, written at once
            full.append(time.perf_counter() - t0)
            direct.default_graph = "bench"
    out: dict[str, Any] = {"scene": scene, "objects": len(objs), "steps": len(full),
                           "median_triples_changed": statistics.median(changed), "full_rebuild": _ms(full)}
    for kind in ("nav", "other"):
        f, o, s = _ms(t_field[kind]), _ms(t_obj[kind]), _ms(t_sync[kind])
        out[kind] = {"field_delta": f, "object_delta": o, "sync": s, "sync_and_check": _ms(t_gate[kind]),
                     "sync_written_at_once": _ms(t_direct[kind]), "speedup_vs_object_delta": o["median_ms"] / f["median_ms"]}
    allf, allo = _ms(t_field["nav"] + t_field["other"]), _ms(t_obj["nav"] + t_obj["other"])
    out["all"] = {"field_delta": allf, "object_delta": allo, "sync": _ms(t_sync["nav"] + t_sync["other"]),
                  "sync_and_check": _ms(t_gate["nav"] + t_gate["other"]),
                  "sync_written_at_once": _ms(t_direct["nav"] + t_direct["other"]),
                  "speedup_vs_object_delta": allo["median_ms"] / allf["median_ms"]}
    out["sync_delta"] = out["all"]["sync"]  # the figure run_all reports: sdt.sync as an episode pays it (writes behind)
    out["sync_written_at_once_alone"] = _ms(t_direct_sync)
    out["speedup_median"] = full and _ms(full)["median_ms"] / out["sync_written_at_once_alone"]["median_ms"]
    return out


def report(r: dict[str, Any]) -> str:
    lines = [f"SDT sync per step on {r['scene']} ({r['objects']} objects, {r['steps']} steps, "
             f"median {r['median_triples_changed']:g} triples changed per step)"]
    for kind, title in (("nav", "navigation steps (GoToObject)"), ("other", "interaction steps"), ("all", "all steps")):
        k = r[kind]
        lines += [f"  {title}:",
                  f"    {'field-level delta (SceneABox.delta)':42s} median {k['field_delta']['median_ms']:7.3f} ms   p95 {k['field_delta']['p95_ms']:7.3f} ms",
                  f"    {'baseline: object-level delta (same run)':42s} median {k['object_delta']['median_ms']:7.3f} ms   p95 {k['object_delta']['p95_ms']:7.3f} ms",
                  f"    {'sdt.sync (delta; store writes behind)':42s} median {k['sync']['median_ms']:7.3f} ms   p95 {k['sync']['p95_ms']:7.3f} ms",
                  f"    {'sdt.sync + the next C_a check':42s} median {k['sync_and_check']['median_ms']:7.3f} ms   p95 {k['sync_and_check']['p95_ms']:7.3f} ms",
                  f"    {'baseline: written at once, same check':42s} median {k['sync_written_at_once']['median_ms']:7.3f} ms   p95 {k['sync_written_at_once']['p95_ms']:7.3f} ms",
                  f"    field-level delta is {k['speedup_vs_object_delta']:.1f}x faster than the object-level delta"]
    lines += [f"  {'baseline: full rebuild (load_scene)':44s} median {r['full_rebuild']['median_ms']:7.3f} ms",
              f"  {'sdt.sync written at once (no check)':44s} median {r['sync_written_at_once_alone']['median_ms']:7.3f} ms",
              f"  sync written at once is {r['speedup_median']:.1f}x faster than a rebuild written at once (medians)"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="FloorPlan30")
    ap.add_argument("--cycles", type=int, default=20, help="repetitions of the 7-step cycle")
    ap.add_argument("--json", default=None, help="write the figures as JSON")
    a = ap.parse_args(argv)
    r = run(a.scene, a.cycles)
    return finish(r, report, a.json)


if __name__ == "__main__":
    sys.exit(main())
