"""The relevant-object filter: keep only what the task needs, by SDT queries.

Relevant are the instances of the goal's object type (and of the class its pieces belong
to), of the containers, activators and tools of every rule that produces a required state,
of the destination type, plus the receptacles currently holding any of those and the held
object. The proposer sees these objects with their affordances and states, the rules
(in words and structured), and the TBox facts of their classes.
"""
from __future__ import annotations

from typing import Any, Iterable

from planner.goal import parse_goal
from planner.knowledge import Knowledge, ObjState, SceneState, innermost_parent
from planner.types import ClassView, Goal, ObjectView, PlanningContext, RuleView

_STATE_KEYS = ("isOpen", "isToggled", "isDirty", "isSliced", "isCooked", "temperature", "isPickedUp", "isVisible",
               "isInteractable", "isFilledWithLiquid", "isBroken", "openness")


def relevant_types(goal: Goal, knowledge: Knowledge) -> set[str]:
    """Classes the task involves, derived from the goal and the rules that produce its states."""
    types = {goal.object_type}
    piece = knowledge.slices_into(goal.object_type)
    if piece:
        types.add(piece)
    if goal.destination_type:
        types.add(goal.destination_type)
    for rule in rules_for_goal(goal, knowledge):
        types.update(rule.placed_in)
        types.update(rule.activated_by)
        types.update(rule.tools)
        types.update(rule.container_placed_in)
    return types


def rules_for_goal(goal: Goal, knowledge: Knowledge):  # type: ignore[no-untyped-def]
    """Rules producing a goal state for the object or its pieces, best priority first."""
    piece = knowledge.slices_into(goal.object_type)
    out = []
    for s in goal.states:
        for r in knowledge.rules_producing(s):
            if (knowledge.rule_applies(r, goal.object_type) or (piece and knowledge.rule_applies(r, piece))) and r not in out:
                out.append(r)
    return out


def object_view(o: ObjState, knowledge: Knowledge, scene: SceneState) -> ObjectView:
    states: dict[str, Any] = {k: o.props[k] for k in _STATE_KEYS if k in o.props}
    if o.distance != float("inf"):
        states["distance"] = round(o.distance, 2)
    if o.pos is not None:
        states["height"] = round(o.pos[1], 2)
    if o.contains:
        states["contains"] = sorted(o.contains)
    if o.slice_of:
        states["sliceOf"] = o.slice_of
    if o.controls:
        states["controls"] = sorted(o.controls)
    inner = innermost_parent(scene, o.object_id, knowledge)
    location = ([inner] if inner else []) + [p for p in scene.parents_of(o.object_id) if p != inner]
    return ObjectView(o.object_id, o.object_type, sorted(knowledge.affords(o.object_type)), states, location,
                      knowledge.classes().get(o.object_type, ""))


def class_view(cls: str, knowledge: Knowledge, relevant: Iterable[str], rules: Iterable[Any] = ()) -> ClassView:
    rel = sorted(relevant)
    return ClassView(
        name=cls,
        affordances=sorted(knowledge.affords(cls)),
        superclasses=sorted(s for s in knowledge.supers(cls) if s not in ("ThorObject",)),
        slices_into=knowledge.slices_into(cls),
        accepts=[c for c in rel if knowledge.accepts(cls, c)],
        rules=[r.name for r in rules if r.applies_to and knowledge.rule_applies(r, cls)],
        description=knowledge.classes().get(cls, ""),
    )


def build_context(sdt: Any, instruction: str, scene: SceneState | None = None, oracle_goal: Goal | None = None,
                  parsed_goal: Goal | None = None, examples: list[dict[str, Any]] | None = None, *,
                  views: bool = True) -> PlanningContext:
    """Build the PlanningContext of a task from the SDT's current state.

    The goal that selects objects is the oracle goal when given (the instruction is then not read), else the
    instruction's parse. ``views=False`` leaves out the scene views (objects, rules, classes: what a language
    model's prompt shows), for a proposer that plans from the SDT itself (see ``Proposer.reads_scene_views``).
    """
    knowledge = Knowledge.of(sdt)
    scene = scene if scene is not None else SceneState.read(sdt)
    if parsed_goal is None and oracle_goal is None:  # a given goal is not read from the words
        parsed_goal = parse_goal(instruction, knowledge, scene.goal_scene()).goal
    goal = oracle_goal or parsed_goal
    if not views:
        return PlanningContext(instruction=instruction, actions=knowledge.high_level_actions(), examples=list(examples or []),
                               oracle_goal=oracle_goal, holding=scene.agent.holds, parsed_goal=parsed_goal,
                               planner=_planner_for(sdt))
    types = relevant_types(goal, knowledge) if goal else set()
    rules = rules_for_goal(goal, knowledge) if goal else []
    ids: list[str] = [o.object_id for t in sorted(types) for o in scene.of_type(t)]
    if scene.agent.holds and scene.agent.holds not in ids:
        ids.append(scene.agent.holds)
    if goal:  # pieces of any source instance are relevant too
        for o in scene.of_type(goal.object_type):
            ids += [p.object_id for p in scene.pieces_of(o.object_id) if p.object_id not in ids]
    for oid in list(ids):  # the receptacles holding them (where to look, what to open)
        inner = innermost_parent(scene, oid, knowledge)
        if inner and inner not in ids:
            ids.append(inner)
    objects = [object_view(scene.objects[i], knowledge, scene) for i in ids if i in scene.objects]
    all_types = sorted({o.object_type for o in objects} | types)
    return PlanningContext(
        instruction=instruction,
        objects=objects,
        rules=[r.text() for r in rules],
        actions=knowledge.high_level_actions(),
        examples=list(examples or []),
        oracle_goal=oracle_goal,
        holding=scene.agent.holds,
        parsed_goal=parsed_goal,
        rule_views=[RuleView(r.name, list(r.produces), list(r.applies_to), list(r.placed_in), list(r.activated_by),
                             r.activator_relation, r.requires_closed, list(r.tools), r.priority, r.text(),
                             list(r.container_placed_in)) for r in rules],
        classes={c: class_view(c, knowledge, all_types, rules) for c in all_types},
        planner=_planner_for(sdt),
    )


def _planner_for(sdt: Any) -> Any:
    """A search planner over the SDT's current scene (None for a SPARQL source that holds no scene ABox)."""
    if not callable(getattr(sdt, "scene", None)):
        return None
    from planner.model.planner import SearchPlanner

    return SearchPlanner(sdt)
