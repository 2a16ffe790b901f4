"""After the last triplet: compare the SDT state with the goal; ask for more triplets for what is unmet.

The check is generic: each goal state is tested through its ``sdt:stateProperty`` /
``sdt:stateValue`` from the ontology, the destination by ``sdt:inReceptacle`` an instance of
the destination type, and a transforming state (Sliced) by the existence of pieces of the
object's ``sdt:slicesInto`` class, on which the other states are then tested.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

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


def goal_candidates(goal: Goal, scene: SceneState, knowledge: Knowledge) -> list[ObjState]:
    """The instances the goal is judged on: pieces of the object once it must be (and is) in pieces, else the object."""
    piece_cls = knowledge.slices_into(goal.object_type)
    pieces = scene.of_type(piece_cls) if (_transform_states(goal, knowledge) and piece_cls) else []
    return pieces or scene.of_type(goal.object_type)


def states_holding(o: ObjState, states: Sequence[str], knowledge: Knowledge) -> set[str]:
    """Which of ``states`` hold for ``o`` now (through their stateProperty/stateValue)."""
    sem = knowledge.state_semantics()
    out = set()
    for s in states:
        st = sem.get(s)
        if st is not None and o.props.get(st.prop, False if isinstance(st.value, bool) else None) == st.value:
            out.add(s)
    return out


def overriding_rule(o: ObjState, state: str, scene: SceneState, knowledge: Knowledge) -> tuple[str, str] | None:
    """(container, state) when ``o`` sits in a container whose always-active rule sets the same property otherwise.

    E.g. an apple heated and then put into a fridge: the fridge's rule makes it Cold, so
    "Hot" can only have held before (ALFRED's heat-then-place tasks ask exactly that).
    """
    sem = knowledge.state_semantics()
    st = sem.get(state)
    if st is None:
        return None
    for p in o.parents:
        po = scene.objects.get(p)
        if po is None:
            continue
        for r in knowledge.rules():
            if r.activated_by or not any(knowledge.is_a(po.object_type, c) for c in r.placed_in):
                continue
            if not knowledge.rule_applies(r, o.object_type):
                continue
            for s2 in r.produces:
                other = sem.get(s2)
                if s2 != state and other is not None and other.prop == st.prop and other.value != st.value:
                    return p, s2
    return None


def check_goal(goal: Goal, scene: SceneState, knowledge: Knowledge, prefer: str | None = None,
               reached: Mapping[str, Iterable[str]] | None = None) -> GoalStatus:
    """Which goal conditions hold now, judged on the instance that meets most of them.

    ``reached`` (objectId → goal states seen to hold earlier in the episode) lets a state count
    when it held before and the object's container now overrides it by an always-active rule.
    """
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
            if not ok and st is not None and reached and s in set(reached.get(o.object_id, ())):
                over = overriding_rule(o, s, scene, knowledge)
                if over is not None:
                    met.append(f"state {s}: {o.object_id} was {s} before {over[0]} made it {over[1]}")
                    continue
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
