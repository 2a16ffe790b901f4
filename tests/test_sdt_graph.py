"""The ActionSearch Graph: valid steps only, and the relations the failure resolver walks."""
from __future__ import annotations

import pytest

from sdt_kg import SDT
from sdt_kg.action_graph import valid_steps
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, hold


@pytest.fixture(scope="module")
def sdt() -> SDT:
    s = SDT.load(reasoner="hermit")
    s.load_scene(load_scene_metadata("FloorPlan1"))
    return s


def test_knife_in_closed_drawer_offers_opening_the_drawer(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    knife = find(md, "Knife")
    drawer = knife["parentReceptacles"][0]
    g = sdt.action_search_graph([knife["objectId"]])
    steps = valid_steps(g)
    assert ("OpenObject", drawer, None) in steps
    assert ("PickupObject", knife["objectId"], None) not in steps  # C_a fails: drawer closed
    assert g.has_edge(("object", knife["objectId"]), ("object", drawer), key="inReceptacle")
    for _, d in g.nodes(data=True):
        if d["kind"] == "step":
            assert d["check"].valid


def test_same_type_alternatives_are_linked(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    drawers = [o["objectId"] for o in md["objects"] if o["objectType"] == "Drawer"]
    g = sdt.action_search_graph([drawers[0]], actions=["OpenObject"])
    alts = {v[1] for _, v, k in g.out_edges(("object", drawers[0]), keys=True) if k == "sameType"}
    assert alts == set(drawers[1:])
    assert {s[1] for s in valid_steps(g)} == set(drawers)


def test_knob_controls_burner_and_only_the_knob_toggles(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    knob = find(md, "StoveKnob")
    burner = knob["controlledObjects"][0]
    g = sdt.action_search_graph([burner], actions=["ToggleObjectOn"])
    assert g.has_edge(("object", knob["objectId"]), ("object", burner), key="controls")
    steps = valid_steps(g)
    assert ("ToggleObjectOn", knob["objectId"], None) in steps
    assert ("ToggleObjectOn", burner, None) not in steps


def test_put_targets_are_grounded_over_graph_objects(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    apple, fridge = find(md, "Apple")["objectId"], find(md, "Fridge")["objectId"]
    sdt.load_scene(hold(md, apple), graph="held")
    g = sdt.action_search_graph([apple, fridge], actions=["PutObject", "OpenObject"], graph="held",
                                include_invalid=True)
    put = g.nodes[("step", "PutObject", apple, fridge)]
    assert not put["valid"] and "closed" in put["explanation"]
    assert g.nodes[("step", "OpenObject", fridge, None)]["valid"]


def test_recovery_actions_hang_off_the_agent(sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    g = sdt.action_search_graph([find(md, "Mug")["objectId"]], actions=["Crouch", "LookDown"], graph="FloorPlan1")
    assert ("step", "Crouch", None, None) in g and g.has_edge(("agent",), ("step", "Crouch", None, None))


def test_a_graph_without_refused_pairs_keeps_every_valid_step_and_the_refused_steps_of_one_object(sdt: SDT) -> None:
    md = hold(load_scene_metadata("FloorPlan1"), find(load_scene_metadata("FloorPlan1"), "Apple")["objectId"])
    sdt.load_scene(md, graph="held-apple")
    seeds = [find(md, "Apple")["objectId"], find(md, "Fridge")["objectId"], find(md, "Drawer")["objectId"]]
    for explain in ("lazy", "all"):
        full = sdt.action_search_graph(seeds, graph="held-apple", include_invalid=True, explain=explain)
        lean = sdt.action_search_graph(seeds, graph="held-apple", include_invalid=True, explain=explain, invalid_pairs=False)
        steps = {n: d for n, d in full.nodes(data=True) if d["kind"] == "step"}
        dropped = {n for n, d in steps.items() if not d["valid"] and d["target"] is not None}
        assert dropped and set(lean.nodes) == set(full.nodes) - dropped  # the refused pairs, and nothing else
        assert valid_steps(full) == valid_steps(lean)
        assert any(not d["valid"] and d["target"] is None for n, d in lean.nodes(data=True) if d["kind"] == "step")


def test_lazy_explanations_give_the_same_graph_and_explain_a_refusal_when_read(sdt: SDT) -> None:
    md = hold(load_scene_metadata("FloorPlan1"), find(load_scene_metadata("FloorPlan1"), "Apple")["objectId"])
    sdt.load_scene(md, graph="held-apple")
    seeds = [find(md, "Apple")["objectId"], find(md, "Fridge")["objectId"], find(md, "Drawer")["objectId"]]
    full = sdt.action_search_graph(seeds, graph="held-apple", include_invalid=True)
    lean = sdt.action_search_graph(seeds, graph="held-apple", include_invalid=True, explain="lazy")
    assert set(full.nodes) == set(lean.nodes) and set(full.edges(keys=True)) == set(lean.edges(keys=True))
    refused = {"pair": 0, "unary": 0}
    for n, d in full.nodes(data=True):
        e = lean.nodes[n]
        assert e["kind"] == d["kind"] and e.get("valid") == d.get("valid")
        if d["kind"] != "step":
            continue
        if d["valid"]:
            assert e["check"] == d["check"] and e["explanation"] == d["explanation"] == ""
            continue
        refused["pair" if d["target"] is not None else "unary"] += 1
        assert e["explanation"] is None and e["explained"] is False and d["explained"] is True
        assert not e["check"].valid and not e["check"]
        assert e["check"].failed_parts == d["check"].failed_parts  # computed now, on first read
        assert e["check"].explanation == d["explanation"] and e["check"] == d["check"]
    assert refused["pair"] > 10 and refused["unary"] > 3 and valid_steps(full) == valid_steps(lean)
    with pytest.raises(ValueError, match="explain"):
        sdt.action_search_graph(seeds, graph="held-apple", explain="some")


def test_holds_is_the_verdict_of_check(sdt: SDT) -> None:
    md = hold(load_scene_metadata("FloorPlan1"), find(load_scene_metadata("FloorPlan1"), "Apple")["objectId"])
    sdt.load_scene(md, graph="held-apple")
    apple = find(md, "Apple")["objectId"]
    for o in md["objects"][:40]:
        oid = o["objectId"]
        if oid != apple:
            assert sdt.holds("PutObject", apple, oid, graph="held-apple") == sdt.check("PutObject", apple, oid, graph="held-apple").valid


def _trace(ep) -> dict:  # type: ignore[no-untyped-def]
    d = ep.to_dict()
    d.pop("timings", None)
    d.pop("wall_time", None)
    return d


def test_resolver_episodes_are_identical_with_lazy_explanations(monkeypatch: pytest.MonkeyPatch) -> None:
    """The 14 paper tasks with the paper's faults: the same episodes when every step is explained.

    Only the resolver builds an ActionSearch Graph, so an episode that never builds one cannot
    differ between the two modes; the others are solved again with ``explain="all"`` and compared.
    """
    from planner.solver import default_sdt, solve
    from sim.alfred.tasks import iter_paper_tasks

    shared = default_sdt()
    tasks = list(iter_paper_tasks())
    original = SDT.action_search_graph
    built: list[str] = []

    def counting(self, objects, actions=None, graph=None, **options):  # type: ignore[no-untyped-def]
        built.append(options.get("explain", "all"))
        return original(self, objects, actions, graph=graph, **options)

    monkeypatch.setattr(SDT, "action_search_graph", counting)
    lean = {}
    for t in tasks:
        before = len(built)
        ep = solve(t, goal="oracle", faults="paper", sdt=shared)
        if len(built) > before:
            lean[t.paper_task_id] = _trace(ep)
    assert len(tasks) == 14 and lean, "the faults must exercise the resolver"
    assert set(built) == {"lazy"}

    def explain_all(self, objects, actions=None, graph=None, **options):  # type: ignore[no-untyped-def]
        options["explain"] = "all"
        return original(self, objects, actions, graph=graph, **options)

    monkeypatch.setattr(SDT, "action_search_graph", explain_all)
    for t in tasks:
        if t.paper_task_id in lean:
            assert _trace(solve(t, goal="oracle", faults="paper", sdt=shared)) == lean[t.paper_task_id], \
                f"paper task {t.paper_task_id}"
