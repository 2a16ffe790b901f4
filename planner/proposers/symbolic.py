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
from planner.recovery import RecoveryKnowledge, default_recovery
from planner.types import ActionPair, FailureContext, Goal, PlanningContext, PlanProposal, Triplet


class SymbolicProposer(Proposer):
    """Offline proposer whose plans are searched over the SDT's own action model."""

    name = "symbolic"
    plans_from_state = True  # its repairs and replans are whole plans from the current state
    reads_scene_views = False  # it plans with the context's planner alone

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
        rel = _Relations(failure.relations)  # indexed once for all candidates
        scores = [score_pair(failure, list(c), rel) for c in candidates]
        return sorted(range(len(candidates)), key=lambda i: (-scores[i], i))


class _Relations:
    """A failure's (subject, property, value) relations: the first value of each pair, and all values by property."""

    def __init__(self, relations: Sequence[tuple[str, str, object]]) -> None:
        self.first: dict[tuple[str, str], object] = {}
        self.by_prop: dict[str, dict[str, list[object]]] = {}
        for s, p, v in relations:
            self.first.setdefault((s, p), v)
            self.by_prop.setdefault(p, {}).setdefault(s, []).append(v)

    def get(self, key: tuple[str, str], default: object = None) -> object:
        return self.first.get(key, default)

    def values(self, subject: str | None, prop: str) -> list[object]:
        return self.by_prop.get(prop, {}).get(subject or "", [])


def _role_fits(role: str, step: ActionPair, focus: str | None, r: _Relations) -> bool:
    """Does ``step``'s object play ``role`` (an ``sdt:repairRole``) for the failed step's ``focus``?"""
    if role == "any":
        return True
    if role == "focus":
        return step.object_id is not None and step.object_id == focus
    if role == "enclosing":
        return step.object_id in r.values(focus, "inReceptacle") and r.get((step.object_id or "", "isOpen")) is False
    if role == "controller":
        return focus in r.values(step.object_id, "controls")
    if role == "occupant":  # an object lying in the focus receptacle
        return step.object_id is not None and focus in r.values(step.object_id, "inReceptacle")
    if role == "held":
        return step.object_id is not None and step.object_id == r.get(("agent", "holds"))
    return False


def _viewpoint_score(r: _Relations, steps: list[ActionPair], focus: str | None, rk: RecoveryKnowledge) -> float:
    """Viewpoint steps ranked by whether the camera they leave would frame the object (8 + 2), from the SDT's camera facts.

    An object the camera already frames but the world did not see is hidden from this height, so only a
    change of height can help there; otherwise a tilt that brings it into the view is enough.
    """
    target, agent = r.get((focus or "", "position")), r.get(("agent", "position"))
    if not isinstance(target, (tuple, list)) or not isinstance(agent, (tuple, list)):
        return 0.0
    standing = r.get(("agent", "isStanding")) is not False
    cam = rk.camera(float(agent[1]), standing)
    horizon = float(r.get(("agent", "horizon"), 0.0) or 0.0)  # type: ignore[arg-type]
    xz = (float(agent[0]), float(agent[2]))
    framed_now = rk.in_view(cam, horizon, tuple(target), xz)
    height = sum(rk.view[s.action].height for s in steps)
    tilt = sum(rk.view[s.action].horizon for s in steps)
    framed_after = rk.in_view(cam + height, horizon + tilt, tuple(target), xz)
    useful = framed_after and (height != 0 if framed_now else True)
    return 8.0 * useful + 2.0 * framed_after - 0.5 * (len(steps) - 1)


def score_pair(failure: FailureContext, pair: list[ActionPair], rel: _Relations | None = None) -> float:
    """How well a candidate (recovery steps, retry) fits the failure, from the ontology's repair table and SDT relations.

    The failure kind's ``sdt:repairedBy`` entries score a step by action and role; a kind marked
    ``sdt:retryElsewhere`` prefers another receptacle of the same class, emptier and nearer; one marked
    ``sdt:repairedByViewpoint`` scores viewpoint steps by the camera they leave (:func:`_viewpoint_score`).
    """
    if not pair:
        return -1e9
    rk = failure.recovery or default_recovery()
    spec = rk.spec(failure.error_kind)
    r = rel if rel is not None else _Relations(failure.relations)
    g = failure.grounded
    steps = pair[:-1] if len(pair) > 1 else pair
    step = pair[-2] if len(pair) > 1 else pair[0]  # the step the retry needs (after its enabling step in a chain)
    focus = g.target_id or g.object_id  # a placement's focus is its receptacle
    score = 0.0
    ftype = r.get((focus or "", "type"))
    stype = r.get((step.object_id or "", "type"))
    if spec is not None:
        score += max((rep.weight for rep in spec.repairs for st in (pair[:-1] or pair)
                      if rep.action == st.action and _role_fits(rep.role, st, focus, r)), default=0.0)
        enclosed = any(r.get((str(c), "isOpen")) is False for c in r.values(focus, "inReceptacle"))
        if spec.viewpoint and not enclosed and len(pair) > 1 and all(rk.is_view_action(s.action) for s in steps):
            score += _viewpoint_score(r, steps, focus, rk)  # inside a closed receptacle no viewpoint can see it
        if spec.retry_elsewhere:
            retry = pair[-1]
            alt = retry.target_id if retry.target_id != g.target_id else None
            if alt:
                score += 8 if r.get((alt, "type")) == ftype else 3
                score -= 0.25 * min(6.0, float(r.get((alt, "contents"), 0) or 0))  # type: ignore[arg-type]  # emptier first, as a tie-break
                score -= 0.1 * float(r.get((alt, "distance"), 0) or 0)  # type: ignore[arg-type]
    if step.object_id in (g.object_id, g.target_id) or (stype is not None and stype == ftype):
        score += 0.5
    return score - 0.25 * max(0, len(pair) - 2)  # a longer chain only where its steps fit better
