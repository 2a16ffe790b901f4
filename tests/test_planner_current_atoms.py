"""``SearchPlanner.current_atoms``: the ids it keeps per object's field groups equal a full read of the scene."""
from __future__ import annotations

import copy
from typing import Any

from planner.model.planner import SearchPlanner
from planner.model.sparql import norm
from planner.types import Goal
from sim.scenes import load_scene_metadata
from tests.sdt_helpers import find, hold, set_state


def _full_read(planner: SearchPlanner) -> frozenset:
    """Every dynamic atom of the task's objects and the agent, read from the triples (no remembered groups)."""
    task, box = planner.task, planner.sdt.scene()
    assert task is not None
    out: set[Any] = set(planner.history)
    for oid in task.ids.values():
        out.update((s, p, norm(o)) for s, p, o in box.object_triples.get(oid, ()) if p in task.dynamic)
    out.update((s, p, norm(o)) for s, p, o in box.agent if p in task.dynamic)
    return task.ids_of(out)


def test_current_atoms_after_steps_and_a_recompile_equal_a_full_read_of_the_scene() -> None:
    from planner.solver import default_sdt

    sdt = default_sdt()
    sdt.policies = frozenset()
    md = load_scene_metadata("FloorPlan1")
    sdt.load_scene(md, graph="atoms")
    planner = SearchPlanner(sdt)
    goal = Goal("Apple", ["Cold"], "CounterTop")
    planner.compile(goal)
    fridge, apple = find(md, "Fridge")["objectId"], find(md, "Apple")["objectId"]
    first = planner.current_atoms()
    assert first == _full_read(planner) and first
    walked = copy.deepcopy(md)
    for o in walked["objects"]:  # a walk: every object's distance group is replaced, nothing the task reads
        o["distance"] = round(o.get("distance", 0.0) + 0.5, 3)
    opened = set_state(walked, fridge, isOpen=True)
    held = hold(opened, apple)
    put = set_state(held, apple, isPickedUp=False, parentReceptacles=[fridge])
    put["inventoryObjects"] = []
    seen = [first]
    for i, step in enumerate([walked, opened, held, put, opened]):
        sdt.sync(step, graph="atoms")
        if i == 2:
            planner.compile(goal)  # a replan: the task's atom table may grow, the remembered ids must follow it
        now = planner.current_atoms()
        assert now == _full_read(planner), f"step {i}"
        seen.append(now)
    assert seen[1] == seen[0] and len(set(seen[1:])) >= 3  # the walk changes no atom; opening and holding do
