"""ALFRED's ``pddl_params`` → :class:`~planner.goal.language.Goal`, for all seven task types.

The structure of each task type is ALFRED's (how many objects, which of them is held, which
receptacle is movable); the state a type asks for is read from the type's own words through
the ontology's state labels, so "heat" means whatever state the ontology labels so.

>>> from planner.goal.oracle import goal_structure
>>> print(goal_structure("pick_two_obj_and_place", {"object_target": "CD", "parent_target": "Drawer"}, []))
∃ o1:CD, o2:CD, r:Drawer . in(o1, r) ∧ in(o2, r)
>>> print(goal_structure("look_at_obj_in_light", {"object_target": "Book", "toggle_target": "DeskLamp"}, [], light_state="On"))
∃ o:Book, l:DeskLamp . held(o) ∧ On(l) ∧ near(l)
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

from planner.goal.language import Condition, Goal, GoalError, Held, InReceptacle, Near, ObjectVar, State

TASK_TYPES = ("pick_and_place_simple", "pick_clean_then_place_in_recep", "pick_heat_then_place_in_recep",
              "pick_cool_then_place_in_recep", "pick_two_obj_and_place", "look_at_obj_in_light",
              "pick_and_place_with_movable_recep")


def goal_structure(task_type: str, pddl_params: Mapping[str, Any], states: Sequence[str], *, light_state: str | None = None,
                   sliced_state: str | None = None) -> Goal:
    """The goal of one ALFRED task type, with ``states`` required of the target object."""
    obj = str(pddl_params.get("object_target") or "")
    parent = str(pddl_params.get("parent_target") or "") or None
    if not obj:
        raise GoalError(f"pddl_params has no object_target: {dict(pddl_params)!r}")
    st = list(dict.fromkeys([*states, *([sliced_state] if pddl_params.get("object_sliced") and sliced_state else [])]))
    variables: list[ObjectVar]
    conds: list[Condition]
    if task_type == "pick_two_obj_and_place":
        variables = [ObjectVar("o1", obj), ObjectVar("o2", obj), ObjectVar("r", parent or "")]
        conds = [*(State(v, s) for v in ("o1", "o2") for s in st), InReceptacle("o1", "r"), InReceptacle("o2", "r")]
    elif task_type == "look_at_obj_in_light":
        lamp = str(pddl_params.get("toggle_target") or "")
        if not lamp or not light_state:
            raise GoalError("look_at_obj_in_light needs toggle_target and the ontology's 'on' state")
        variables = [ObjectVar("o", obj), ObjectVar("l", lamp)]
        conds = [*(State("o", s) for s in st), Held("o"), State("l", light_state), Near("l")]  # ALFRED: the lamp in view
    elif task_type == "pick_and_place_with_movable_recep":
        mrecep = str(pddl_params.get("mrecep_target") or "")
        if not mrecep or not parent:
            raise GoalError("pick_and_place_with_movable_recep needs mrecep_target and parent_target")
        variables = [ObjectVar("o", obj), ObjectVar("m", mrecep), ObjectVar("r", parent)]
        conds = [*(State("o", s) for s in st), InReceptacle("o", "m"), InReceptacle("m", "r")]
    elif task_type in TASK_TYPES:
        variables = [ObjectVar("o", obj)] + ([ObjectVar("r", parent)] if parent else [])
        conds = [*(State("o", s) for s in st)] + ([InReceptacle("o", "r")] if parent else [])
    else:
        raise GoalError(f"unknown ALFRED task type {task_type!r}; known: {', '.join(TASK_TYPES)}")
    if any(not v.type for v in variables):
        raise GoalError(f"{task_type} needs parent_target: {dict(pddl_params)!r}")
    return Goal(variables=variables, conditions=conds)


def goal_from_pddl(pddl_params: Mapping[str, Any], task_type: str, knowledge: Any) -> Goal:
    """The oracle goal of an ALFRED task: its structure, and the state named in its task type's words."""
    from planner.goal.reader import Lexicon, transform_state
    from sim.alfred.ids import thor_type

    # ALFRED 2.1.0 type names that 5.0.0 renamed (Glassbottle → Bottle), as its goal check reads them
    pddl_params = {k: thor_type(v) if k.endswith("_target") and isinstance(v, str) and v else v for k, v in pddl_params.items()}
    lex = Lexicon.of(knowledge)
    words = task_type.replace("_", " ")
    states: list[str] = []
    if task_type != "look_at_obj_in_light":  # "light" names the lamp, not a state of the object
        for m in lex.mentions(words):
            if m.kind == "state" and m.names[0] not in states:
                states.append(m.names[0])
    obj = str(pddl_params.get("object_target") or "")
    sliced = transform_state(knowledge, obj) if pddl_params.get("object_sliced") else None
    on = knowledge.state_named("isToggled", True)
    return goal_structure(task_type, pddl_params, states, light_state=on, sliced_state=sliced)
