"""After the last triplet: compare the SDT state with the goal; ask for more triplets for what is unmet.

The check is generic: each goal state is tested through its ``sdt:stateProperty`` /
``sdt:stateValue`` from the ontology, the destination by ``sdt:inReceptacle`` an instance of
the destination type, and a transforming state (Sliced) by the existence of pieces of the
object's ``sdt:slicesInto`` class, on which the other states are then tested.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from planner.knowledge import Knowledge, ObjState, SceneState
from planner.types import Goal


@dataclass
class GoalStatus:
    """The planner's own state-based verdict on its goal."""

    satisfied: bool
    met: list[str] = field(default_factory=list)
    unmet: list[str] = field(default_factory=list)  # "state Cold: …", "location DiningTable: …"
    object_id: str | None = None  # the instance judged

    @property
    def fraction(self) -> float:
        n = len(self.met) + len(self.unmet)
        return len(self.met) / n if n else 1.0

    def to_dict(self) -> dict[str, Any]:
        return {"satisfied": self.satisfied, "met": self.met, "unmet": self.unmet, "object": self.object_id}


def _transform_states(goal: Goal, knowledge: Knowledge) -> list[str]:
    from planner.goal import transform_state

    ts = transform_state(knowledge, goal.object_type)
    return [s for s in goal.states if s == ts]


def check_goal(goal: Goal, scene: SceneState, knowledge: Knowledge, prefer: str | None = None) -> GoalStatus:
    """Which goal conditions hold now, judged on the instance that meets most of them."""
    sem = knowledge.state_semantics()
    transforming = _transform_states(goal, knowledge)
    piece_cls = knowledge.slices_into(goal.object_type)
    pieces = [p for p in scene.of_type(piece_cls)] if (transforming and piece_cls) else []
    cands: list[ObjState] = pieces or scene.of_type(goal.object_type)
    conds: list[tuple[str, Any]] = []
    for s in goal.states:
        if s in transforming:
            continue
        conds.append((s, sem.get(s)))
    best: tuple[int, int, ObjState | None, list[str], list[str]] = (-1, 0, None, [], [])
    for o in cands:
        met, unmet = [], []
        if transforming:
            (met if pieces else unmet).append(
                f"state {transforming[0]}: " + (f"{o.object_id} is a {piece_cls}" if pieces else f"no {goal.object_type} has been turned into {piece_cls} pieces"))
        for s, st in conds:
            # the ABox asserts a boolean only when capable or non-default: absent means false
            val = o.props.get(st.prop, False if st is not None and isinstance(st.value, bool) else None) if st else None
            ok = st is not None and val == st.value
            (met if ok else unmet).append(f"state {s}: {o.object_id} {st.prop if st else s}={val}"
                                          + ("" if ok else f" (needs {st.value if st else s})"))
        if goal.destination_type:
            inside = [p for p in o.parents if p in scene.objects and scene.objects[p].object_type == goal.destination_type]
            (met if inside else unmet).append(f"location {goal.destination_type}: {o.object_id} "
                                              + (f"is in {inside[0]}" if inside else f"is not in a {goal.destination_type}"))
        score = (len(met), 1 if o.object_id == prefer else 0)
        if (score[0], score[1]) > (best[0], best[1]):
            best = (score[0], score[1], o, met, unmet)
    if best[2] is None:
        return GoalStatus(False, [], [f"state {transforming[0] if transforming else 'exists'}: no {goal.object_type} in the scene"])
    return GoalStatus(not best[4], best[3], best[4], best[2].object_id)
