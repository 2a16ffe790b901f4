"""ALFRED's reading of a goal state: brought about in the episode by a rule, where a rule produces it."""
from __future__ import annotations

from planner.solver import default_sdt, solve
from sim.alfred.tasks import AlfredInstruction, load_compact_valid_seen


def _instruction(text: str) -> AlfredInstruction:
    for t in load_compact_valid_seen():
        for i, a in enumerate(t.annotations):
            if a.task_desc == text:
                return AlfredInstruction(t, i)
    raise LookupError(text)


def test_a_lamp_switched_on_needs_no_rules_mark_in_an_alfred_episode():
    """"Turn on the living room lamp." reads as On(FloorLamp); ToggleObjectOn sets it and no rule produces it,
    so the planner must not ask for a rule's producedState mark (it called the goal unreachable)."""
    ep = solve(_instruction("Turn on the living room lamp."), goal="nl", steps=False, sdt=default_sdt())
    assert ep.goal["states"] == ["On"] and ep.goal["object_type"] == "FloorLamp"
    assert not ep.error and ep.planner_goal["satisfied"]
    assert not ep.success  # ALFRED's look task also wants a keychain held: the reading, not the planner, falls short
