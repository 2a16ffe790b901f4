"""``claude``: goal reading by Claude through forced tool use (``submit_goal``), in the full goal language.

The prompt gives the instruction, the step instructions when there are any, the scene's types (and
where their instances stand, when the scene says) and the SDT's state names; the answer is parsed by :func:`planner.proposers.claude.parse_goal` (a
malformed answer is fed back once, as for plans) and then, like every reader's, validated by
:func:`planner.goal.validate.validate_goal` in :func:`planner.goal.reader.parse_goal`. Network,
key and SDK errors surface as :class:`planner.proposers.base.ProposerError`.
"""
from __future__ import annotations

import json
from typing import Any, Iterable, Sequence

from planner.goal.reader import GoalParse, ReadFailure
from planner.goal.scene import placements_of

GOAL_TOOL_NAME = "submit_goal"


def goal_tool() -> dict[str, Any]:
    """The tool schema: the goal language's objects and conditions, or ``unreadable`` with the reason."""
    from planner.prompts import GOAL_LANGUAGE_PROPERTIES

    return {
        "name": GOAL_TOOL_NAME,
        "description": "Submit the goal of the instruction in the goal language, or say why it cannot be read.",
        "input_schema": {
            "type": "object",
            "properties": {
                **GOAL_LANGUAGE_PROPERTIES,
                "unreadable": {"type": ["string", "null"],
                               "description": "null, or what in the instruction could not be understood"},
            },
        },
    }


SYSTEM = """\
You read a household robot's task into a goal for its planner. A goal is a set of typed object \
variables (distinct variables are distinct objects) and conditions that must all hold at the end:
- {"kind": "state", "object": v, "state": S}: v is in state S (one of the SDT states listed below);
- {"kind": "in", "object": v, "receptacle": r}: v is in or on r;
- {"kind": "held", "object": v}: the robot holds v;
- {"kind": "near", "object": v}: the robot is at v, so v is in view.
"Put two pencils in a drawer": objects {"o1": "Pencil", "o2": "Pencil", "r": "Drawer"}, both in r. \
"Examine the book under the lamp": the book held, the lamp On and near. "Put a spoon in a bowl and the bowl \
on the table": spoon in bowl, bowl in table. A sliced object is the whole type with state Sliced. \
Use only AI2-THOR type names; prefer the types present in the scene. Always answer with the tool."""


class ClaudeGoalReader:
    """Read goals with Claude; ``client``/``http_client``/``api_key`` as for the claude proposer."""

    name = "claude"

    def __init__(self, **kwargs: Any) -> None:
        from planner.proposers.claude import ClaudeProposer

        self.proposer = ClaudeProposer(**kwargs)
        self.last_raw: dict[str, Any] | None = None

    def read(self, instruction: str, knowledge: Any, scene_types: Iterable[str] | None = None,
             steps: Sequence[str] = ()) -> GoalParse:
        from planner.proposers.claude import parse_goal

        states = sorted(knowledge.state_semantics())
        parts = [f"Instruction: {instruction}"]
        if steps:
            parts.append("Step instructions:\n" + "\n".join(f"- {s}" for s in steps))
        if scene_types is not None:
            parts.append("Types in the scene: " + ", ".join(sorted(scene_types)))
            placed = placements_of(scene_types)
            if placed:  # "the knife from the counter" is the one on the counter
                everywhere = frozenset.intersection(*placed.values())  # what holds everything (the floor) tells nothing
                parts.append("Where their instances stand: " + "; ".join(
                    f"{t} in {', '.join(sorted(rs - everywhere))}" for t, rs in sorted(placed.items()) if rs - everywhere))
        parts.append("SDT states: " + ", ".join(states))
        parts.append(f"Give the goal with {GOAL_TOOL_NAME}.")
        system = [{"type": "text", "text": SYSTEM, "cache_control": {"type": "ephemeral"}}]

        def parse(x: Any) -> Any:
            data = x if isinstance(x, dict) else json.loads(str(x))
            if data.get("unreadable"):
                return str(data["unreadable"])
            return parse_goal(data)

        result, _, raw = self.proposer._ask(system, "\n\n".join(parts), goal_tool(), parse)
        self.last_raw = raw
        if isinstance(result, str):
            return GoalParse(None, [], [f"Claude could not read the instruction: {result}"], failure=ReadFailure.NO_OBJECT)
        return GoalParse(result, [], [f"read by {raw.get('model')}"])
