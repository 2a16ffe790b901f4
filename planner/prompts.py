"""Prompt text and tool schemas for LLM proposers (the paper's triplet prompt and failure query).

The system prompt has two parts: a *stable* part (instructions, high-level actions, rules,
worked examples) that is the same across the calls of an episode and across most episodes,
so it can be cached, and a *task* part (the filtered SDT objects, what the robot holds, a
given goal) that follows it.
"""
from __future__ import annotations

import json
from typing import Any, Sequence

from planner.examples import format_examples
from planner.types import ActionPair, FailureContext, Goal, ObjectView, PlanningContext, Triplet

PLAN_TOOL_NAME = "submit_plan"
RANK_TOOL_NAME = "submit_ranking"

INSTRUCTIONS = """\
You are the task planner of a household robot in AI2-THOR. A Semantic Digital Twin (SDT), a \
knowledge graph of the scene, tells you which objects exist, what each affords, their states, \
and the rules of the world. You propose plans; a symbolic reasoner checks every step against \
the SDT before the robot executes it, and tells you why a step was refused.

Plans are lists of Action-Triplets [Action, Object1, Object2 or 0]:
- Action is one of the high-level actions listed below.
- Object1 is an object type from the scene (e.g. "Apple") or an objectId from the object list.
- Object2 is the receptacle for PutObject (Object1 is then the held object), otherwise 0.
- Navigation is automatic: never emit GotoLocation or movement steps.
- The robot holds one object at a time.
- Follow the rules listed below: they say which container or appliance produces a state, what \
must be open, closed or switched on, and which tool a change needs. After a state change, take \
the object out again if it must end elsewhere.
- A sliced piece has its own type, <Type>Sliced (e.g. "AppleSliced").

Also state the goal condition: the object type the task is about, the SDT states it must end in \
(e.g. Hot, Cold, Clean, Sliced), and the receptacle type it must end in or on (null if none).

Always answer by calling the tool you are given; do not answer in prose."""


def _bullets(lines: Sequence[str]) -> str:
    return "\n".join(f"- {line}" for line in lines) if lines else "- (none given)"


def render_stable(context: PlanningContext) -> str:
    """Instructions, actions, rules and worked examples: the cacheable prefix."""
    parts = [
        INSTRUCTIONS,
        "High-level actions (the only valid Action values):\n" + _bullets(context.actions),
        "Rules of this world, from the SDT ontology:\n" + _bullets(context.rules),
    ]
    if context.examples:
        parts.append("Worked examples (other tasks, other scenes):\n\n" + format_examples(context.examples))
    return "\n\n".join(parts)


def _state_text(states: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(states.items())) or "-"


def render_object(obj: ObjectView) -> str:
    loc = ", ".join(obj.location) if obj.location else "-"
    line = (
        f"{obj.object_type} (id {obj.object_id}); affords: {', '.join(obj.affordances) or '-'}; "
        f"states: {_state_text(obj.states)}; in/on: {loc}"
    )
    return line + (f"; {obj.description}" if obj.description else "")


def render_task(context: PlanningContext) -> str:
    """The task-specific part of the system prompt: objects, holding, a given goal."""
    parts = ["Task-relevant objects in the scene (from the SDT):\n" + _bullets([render_object(o) for o in context.objects])]
    parts.append(f"The robot holds: {context.holding or 'nothing'}.")
    if context.oracle_goal is not None:
        parts.append("The goal condition is given: " + json.dumps(context.oracle_goal.to_dict()))
    return "\n\n".join(parts)


def _triplet_list(triplets: Sequence[Triplet]) -> str:
    return json.dumps([t.to_list() for t in triplets]) if triplets else "[]"


def propose_message(context: PlanningContext) -> str:
    return f"Task: {context.instruction}\nGive the goal condition and the Action-Triplets that achieve it, with {PLAN_TOOL_NAME}."


