"""``claude``: a proposer and ranker backed by the Anthropic Messages API.

Structured output goes through forced tool use: plans (propose, repair, replan) through
:data:`planner.prompts.PLAN_TOOL`, rankings through :data:`planner.prompts.RANK_TOOL`. The
proposer only checks that the answer is *well formed*; an unknown object type or an action
outside the ontology passes through unchanged, for the reasoner gate to stop.

Without a key it fails fast::

    >>> import os; saved = os.environ.pop("ANTHROPIC_API_KEY", None)
    >>> try:
    ...     ClaudeProposer()
    ... except ProposerError as e:
    ...     print("--proposer symbolic" in str(e))
    True
    >>> if saved is not None: os.environ["ANTHROPIC_API_KEY"] = saved
"""
from __future__ import annotations

import json
import os
from dataclasses import replace
from types import ModuleType
from typing import Any, Callable, Sequence, TypeVar

import anthropic

from planner import prompts
from planner.examples import examples_for
from planner.proposers.base import Proposer, ProposerError
from planner.types import ActionPair, FailureContext, Goal, PlanningContext, PlanProposal, Triplet, Usage

DEFAULT_MODEL = "claude-sonnet-4-6"
MODEL_ENV = "SDT_CLAUDE_MODEL"
KEY_ENV = "ANTHROPIC_API_KEY"

T = TypeVar("T")


def sdk_http_module() -> ModuleType:
    """The HTTP library the installed anthropic SDK is built on (``httpx``, or ``httpx2`` in newer SDKs).

    An injected ``http_client`` or test transport must come from this module.
    """
    from anthropic import _base_client

    return getattr(_base_client, "httpx2", None) or getattr(_base_client, "httpx")


def _usage_of(message: Any) -> Usage:
    u = getattr(message, "usage", None)
    if u is None:
        return Usage(calls=1)
    return Usage(
        calls=1,
        input_tokens=int(getattr(u, "input_tokens", 0) or 0),
        output_tokens=int(getattr(u, "output_tokens", 0) or 0),
        cache_read_input_tokens=int(getattr(u, "cache_read_input_tokens", 0) or 0),
        cache_creation_input_tokens=int(getattr(u, "cache_creation_input_tokens", 0) or 0),
    )


def _as_object(value: Any, what: str) -> dict[str, Any]:
    if isinstance(value, str):  # a tool input that arrived as JSON text rather than an object
        try:
            value = json.loads(value)
        except json.JSONDecodeError as e:
            raise ValueError(f"{what} is not valid JSON ({e.msg} at position {e.pos})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{what} must be a JSON object, got {type(value).__name__}")
    return value


def parse_goal(value: Any) -> Goal:
    """Check and convert the tool's ``goal`` object; ValueError says what is wrong.

    Either the full goal language (``objects``: variable → SDT class, ``conditions``: a list of
    ``{"kind": "state"|"in"|"held", ...}``) or the one-object form (``object_type``, ``states``,
    ``destination_type``):

    >>> print(parse_goal({"objects": {"o": "Book", "l": "DeskLamp"},
    ...                   "conditions": [{"kind": "held", "object": "o"}, {"kind": "state", "object": "l", "state": "On"}]}))
    ∃ o:Book, l:DeskLamp . held(o) ∧ On(l)
    """
    from planner.goal.language import GoalError

    g = _as_object(value, "'goal'")
    if g.get("objects") is not None or g.get("conditions") is not None:
        try:
            return Goal.from_dict({"objects": g.get("objects"), "conditions": g.get("conditions")})
        except GoalError as e:
            raise ValueError(f"'goal': {e}") from None
    obj = g.get("object_type")
    if not isinstance(obj, str) or not obj.strip():
        raise ValueError("'goal.object_type' must be a non-empty string, e.g. \"WineBottle\" (or give 'objects' and 'conditions')")
    states = g.get("states") or []
    if not isinstance(states, list) or not all(isinstance(s, str) and s.strip() for s in states):
        raise ValueError("'goal.states' must be a list of state names, e.g. [\"Cold\"]")
    dest = g.get("destination_type")
    if dest in (None, 0, "", "0", "null", "None", "none"):
        dest = None
    elif not isinstance(dest, str):
        raise ValueError("'goal.destination_type' must be a receptacle type name or null")
    try:
        return Goal(object_type=obj.strip(), states=[s.strip() for s in states], destination_type=dest.strip() if dest else None)
    except GoalError as e:
        raise ValueError(f"'goal': {e}") from None


