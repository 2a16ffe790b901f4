"""The state check of a :class:`~planner.goal.language.Goal` on a scene snapshot.

It reads what the world (or the SDT) says now: each state through its ``sdt:stateProperty`` /
``sdt:stateValue`` (an absent boolean is false, as the ABox reads), containment from either
side of the receptacle bookkeeping, the held object, and visibility for ``near``. The goal
holds when some assignment of distinct objects to its variables meets every condition; the
verdict reports the assignment that meets the most.

``Sliced`` on a class that slices into pieces is read ALFRED's way: the conditions are judged
on a piece.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from planner.goal.language import Goal, Held, InReceptacle, Near, State
from planner.knowledge import Knowledge, SceneState


@dataclass
class GoalVerdict:
    satisfied: bool
    met: list[str] = field(default_factory=list)
    unmet: list[str] = field(default_factory=list)
    assignment: dict[str, str] = field(default_factory=dict)

    @property
    def fraction(self) -> float:
        n = len(self.met) + len(self.unmet)
        return len(self.met) / n if n else 0.0


def check_goal_state(goal: Goal, scene: SceneState, knowledge: Knowledge, limit: int = 20000) -> GoalVerdict:
    """Does ``goal`` hold in ``scene``? (never for a goal with no condition: the language forbids one)."""
    from planner.model.compile import pieces_form

    g = pieces_form(goal, knowledge)
    sem = knowledge.state_semantics()

    def is_a(t: str, c: str) -> bool:
        return t == c or c in knowledge.supers(t)

    cands = {v.name: sorted(o for o, s in scene.objects.items() if is_a(s.object_type, v.type)) for v in g.variables}
    best = GoalVerdict(False, [], [f"{c}: no {g.var(c.vars()[0]).type} in the scene" for c in g.conditions])
    names = [v.name for v in g.variables]
    for k, combo in enumerate(itertools.product(*(cands[n] or [None] for n in names))):
        if k >= limit:
            break
        present = [x for x in combo if x is not None]
        if len(set(present)) != len(present):
            continue
        b = dict(zip(names, combo))
        met, unmet = [], []
        for c in g.conditions:
            ok, text = _holds(c, b, scene, sem)
            (met if ok else unmet).append(text)
        if len(met) > len(best.met) or (not best.met and not best.assignment):
            best = GoalVerdict(not unmet, met, unmet, {n: x for n, x in b.items() if x})
            if not unmet:
                break
    return best


def _holds(c: Any, b: dict[str, str | None], scene: SceneState, sem: dict[str, Any]) -> tuple[bool, str]:
    x = b[c.vars()[0]]
    if x is None:
        return False, f"{c}: nothing to bind {c.vars()[0]}"
    o = scene.objects[x]
    if isinstance(c, State):
        if c.state == "__exists__":
            return True, f"{x} exists"
        st = sem.get(c.state)
        if st is None:
            return False, f"{c}: unknown state"
        val = o.props.get(st.prop, False if isinstance(st.value, bool) else None)
        return val == st.value, f"{c.state}: {x} {st.prop}={val}"
    if isinstance(c, InReceptacle):
        r = b[c.receptacle]
        ok = r is not None and (r in o.parents or x in scene.objects[r].contains)
        return ok, f"in: {x} {'is' if ok else 'is not'} in {r}"
    if isinstance(c, Held):
        return scene.agent.holds == x, f"held: the agent holds {scene.agent.holds}"
    if isinstance(c, Near):
        return o.visible, f"near: {x} {'is' if o.visible else 'is not'} in view"
    return False, f"{c}: unknown condition"
