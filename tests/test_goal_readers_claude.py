"""The claude goal reader and the plan tool's goal in the full goal language, against hand-written
Messages-API replies through the injected transport (no network, no key; not a model's answers)."""
from __future__ import annotations

from typing import Any

import pytest

from planner.goal import Goal, Held, InReceptacle, State
from planner.goal.reader import ReadFailure, parse_goal
from planner.goal.readers.claude import GOAL_TOOL_NAME, ClaudeGoalReader
from planner.goal.validate import RefusalKind
from planner.knowledge import Knowledge
from planner.proposers.claude import parse_plan
from planner.solver import default_sdt
from tests.test_claude_proposer import Replay, hx, ok_body


def reply(tool_input: dict[str, Any]) -> dict[str, Any]:
    return {"id": "msg_goal_1", "type": "message", "role": "assistant", "model": "claude-test",
            "content": [{"type": "tool_use", "id": "toolu_1", "name": GOAL_TOOL_NAME, "input": tool_input}],
            "stop_reason": "tool_use", "usage": {"input_tokens": 10, "output_tokens": 5}}


def reader(replay: Replay) -> ClaudeGoalReader:
    return ClaudeGoalReader(api_key="test-key", http_client=hx.Client(transport=hx.MockTransport(replay)), max_retries=0)


@pytest.fixture(scope="module")
def k() -> Knowledge:
    return Knowledge.of(default_sdt())


LOOK = {"objects": {"o": "Book", "l": "DeskLamp"},
        "conditions": [{"kind": "held", "object": "o"}, {"kind": "state", "object": "l", "state": "On"}]}


def test_claude_reads_a_look_goal_in_the_goal_language(k):
    replay = Replay(ok_body(reply(LOOK)))
    p = parse_goal("examine the book under the lamp", k, {"Book", "DeskLamp"}, steps=["Pick up the book."], reader=reader(replay))
    assert p.goal == Goal.build({"o": "Book", "l": "DeskLamp"}, [Held("o"), State("l", "On")])
    body = replay.bodies()[0]
    assert body["tool_choice"] == {"type": "tool", "name": GOAL_TOOL_NAME}
    text = body["messages"][0]["content"]
    assert "Pick up the book." in text and "DeskLamp" in text and "Sliced" in text  # steps, scene, SDT states


def test_claude_is_told_where_the_scenes_instances_stand(k):
    from planner.goal.scene import SceneTypes

    replay = Replay(ok_body(reply(LOOK)))
    scene = SceneTypes({"Book", "DeskLamp", "Desk", "Floor"}, {"Book": {"Desk", "Floor"}, "DeskLamp": {"Floor"}})
    parse_goal("examine the book under the lamp", k, scene, reader=reader(replay))
    text = replay.bodies()[0]["messages"][0]["content"]
    assert "Where their instances stand: Book in Desk" in text and "DeskLamp in" not in text


def test_claudes_goal_goes_through_the_same_validation(k):
    hot_book = {"objects": {"o": "Book", "r": "Desk"},
                "conditions": [{"kind": "state", "object": "o", "state": "Hot"}, {"kind": "in", "object": "o", "receptacle": "r"}]}
    p = parse_goal("put a hot book on the desk", k, reader=reader(Replay(ok_body(reply(hot_book)))))
    assert p.goal is None and p.refused.kind is RefusalKind.UNAFFORDABLE_STATE


def test_a_malformed_goal_is_fed_back_once_then_accepted(k):
    bad = {"objects": {"o": "Pencil"}, "conditions": [{"kind": "in", "object": "o", "receptacle": "r"}]}  # r undeclared
    good = {"objects": {"o1": "Pencil", "o2": "Pencil", "r": "Drawer"},
            "conditions": [{"kind": "in", "object": "o1", "receptacle": "r"}, {"kind": "in", "object": "o2", "receptacle": "r"}]}
    replay = Replay(ok_body(reply(bad)), ok_body(reply(good)))
    p = parse_goal("put two pencils in the drawer", k, reader=reader(replay))
    assert p.goal.count("Pencil") == 2
    fed_back = replay.bodies()[1]["messages"][-1]["content"][0]
    assert fed_back["is_error"] and "undeclared variable" in fed_back["content"]


def test_claude_saying_it_cannot_read_is_a_typed_failure(k):
    p = parse_goal("do the thing", k, reader=reader(Replay(ok_body(reply({"unreadable": "no object or place is named"})))))
    assert p.goal is None and p.failure is ReadFailure.NO_OBJECT and "no object or place" in p.notes[-1]


def test_the_plan_tools_goal_takes_the_full_goal_language():
    movable = {"objects": {"o": "Potato", "m": "Bowl", "r": "Fridge"},
               "conditions": [{"kind": "in", "object": "o", "receptacle": "m"}, {"kind": "in", "object": "m", "receptacle": "r"}]}
    goal, _ = parse_plan({"goal": movable, "triplets": [["PickupObject", "Potato", 0]]}, require_goal=True, allow_empty=False)
    assert goal == Goal.build({"o": "Potato", "m": "Bowl", "r": "Fridge"}, [InReceptacle("o", "m"), InReceptacle("m", "r")])
    with pytest.raises(ValueError, match="'goal': unknown goal condition kind 'under'"):
        parse_plan({"goal": {"objects": {"o": "Potato"}, "conditions": [{"kind": "under", "object": "o"}]}, "triplets": [["PickupObject", "Potato", 0]]},
                   require_goal=True, allow_empty=False)