def parse_plan(tool_input: Any, *, require_goal: bool, allow_empty: bool) -> tuple[Goal | None, list[Triplet]]:
    """Check and convert a ``submit_plan`` input into (goal, triplets); ValueError says what is wrong.

    >>> parse_plan({"goal": {"object_type": "Apple", "states": [], "destination_type": "Fridge"},
    ...             "triplets": [["OpenObject", "Fridge", 0]]}, require_goal=True, allow_empty=False)[1]
    [Triplet(action='OpenObject', object='Fridge', target=None)]
    """
    data = _as_object(tool_input, "the tool input")
    raw = data.get("triplets")
    if isinstance(raw, str):  # nested arrays sent as a JSON string
        try:
            raw = json.loads(raw)
        except json.JSONDecodeError as e:
            raise ValueError(f"'triplets' is not valid JSON ({e.msg} at position {e.pos})") from None
    if not isinstance(raw, list):
        raise ValueError("'triplets' must be a list of [Action, Object1, Object2 or 0]")
    triplets: list[Triplet] = []
    for i, item in enumerate(raw):
        try:
            triplets.append(Triplet.from_list(item))
        except ValueError as e:
            raise ValueError(f"triplet {i}: {e}") from None
    if not triplets and not allow_empty:
        raise ValueError("'triplets' is empty; the plan needs at least one step")
    goal: Goal | None = None
    if "goal" in data and data["goal"] is not None:
        goal = parse_goal(data["goal"])
    elif require_goal:
        raise ValueError("'goal' is missing: give object_type, states and destination_type")
    return goal, triplets


def parse_ranking(tool_input: Any, n: int) -> list[int]:
    """Check a ``submit_ranking`` input; unranked candidates follow in their original order.

    >>> parse_ranking({"ranking": [2, 0], "reason": "open the fridge first"}, 3)
    [2, 0, 1]
    """
    data = _as_object(tool_input, "the tool input")
    ranking = data.get("ranking")
    if not isinstance(ranking, list) or not ranking:
        raise ValueError("'ranking' must be a non-empty list of candidate indices")
    out: list[int] = []
    for r in ranking:
        if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r < n:
            raise ValueError(f"'ranking' entry {r!r} is not a candidate index (0..{n - 1})")
        if r not in out:
            out.append(r)
    return out + [i for i in range(n) if i not in out]


