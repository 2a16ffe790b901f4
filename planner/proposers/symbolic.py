"""The default offline proposer: compile the SDT's action model and search it (:mod:`planner.model`).

``propose``, ``replan`` and ``repair`` all plan from the SDT's current state to the goal with the
context's :class:`~planner.model.planner.SearchPlanner`: the preconditions are the ontology's C_a
templates, the effects its effect templates and contextual rules. A replan therefore never
repeats a plan blindly: it starts from what the world now is. ``rank`` scores the failure
resolver's candidate pairs from the SDT relations of the failure.
"""
from __future__ import annotations

from typing import Sequence

from planner.goal.language import GoalError
from planner.proposers.base import Proposer, ProposerError
from planner.types import ActionPair, FailureContext, Goal, PlanningContext, PlanProposal, Triplet


class SymbolicProposer(Proposer):
    """Offline proposer whose plans are searched over the SDT's own action model."""

    name = "symbolic"
    plans_from_state = True  # its repairs and replans are whole plans from the current state

    def __init__(self) -> None:
        super().__init__()
        self.notes: list[str] = []

    def _plan(self, context: PlanningContext, goal: Goal) -> list[Triplet]:
        from planner.model.search import SearchFailed

        if context.planner is None:
            raise ProposerError("the symbolic proposer plans with the SDT's model: the context has no planner")
        try:
            plan = context.planner.plan(goal)
        except (SearchFailed, GoalError) as exc:
            self.notes = [str(exc)]
            raise ProposerError(f"no plan for {goal.describe()}: {exc}") from exc
        self.notes = []
        return plan.triplets

    def propose(self, context: PlanningContext) -> PlanProposal:
        goal = context.oracle_goal or context.parsed_goal
        if goal is None:
            raise ProposerError(f"cannot read a goal from {context.instruction!r} with the ontology's labels")
        return PlanProposal(goal=goal, triplets=self._plan(context, goal), raw={"notes": self.notes})

    def replan(self, context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> list[Triplet]:
        try:
            return self._plan(context, goal)
        except ProposerError:
            return []

    def repair(self, context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> list[Triplet]:
        """A triplet the reasoner refused: plan again from the current state."""
        goal = context.oracle_goal or context.parsed_goal
        if goal is None:
            return []
        try:
            return self._plan(context, goal)
        except ProposerError:
            return []

    def rank(self, failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> list[int]:
        """Score candidate pairs from the SDT relations of the failure (higher first, stable)."""
        scores = [score_pair(failure, list(c)) for c in candidates]
        return sorted(range(len(candidates)), key=lambda i: (-scores[i], i))


def _rel(failure: FailureContext) -> dict[tuple[str, str], object]:
    out: dict[tuple[str, str], object] = {}
    for s, p, v in failure.relations:
        out.setdefault((s, p), v)
    return out


def _multi(failure: FailureContext, prop: str) -> dict[str, list[object]]:
    out: dict[str, list[object]] = {}
    for s, p, v in failure.relations:
        if p == prop:
            out.setdefault(s, []).append(v)
    return out


def score_pair(failure: FailureContext, pair: list[ActionPair]) -> float:
    """How well a candidate (recovery step, retry) fits the failure, from SDT relations only."""
    if not pair:
        return -1e9
    r = _rel(failure)
    inside = _multi(failure, "inReceptacle")
    g = failure.grounded
    step = pair[-2] if len(pair) > 1 else pair[0]  # the step the retry needs (after its enabling step in a chain)
    focus = g.target_id if g.action == "PutObject" else g.object_id
    kind = failure.error_kind
    score = 0.0
    ftype = r.get((focus or "", "type"))
    stype = r.get((step.object_id or "", "type"))
    if step.action == "OpenObject" and r.get((step.object_id or "", "isOpen")) is False:
        if step.object_id in inside.get(focus or "", []):
            score += 10  # the target is inside this closed container: open it first
        elif kind in ("closed",) and step.object_id == focus:
            score += 10
    enclosed = any(r.get((c, "isOpen")) is False for c in inside.get(focus or "", []))
    if kind == "not_visible" and not enclosed:  # inside a closed container no posture or walk can see it
        standing = r.get(("agent", "isStanding")) is not False
        low = r.get((focus or "", "height"), 0.0) < r.get(("agent", "height"), 0.0)  # type: ignore[operator]
        if step.action == "Crouch" and standing:
            score += 8 if low else 2
        elif step.action == "LookDown":
            score += 5 if low else 1
        elif step.action == "LookUp":
            score += 1 if low else 5
        elif step.action == "GoToObject" and step.object_id == focus:
            score += 4
        elif step.action == "Stand" and not standing:
            score += 3  # below tilting the camera toward the object: crouching already lowered the view on purpose
    if kind in ("no_valid_position", "full", "not_receptacle", "wrong_type") and len(pair) > 1:
        retry = pair[-1]
        alt = retry.target_id if retry.action == "PutObject" else None
        if alt and alt != g.target_id:
            same = r.get((alt, "type")) == ftype
            score += 8 if same else 3
            score -= 0.5 * float(r.get((alt, "contents"), 0) or 0)  # type: ignore[arg-type]
            score -= 0.1 * float(r.get((alt, "distance"), 0) or 0)  # type: ignore[arg-type]
    if kind == "hand_full" and step.action == "PutObject":
        score += 8
    if kind == "must_be_closed" and step.action == "CloseObject" and step.object_id == focus:
        score += 10
    if kind == "must_be_off" and step.action == "ToggleObjectOff" and step.object_id == focus:
        score += 10
    if kind == "controlled" and step.action == "ToggleObjectOn" and focus in _multi(failure, "controls").get(step.object_id or "", []):
        score += 10
    if kind == "not_holding" and step.action == "PickupObject":
        score += 8
    if step.object_id in (g.object_id, g.target_id) or stype == ftype:
        score += 0.5
    return score - 0.25 * max(0, len(pair) - 2)  # a longer chain only where its step fits better