def repair_message(context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> str:
    return (
        f"Task: {context.instruction}\n"
        f"Executed so far: {_triplet_list(done)}\n"
        f"The reasoner refused the next step {json.dumps(rejected.to_list())}: {explanation}\n"
        f"Give the triplets to run instead of it (they may first fix what the reasoner names), "
        f"with {PLAN_TOOL_NAME}; restate the goal."
    )


def replan_message(context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> str:
    return (
        f"Task: {context.instruction}\n"
        f"Goal: {json.dumps(goal.to_dict())}\n"
        f"Executed: {_triplet_list(done)}\n"
        f"After the plan, these goal conditions are unmet: {json.dumps(list(unmet))}\n"
        f"Give the additional triplets that satisfy them from the current state, with {PLAN_TOOL_NAME}; restate the goal."
    )


def _pairs(seq: Sequence[ActionPair]) -> str:
    return "[" + ", ".join(f"({p.action}, {p.object_id or 0}{', ' + p.target_id if p.target_id else ''})" for p in seq) + "]"


def rank_message(failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> str:
    """The paper's failure query: the error, the facts, what was tried, and the numbered candidates."""
    lines = [
        f"Task: {failure.instruction}",
        f'Agent got an Error: "{failure.error_message}" (kind: {failure.error_kind}) during '
        f"{json.dumps(failure.failed.to_list())}, grounded as {_pairs([failure.grounded])}.",
    ]
    if failure.facts:
        lines.append("SDT facts about the objects concerned:\n" + _bullets(failure.facts))
    if failure.tried:
        lines.append("Already tried here (do not repeat):\n" + _bullets([_pairs(t) for t in failure.tried]))
    if failure.feedback:
        lines.append("What happened to earlier attempts:\n" + _bullets(failure.feedback))
    lines.append("Candidate recovery action sequences:\n" + "\n".join(f"{i}: {_pairs(c)}" for i, c in enumerate(candidates)))
    lines.append(f"Rank the candidates by index, most likely to fix the failure first, with {RANK_TOOL_NAME}.")
    return "\n\n".join(lines)


GOAL_LANGUAGE_PROPERTIES: dict[str, Any] = {
    "objects": {"type": "object", "additionalProperties": {"type": "string"},
                "description": "variable name -> AI2-THOR type; distinct variables are distinct objects, "
                               "e.g. {\"o1\": \"Pencil\", \"o2\": \"Pencil\", \"r\": \"Drawer\"}"},
    "conditions": {"type": "array", "description": "all must hold at the end; near: the robot is at the object (a lamp in view)",
                   "items": {"type": "object", "properties": {
                       "kind": {"type": "string", "enum": ["state", "in", "held", "near"]},
                       "object": {"type": "string", "description": "a variable of objects"},
                       "state": {"type": "string", "description": "for kind=state: an SDT state, e.g. Cold, Sliced, On"},
                       "receptacle": {"type": "string", "description": "for kind=in: the variable it is in or on"}},
                       "required": ["kind", "object"]}},
}

_SLOT = {"anyOf": [{"type": "string"}, {"type": "integer", "enum": [0]}]}

PLAN_TOOL: dict[str, Any] = {
    "name": PLAN_TOOL_NAME,
    "description": "Submit the goal condition and the Action-Triplet plan.",
    "input_schema": {
        "type": "object",
        "properties": {
            "goal": {
                "type": "object",
                "description": "Either the one-object form (object_type, states, destination_type) or the full goal "
                               "language (objects + conditions) for counts, a lamp to switch on, or a container on a receptacle.",
                "properties": {
                    "object_type": {"type": "string", "description": "AI2-THOR type the task is about, e.g. WineBottle"},
                    "states": {"type": "array", "items": {"type": "string"}, "description": "required states, e.g. [\"Cold\"]"},
                    "destination_type": {"type": ["string", "null"], "description": "receptacle type it must end in, or null"},
                    **GOAL_LANGUAGE_PROPERTIES,
                },
            },
            "triplets": {
                "type": "array",
                "description": "[[Action, Object1, Object2 or 0], ...] in execution order",
                "items": {"type": "array", "minItems": 3, "maxItems": 3, "items": _SLOT},
            },
        },
        "required": ["goal", "triplets"],
    },
}

RANK_TOOL: dict[str, Any] = {
    "name": RANK_TOOL_NAME,
    "description": "Submit the candidate indices, best first, and why.",
    "input_schema": {
        "type": "object",
        "properties": {
            "ranking": {"type": "array", "items": {"type": "integer", "minimum": 0}},
            "reason": {"type": "string"},
        },
        "required": ["ranking", "reason"],
    },
}
