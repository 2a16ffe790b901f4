"""The claude proposer against replayed Messages-API responses (no network, no key), and its examples.

The replies in tests/fixtures/claude_responses/ are hand-written in the API's response shape;
they test parsing, validation, retries and errors, not what a model would say.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import anthropic
import pytest

from planner.examples import examples_for, load_trajectories, triplets_from_trajectory
from planner.proposers.base import ProposerError
from planner.proposers.claude import MODEL_ENV, ClaudeProposer, sdk_http_module
from planner.types import ActionPair, FailureContext, Goal, ObjectView, PlanningContext, Triplet

FIXTURES = Path(__file__).parent / "fixtures" / "claude_responses"
hx = sdk_http_module()

ACTIONS = ["PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn", "ToggleObjectOff", "SliceObject"]
RULE = "A Coolable object placed in a closed Fridge becomes Cold."
WINE_ID = "WineBottle|-01.38|+00.76|+02.20"
FRIDGE_ID = "Fridge|-01.30|+00.01|+00.99"
WINE_PLAN = [
    ["PickupObject", "WineBottle", 0], ["OpenObject", "Fridge", 0], ["PutObject", "WineBottle", "Fridge"],
    ["CloseObject", "Fridge", 0], ["OpenObject", "Fridge", 0], ["PickupObject", "WineBottle", 0],
    ["CloseObject", "Fridge", 0], ["PutObject", "WineBottle", "DiningTable"],
]


def fixture(name: str) -> dict[str, Any]:
    return json.loads((FIXTURES / name).read_text())


def ok(name: str) -> Callable[[Any], Any]:
    return lambda request: hx.Response(200, json=fixture(name))


def ok_body(body: dict[str, Any]) -> Callable[[Any], Any]:
    return lambda request: hx.Response(200, json=body)


def status(code: int, name: str) -> Callable[[Any], Any]:
    # retry-after-ms is the SDK's first source of backoff: 1 ms keeps retry tests fast.
    return lambda request: hx.Response(code, json=fixture(name), headers={"retry-after-ms": "1"})


def read_timeout(request: Any) -> Any:
    raise hx.ReadTimeout("replayed read timeout", request=request)


class Replay:
    """A transport handler: answers request i with reply i (the last reply repeats) and records requests."""

    def __init__(self, *replies: Callable[[Any], Any]) -> None:
        self.replies = list(replies)
        self.requests: list[Any] = []

    def __call__(self, request: Any) -> Any:
        self.requests.append(request)
        reply = self.replies[min(len(self.requests), len(self.replies)) - 1]
        return reply(request)

    def bodies(self) -> list[dict[str, Any]]:
        return [json.loads(r.content) for r in self.requests]


def make(replay: Replay, **kwargs: Any) -> ClaudeProposer:
    kwargs.setdefault("max_retries", 2)
    kwargs.setdefault("timeout", 5.0)
    return ClaudeProposer(api_key="test-key", http_client=hx.Client(transport=hx.MockTransport(replay)), **kwargs)


@pytest.fixture
def context() -> PlanningContext:
    instruction = "Set a chilled bottle of wine on the table."
    return PlanningContext(
        instruction=instruction,
        objects=[
            ObjectView(WINE_ID, "WineBottle", ["Pickupable", "Coolable"], {"temperature": "RoomTemp"}, [FRIDGE_ID]),
            ObjectView(FRIDGE_ID, "Fridge", ["Openable", "Receptacle"], {"isOpen": False}),
            ObjectView("DiningTable|-02.66|+00.00|+03.21", "DiningTable", ["Receptacle"]),
        ],
        rules=[RULE],
        actions=ACTIONS,
        examples=examples_for(None, k=2, exclude_instruction=instruction),
    )


@pytest.fixture
def fast_backoff(monkeypatch: pytest.MonkeyPatch) -> None:
    # Responses without retry-after (timeouts) back off from INITIAL_RETRY_DELAY; shrink it for speed.
    from anthropic import _base_client

    monkeypatch.setattr(_base_client, "INITIAL_RETRY_DELAY", 0.001, raising=False)


# ---- a good answer ------------------------------------------------------------------------
def test_good_plan_is_parsed_into_goal_triplets_and_usage(context: PlanningContext) -> None:
    replay = Replay(ok("good_plan.json"))
    proposer = make(replay)
    proposal = proposer.propose(context)
    assert [t.to_list() for t in proposal.triplets] == WINE_PLAN
    assert proposal.goal == Goal("WineBottle", ["Cold"], "DiningTable")
    u = proposal.usage
    assert (u.calls, u.input_tokens, u.output_tokens, u.cache_read_input_tokens, u.cache_creation_input_tokens) == (1, 1250, 190, 1010, 0)
    assert proposer.usage.input_tokens == 1250 and proposer.usage.calls == 1
    assert proposal.raw["message_ids"] == ["msg_good_plan"]


def test_request_forces_the_plan_tool_and_caches_the_stable_system_prompt(context: PlanningContext) -> None:
    replay = Replay(ok("good_plan.json"))
    make(replay, model="claude-test-model").propose(context)
    body = replay.bodies()[0]
    assert body["model"] == "claude-test-model"
    assert body["tool_choice"] == {"type": "tool", "name": "submit_plan"}
    assert [t["name"] for t in body["tools"]] == ["submit_plan"]
    stable, task = body["system"]
    assert stable["cache_control"] == {"type": "ephemeral"} and "cache_control" not in task
    assert RULE in stable["text"] and "ToggleObjectOff" in stable["text"]
    assert context.examples[0]["instruction"] in stable["text"]
    assert WINE_ID in task["text"] and "Coolable" in task["text"] and "isOpen=False" in task["text"]
    assert WINE_ID not in stable["text"]  # the task part stays out of the cached prefix
    assert context.instruction in body["messages"][0]["content"]


def test_model_comes_from_the_environment_when_not_given(monkeypatch: pytest.MonkeyPatch, context: PlanningContext) -> None:
    monkeypatch.setenv(MODEL_ENV, "claude-from-env")
    replay = Replay(ok("good_plan.json"))
    make(replay).propose(context)
    assert replay.bodies()[0]["model"] == "claude-from-env"


def test_oracle_goal_is_kept_over_the_models_goal(context: PlanningContext) -> None:
    oracle = Goal("WineBottle", ["Cold"], "CounterTop")
    context.oracle_goal = oracle
    replay = Replay(ok("good_plan.json"))
    proposal = make(replay).propose(context)
    assert proposal.goal == oracle
    assert '"CounterTop"' in replay.bodies()[0]["system"][1]["text"]


# ---- malformed answers --------------------------------------------------------------------
def test_malformed_tool_json_is_fed_back_once_then_raises(context: PlanningContext) -> None:
    replay = Replay(ok("malformed_tool_json.json"))
    proposer = make(replay, max_reasks=1)
    with pytest.raises(ProposerError, match=r"malformed after 2 attempt\(s\).*not valid JSON"):
        proposer.propose(context)
    assert len(replay.requests) == 2
    feedback = replay.bodies()[1]["messages"][-1]["content"][0]
    assert feedback["type"] == "tool_result" and feedback["is_error"] is True and "not valid JSON" in feedback["content"]
    assert proposer.usage.calls == 2  # both attempts are accounted


def test_malformed_answer_recovers_when_the_reask_succeeds(context: PlanningContext) -> None:
    replay = Replay(ok("malformed_tool_json.json"), ok("good_plan.json"))
    proposal = make(replay).propose(context)
    assert [t.to_list() for t in proposal.triplets] == WINE_PLAN
    assert proposal.usage.calls == 2 and proposal.raw["attempts"] == 2


def test_triplets_of_the_wrong_shape_raise_a_clear_error(context: PlanningContext) -> None:
    replay = Replay(ok("wrong_shape.json"))
    with pytest.raises(ProposerError, match=r"triplet 0: malformed triplet 'PickupObject WineBottle'"):
        make(replay, max_reasks=0).propose(context)
    assert len(replay.requests) == 1


def test_empty_response_raises_a_clear_error_without_reasking(context: PlanningContext) -> None:
    replay = Replay(ok("empty_response.json"))
    with pytest.raises(ProposerError, match=r"no submit_plan tool call \(stop_reason='end_turn'"):
        make(replay).propose(context)
    assert len(replay.requests) == 1


# ---- hallucinations pass through, for the reasoner gate ------------------------------------
def test_unknown_object_type_is_returned_unchanged_for_the_gate(context: PlanningContext) -> None:
    proposal = make(Replay(ok("unknown_object.json"))).propose(context)
    assert [t.to_list() for t in proposal.triplets] == [["PickupObject", "Flarnbulator", 0], ["PutObject", "Flarnbulator", "DiningTable"]]


def test_action_outside_the_ontology_is_returned_unchanged_for_the_gate(context: PlanningContext) -> None:
    proposal = make(Replay(ok("unknown_action.json"))).propose(context)
    assert proposal.triplets[1] == Triplet("TeleportObject", "WineBottle", "DiningTable")
    assert "TeleportObject" not in context.actions


# ---- transport: the SDK's retries and timeouts --------------------------------------------
def test_429_then_529_then_success_is_retried_by_the_sdk(context: PlanningContext) -> None:
    replay = Replay(status(429, "error_429.json"), status(529, "error_529.json"), ok("good_plan.json"))
    proposal = make(replay, max_retries=2).propose(context)
    assert len(replay.requests) == 3
    assert [t.to_list() for t in proposal.triplets] == WINE_PLAN
    assert proposal.usage.calls == 1  # retries are the SDK's; one logical call


def test_overload_past_the_retry_budget_raises_a_clear_error(context: PlanningContext) -> None:
    replay = Replay(status(529, "error_529.json"))
    with pytest.raises(ProposerError, match=r"HTTP 529 .*Overloaded"):
        make(replay, max_retries=1).propose(context)
    assert len(replay.requests) == 2


def test_timeout_after_the_sdks_retries_raises_a_clear_error(context: PlanningContext, fast_backoff: None) -> None:
    replay = Replay(read_timeout)
    with pytest.raises(ProposerError, match=r"timed out .*2 retries") as info:
        make(replay, max_retries=2).propose(context)
    assert len(replay.requests) == 3
    assert isinstance(info.value.__cause__, anthropic.APITimeoutError)


def test_a_timeout_then_success_is_retried(context: PlanningContext, fast_backoff: None) -> None:
    replay = Replay(read_timeout, ok("good_plan.json"))
    assert len(make(replay).propose(context).triplets) == len(WINE_PLAN)
    assert len(replay.requests) == 2


# ---- key handling -------------------------------------------------------------------------
def test_no_api_key_raises_an_error_suggesting_the_symbolic_proposer(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ANTHROPIC_API_KEY", raising=False)
    with pytest.raises(ProposerError, match=r"ANTHROPIC_API_KEY is not set.*--proposer symbolic"):
        ClaudeProposer()


def test_an_injected_client_needs_no_key(monkeypatch: pytest.MonkeyPatch, context: PlanningContext) -> None:
    monkeypatch.delenv("ANTHROPIC_API_KEY", raising=False)
    replay = Replay(ok("good_plan.json"))
    client = anthropic.Anthropic(api_key="injected", http_client=hx.Client(transport=hx.MockTransport(replay)))
    assert ClaudeProposer(client=client).propose(context).triplets[0] == Triplet("PickupObject", "WineBottle")


# ---- repair, replan, rank -----------------------------------------------------------------
def test_repair_sends_the_reasoners_explanation_and_reuses_the_plan_tool(context: PlanningContext) -> None:
    replay = Replay(ok("repair_plan.json"))
    proposer = make(replay)
    explanation = "Fridge is closed; PickupObject from it requires it open"
    fixed = proposer.repair(context, Triplet("PickupObject", "WineBottle"), explanation, [Triplet("OpenObject", "Fridge")])
    assert fixed == [Triplet("OpenObject", "Fridge"), Triplet("PickupObject", "WineBottle")]
    body = replay.bodies()[0]
    assert body["tool_choice"]["name"] == "submit_plan" and explanation in body["messages"][0]["content"]
    assert proposer.usage.cache_read_input_tokens == 1010


def test_replan_names_the_unmet_conditions(context: PlanningContext) -> None:
    replay = Replay(ok("repair_plan.json"))
    extra = make(replay).replan(context, Goal("WineBottle", ["Cold"], "DiningTable"), ["Cold"], [])
    assert extra[0] == Triplet("OpenObject", "Fridge")
    assert 'unmet: ["Cold"]' in replay.bodies()[0]["messages"][0]["content"]


def _failure() -> FailureContext:
    return FailureContext(
        instruction="Set a chilled bottle of wine on the table.",
        failed=Triplet("PickupObject", "WineBottle"),
        grounded=ActionPair("PickupObject", WINE_ID),
        error_message="Target object not found within the specified visibility.",
        error_kind="not_visible",
    )


def test_rank_uses_the_rank_tool_and_returns_indices(context: PlanningContext) -> None:
    replay = Replay(ok("good_plan.json"), ok("ranking.json"))
    proposer = make(replay)
    proposer.propose(context)
    candidates = [[ActionPair("OpenObject", FRIDGE_ID)], [ActionPair("Crouch", FRIDGE_ID), ActionPair("PickupObject", WINE_ID)]]
    assert proposer.rank(_failure(), candidates) == [1, 0]
    body = replay.bodies()[1]
    assert body["tool_choice"] == {"type": "tool", "name": "submit_ranking"}
    assert "Target object not found" in body["messages"][0]["content"] and "1: [(Crouch, " in body["messages"][0]["content"]
    assert body["system"] == replay.bodies()[0]["system"]  # same cached prefix as the plan calls
    assert proposer.last_reason and "crouch" in proposer.last_reason
    assert proposer.usage.calls == 2


def test_rank_never_reuses_another_tasks_objects(context: PlanningContext) -> None:
    replay = Replay(ok("good_plan.json"), ok("ranking.json"))
    proposer = make(replay)
    context.instruction = "Put a rinsed knife in a drawer."
    proposer.propose(context)
    proposer.rank(_failure(), [[ActionPair("Crouch")], [ActionPair("LookDown")]])
    assert WINE_ID in replay.bodies()[0]["system"][1]["text"]
    assert WINE_ID not in replay.bodies()[1]["system"][1]["text"]


def test_rank_with_an_index_out_of_range_raises_a_clear_error() -> None:
    bad = fixture("ranking.json")
    bad["content"][0]["input"] = {"ranking": [5], "reason": "?"}
    with pytest.raises(ProposerError, match=r"entry 5 is not a candidate index \(0\.\.1\)"):
        make(Replay(ok_body(bad)), max_reasks=0).rank(_failure(), [[ActionPair("Crouch")], [ActionPair("LookDown")]])


# ---- worked examples ----------------------------------------------------------------------
def test_examples_never_include_the_task_being_solved() -> None:
    for traj in load_trajectories():
        folder = traj["task"].split("/")[0]
        for task_type in (None, traj["task_type"]):
            chosen = examples_for(traj["task"], k=3, task_type=task_type)
            assert len(chosen) == 3
            assert all(e["task"].split("/")[0] != folder for e in chosen), traj["task"]


def test_other_trials_of_the_same_task_are_excluded_even_from_the_whole_pool() -> None:
    trajs = load_trajectories()
    folders = [t["task"].split("/")[0] for t in trajs]
    twins = [t for t, f in zip(trajs, folders) if folders.count(f) > 1]
    assert twins  # valid_seen has tasks recorded in two trials
    for traj in twins:
        chosen = examples_for(traj["task"], k=len(trajs))
        assert len(chosen) == len(trajs) - 2
        assert all(e["task"].split("/")[0] != traj["task"].split("/")[0] for e in chosen)


def test_default_examples_exclude_a_trajectory_whose_annotation_is_the_instruction(context: PlanningContext) -> None:
    first = examples_for(None, k=1)[0]
    replay = Replay(ok("good_plan.json"))
    context.examples = []
    context.instruction = first["instruction"]
    make(replay).propose(context)
    stable = replay.bodies()[0]["system"][0]["text"]
    assert "Worked examples" in stable and f"Task: {first['instruction']}\n" not in stable


def test_examples_are_deterministic_and_follow_the_requested_type() -> None:
    key = "pick_heat_then_place_in_recep-PotatoSliced-None-SinkBasin-13/trial_T20190909_115736_122556"
    assert examples_for(key) == examples_for(key)
    typed = examples_for(key, k=3, task_type="pick_cool_then_place_in_recep")
    assert [e["task_type"] for e in typed].count("pick_cool_then_place_in_recep") == 2
    assert {e["task_type"] for e in examples_for(None, k=3)} == {
        "pick_clean_then_place_in_recep", "pick_heat_then_place_in_recep", "pick_cool_then_place_in_recep"}


def test_clean_macro_expands_into_its_low_level_triplets_and_navigation_is_dropped() -> None:
    traj = next(t for t in load_trajectories() if t["task"].startswith("pick_clean_then_place_in_recep-AppleSliced-None-DiningTable-27/"))
    plan = [t.to_list() for t in triplets_from_trajectory(traj)]
    assert plan == [
        ["PickupObject", "Knife", 0], ["SliceObject", "Apple", 0], ["PutObject", "Knife", "DiningTable"],
        ["PickupObject", "AppleSliced", 0],
        ["PutObject", "AppleSliced", "SinkBasin"], ["ToggleObjectOn", "Faucet", 0], ["ToggleObjectOff", "Faucet", 0],
        ["PickupObject", "AppleSliced", 0],
        ["PutObject", "AppleSliced", "DiningTable"],
    ]


def test_heat_and_cool_macros_expand_through_the_appliance() -> None:
    trajs = load_trajectories()
    heat = next(t for t in trajs if t["task_type"] == "pick_heat_then_place_in_recep" and "-Apple-" in t["task"])
    cool = next(t for t in trajs if t["task_type"] == "pick_cool_then_place_in_recep" and "-Apple-" in t["task"])
    heat_plan = [t.to_list() for t in triplets_from_trajectory(heat)]
    cool_plan = [t.to_list() for t in triplets_from_trajectory(cool)]
    assert ["ToggleObjectOn", "Microwave", 0] in heat_plan and ["PutObject", "Apple", "Microwave"] in heat_plan
    assert ["PutObject", "Apple", "Fridge"] in cool_plan and ["CloseObject", "Fridge", 0] in cool_plan
    assert not any(t[0] in ("GotoLocation", "HeatObject", "CoolObject") for t in heat_plan + cool_plan)