class ClaudeProposer(Proposer):
    """Propose, repair, replan and rank with Claude through forced tool use.

    ``client`` (an ``anthropic.Anthropic``) or ``http_client`` (a client of :func:`sdk_http_module`)
    can be injected, e.g. to replay recorded or hand-written responses in tests. Retries (429,
    529, 5xx, timeouts) and per-request timeouts are the SDK's own (``max_retries``, ``timeout``).
    A malformed tool answer is fed back once (``max_reasks``) before a :class:`ProposerError`.
    """

    name = "claude"

    def __init__(
        self,
        model: str | None = None,
        *,
        api_key: str | None = None,
        client: anthropic.Anthropic | None = None,
        http_client: Any = None,
        max_retries: int = 3,
        timeout: float = 60.0,
        max_tokens: int = 2048,
        temperature: float | None = None,
        max_reasks: int = 1,
        examples_k: int = 3,
    ) -> None:
        super().__init__()
        self.model = model or os.environ.get(MODEL_ENV) or DEFAULT_MODEL
        self.max_retries = max_retries
        self.timeout = timeout
        self.max_tokens = max_tokens
        self.temperature = temperature
        self.max_reasks = max(0, max_reasks)
        self.examples_k = examples_k
        self.last_raw: dict[str, Any] | None = None  # the last call's tool input and message ids, for traces
        self.last_reason: str | None = None  # the ranker's stated reason for its last ranking
        self._last_system: tuple[str, list[dict[str, Any]]] | None = None  # (instruction, system) of the last plan call
        if client is not None:
            self._client = client
            return
        key = api_key or os.environ.get(KEY_ENV)
        if not key:
            raise ProposerError(
                f"{KEY_ENV} is not set: the claude proposer needs an Anthropic API key. "
                f"Export {KEY_ENV}=..., or run offline with --proposer symbolic."
            )
        kwargs: dict[str, Any] = {"api_key": key, "max_retries": max_retries, "timeout": timeout}
        if http_client is not None:
            kwargs["http_client"] = http_client
        self._client = anthropic.Anthropic(**kwargs)

    # ---- prompt -------------------------------------------------------------------------
    def system_blocks(self, context: PlanningContext) -> list[dict[str, Any]]:
        """The system prompt: the stable part marked for caching, then the task part."""
        if not context.examples:  # the planner normally fills these; never show the task being solved
            context = replace(context, examples=examples_for(None, self.examples_k, exclude_instruction=context.instruction))
        system = [
            {"type": "text", "text": prompts.render_stable(context), "cache_control": {"type": "ephemeral"}},
            {"type": "text", "text": prompts.render_task(context)},
        ]
        self._last_system = (context.instruction, system)
        return system

    # ---- the Proposer interface ---------------------------------------------------------
    def propose(self, context: PlanningContext) -> PlanProposal:
        system = self.system_blocks(context)
        (goal, triplets), usage, raw = self._ask(
            system,
            prompts.propose_message(context),
            prompts.PLAN_TOOL,
            lambda x: parse_plan(x, require_goal=context.oracle_goal is None, allow_empty=False),
        )
        # A given (oracle) goal wins over the model's restatement of it; raw keeps what the model said.
        final_goal = context.oracle_goal or goal
        if final_goal is None:  # parse_plan requires it without an oracle goal; kept for -O runs
            raise ProposerError("Claude's submit_plan output has no goal")
        return PlanProposal(goal=final_goal, triplets=triplets, usage=usage, raw=raw)

    def repair(self, context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> list[Triplet]:
        return self._ask_triplets(context, prompts.repair_message(context, rejected, explanation, done))

    def replan(self, context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> list[Triplet]:
        return self._ask_triplets(context, prompts.replan_message(context, goal, unmet, done))

    def _ask_triplets(self, context: PlanningContext, message: Any) -> list[Triplet]:
        """Repairs and replans: the plan tool, where no goal and an empty list are valid answers."""
        (_, triplets), _, _ = self._ask(
            self.system_blocks(context), message, prompts.PLAN_TOOL,
            lambda x: parse_plan(x, require_goal=False, allow_empty=True),
        )
        return triplets

    def rank(self, failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> list[int]:
        if not candidates:
            return []
        # Reuse this episode's system prompt (same cached prefix, same objects); never another task's.
        if self._last_system is not None and self._last_system[0] == failure.instruction:
            system = self._last_system[1]
        else:
            system = self.system_blocks(PlanningContext(instruction=failure.instruction))
        ranking, _, raw = self._ask(
            system,
            prompts.rank_message(failure, candidates),
            prompts.RANK_TOOL,
            lambda x: parse_ranking(x, len(candidates)),
        )
        reason = raw["tool_input"].get("reason") if isinstance(raw.get("tool_input"), dict) else None
        self.last_reason = reason if isinstance(reason, str) else None
        return ranking

    # ---- one structured call, with one bounded re-ask on malformed output ---------------
    def _ask(
        self, system: list[dict[str, Any]], user_text: str, tool: dict[str, Any], parse: Callable[[Any], T]
    ) -> tuple[T, Usage, dict[str, Any]]:
        messages: list[dict[str, Any]] = [{"role": "user", "content": user_text}]
        usage = Usage()
        ids: list[str] = []
        for attempt in range(self.max_reasks + 1):
            message = self._create(system, messages, tool)
            call_usage = _usage_of(message)
            usage.add(call_usage)
            self.usage.add(call_usage)
            ids.append(str(getattr(message, "id", "")))
            block = next((b for b in (message.content or []) if getattr(b, "type", None) == "tool_use"), None)
            if block is None:
                kinds = [getattr(b, "type", "?") for b in (message.content or [])]
                raise ProposerError(
                    f"Claude returned no {tool['name']} tool call (stop_reason={message.stop_reason!r}, "
                    f"content blocks {kinds or 'none'}); the proposer needs structured output"
                )
            raw = {"model": getattr(message, "model", self.model), "message_ids": ids, "tool_input": block.input,
                   "stop_reason": message.stop_reason, "attempts": attempt + 1}
            self.last_raw = raw
            try:
                return parse(block.input), usage, raw
            except ValueError as e:
                if attempt == self.max_reasks:
                    raise ProposerError(
                        f"Claude's {tool['name']} output is malformed after {attempt + 1} attempt(s): {e}"
                    ) from None
                # Feed the error back once, as a failed tool result, and ask again.
                messages = messages + [
                    {"role": "assistant", "content": [{"type": "tool_use", "id": block.id, "name": block.name,
                                                       "input": block.input if isinstance(block.input, dict) else {}}]},
                    {"role": "user", "content": [{"type": "tool_result", "tool_use_id": block.id, "is_error": True,
                                                  "content": f"Invalid {tool['name']} input: {e}. Call {tool['name']} again "
                                                             "with input matching its schema."}]},
                ]
        raise AssertionError("unreachable")  # the loop returns or raises

    def _create(self, system: list[dict[str, Any]], messages: list[dict[str, Any]], tool: dict[str, Any]) -> Any:
        try:
            return self._client.messages.create(
                model=self.model,
                max_tokens=self.max_tokens,
                system=system,
                messages=messages,
                tools=[tool],
                tool_choice={"type": "tool", "name": tool["name"]},
                # Sent raw: some SDK versions no longer take it as an argument; None leaves the model default.
                **({"extra_body": {"temperature": self.temperature}} if self.temperature is not None else {}),
            )
        except anthropic.APITimeoutError as e:  # before APIConnectionError: it is a subclass
            raise ProposerError(
                f"the Claude API timed out (timeout {self.timeout}s per request, after the SDK's {self.max_retries} "
                "retries); try again later, raise the timeout, or use --proposer symbolic"
            ) from e
        except anthropic.APIConnectionError as e:
            raise ProposerError(f"could not reach the Claude API after {self.max_retries} retries: {e}") from e
        except anthropic.AuthenticationError as e:
            raise ProposerError(f"the Claude API rejected the key in {KEY_ENV} (401): {e.message}") from e
        except anthropic.APIStatusError as e:
            raise ProposerError(
                f"the Claude API answered HTTP {e.status_code} (after up to {self.max_retries} retries): {e.message}"
            ) from e
        except anthropic.APIError as e:
            raise ProposerError(f"the Claude API returned an unusable response: {e}") from e

