"""Spatial relations the rules name but metadata lacks: which faucet runs into which basin."""
from __future__ import annotations

from sdt_kg import SDT
from sim.scenes import load_scene_metadata

Q = """SELECT ?f ?b WHERE { ?fi sdt:flowsInto ?bi . ?fi sdt:objectId ?f . ?bi sdt:objectId ?b }"""


def test_each_faucet_flows_into_the_nearest_sink_basin_and_the_relation_survives_sync() -> None:
    sdt = SDT.load()
    md = load_scene_metadata("FloorPlan1")
    sdt.load_scene(md, graph="flows")
    assert [(r["f"], r["b"]) for r in sdt.select(Q)] == [("Faucet|-02.15|+00.91|-01.50", "Sink|-01.90|+00.97|-01.50|SinkBasin")]
    faucet = next(o for o in md["objects"] if o["objectType"] == "Faucet")
    faucet["isToggled"] = True  # the faucet's own triples change; the derived link must stay
    sdt.sync(md, graph="flows")
    assert len(sdt.select(Q)) == 1
