"""The whole loop with the claude proposer on replayed Messages-API responses (no network, no key).

The replies are hand-written in the API's response shape: they test that whatever the model says,
the episode ends valid or with a clear error, and that a hallucinated triplet is stopped by the
reasoner gate — never executed — rather than by luck. They are not model output.
"""
from __future__ import annotations

import json
from typing import Any

import pytest

from planner.proposers.base import ProposerError
from planner.proposers.claude import ClaudeProposer, sdk_http_module
from planner.solver import solve
from sim.alfred import iter_paper_tasks

hx = sdk_http_module()
WINE_TASK = next(t for t in iter_paper_tasks() if t.paper_task_id == 9)  # FloorPlan17, wine bottle

GOOD = [
    ["PickupObject", "WineBottle", 0], ["OpenObject", "Fridge", 0], ["PutObject", "WineBottle", "Fridge"],
    ["CloseObject", "Fridge", 0], ["OpenObject", "Fridge", 0], ["PickupObject", "WineBottle", 0],
    ["CloseObject", "Fridge", 0], ["PutObject", "WineBottle", "DiningTable"],
]
HALLUCINATED = [
    ["PickupObject", "Fridge", 0],           # a real object that cannot be picked up: C_a refuses it
    ["PickupObject", "Flarnbulator", 0],     # no such object type anywhere
    ["TeleportObject", "WineBottle", 0],     # an action the ontology does not have
]


def _message(tool: str, payload: dict[str, Any], n: int) -> dict[str, Any]:
    return {
        "id": f"msg_{n}", "type": "message", "role": "assistant", "model": "claude-replay",
        "content": [{"type": "tool_use", "id": f"toolu_{n}", "name": tool, "input": payload}],
        "stop_reason": "tool_use", "stop_sequence": None,
        "usage": {"input_tokens": 100, "output_tokens": 20, "cache_read_input_tokens": 0, "cache_creation_input_tokens": 0},
    }


class Model:
    """Answers the plan tool with ``plans`` in turn (the last repeats) and the ranking tool with index 0."""

    def __init__(self, *plans: list[list[Any]]) -> None:
        self.plans = list(plans)
        self.requests: list[dict[str, Any]] = []

    def __call__(self, request: Any) -> Any:
        body = json.loads(request.content)
        self.requests.append(body)
        tool = body["tool_choice"]["name"]
        n = len(self.requests)
        if tool == "submit_plan":
            plan = self.plans[min(sum(r["tool_choice"]["name"] == "submit_plan" for r in self.requests), len(self.plans)) - 1]
            goal = {"object_type": "WineBottle", "states": ["Cold"], "destination_type": "DiningTable"}
            return hx.Response(200, json=_message(tool, {"goal": goal, "triplets": plan}, n))
        return hx.Response(200, json=_message(tool, {"ranking": [0], "reason": "replayed"}, n))


def _proposer(model: Any) -> ClaudeProposer:
    return ClaudeProposer(api_key="test-key", http_client=hx.Client(transport=hx.MockTransport(model)), max_retries=0, timeout=5.0)


def test_hallucinated_triplets_are_refused_by_the_gate_and_never_executed() -> None:
    model = Model(HALLUCINATED + GOOD, [])  # later calls (repairs) propose nothing new
    ep = solve(WINE_TASK.task, proposer=_proposer(model), ann=WINE_TASK.repeat_idx, goal="oracle")
    steps = ep.to_dict()["steps"]
    bad = [s for s in steps if s.get("proposed") in HALLUCINATED]
    assert len(bad) == len(HALLUCINATED)
    assert all(not s.get("executed") for s in bad)
    assert not [s for s in steps if s.get("validated") is False and s.get("executed")]
    assert ep.success  # the valid rest of the plan still reaches the goal
    d = ep.to_dict()
    assert d["usage"]["calls"] == len(model.requests) and d["usage"]["input_tokens"] == 100 * len(model.requests)


def test_a_valid_plan_from_the_model_runs_to_the_goal() -> None:
    model = Model(GOOD)
    ep = solve(WINE_TASK.task, proposer=_proposer(model), ann=WINE_TASK.repeat_idx, goal="oracle")
    assert ep.success and ep.to_dict()["rejections"] == 0


def test_garbage_from_the_model_ends_in_a_clear_error_not_a_crash() -> None:
    def garbage(request: Any) -> Any:
        body = {"id": "m", "type": "message", "role": "assistant", "model": "x", "content": [],
                "stop_reason": "end_turn", "stop_sequence": None, "usage": {"input_tokens": 1, "output_tokens": 0}}
        return hx.Response(200, json=body)

    try:
        ep = solve(WINE_TASK.task, proposer=_proposer(garbage), ann=WINE_TASK.repeat_idx, goal="oracle")
    except ProposerError as exc:  # a clear error is acceptable …
        assert "empty" in str(exc).lower() or "tool" in str(exc).lower()
        return
    d = ep.to_dict()  # … and so is an episode that records the proposer's failure
    assert not ep.success and d["error"] and "proposer" in d["error"].lower()
    assert not [s for s in d["steps"] if s.get("executed")]


@pytest.mark.parametrize("code", [429, 529])
def test_overloaded_api_is_retried_by_the_sdk_then_the_episode_succeeds(code: int, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    good = Model(GOOD)

    def flaky(request: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 1:
            return hx.Response(code, json={"type": "error", "error": {"type": "overloaded_error", "message": "busy"}},
                               headers={"retry-after-ms": "1"})
        return good(request)

    prop = ClaudeProposer(api_key="test-key", http_client=hx.Client(transport=hx.MockTransport(flaky)), max_retries=2, timeout=5.0)
    ep = solve(WINE_TASK.task, proposer=prop, ann=WINE_TASK.repeat_idx, goal="oracle")
    assert ep.success and calls["n"] == len(good.requests) + 1
