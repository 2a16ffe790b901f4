"""A deterministic proposer that replays given triplets, optionally dropping steps.

It proves that proposers are interchangeable: the loop runs the same with it as with
the symbolic or the Claude proposer. Repairs, replans and rankings go to a fallback
proposer (the symbolic one by default) unless scripted answers are given.

>>> from planner.types import PlanningContext, Goal
>>> p = ScriptedProposer([["PickupObject", "Apple", 0], ["SliceObject", "Apple", 0], ["PutObject", "Apple", "Plate"]],
...                      drop=[1], goal=Goal("Apple", [], "Plate"))
>>> [t.to_list() for t in p.propose(PlanningContext("put an apple on a plate")).triplets]
[['PickupObject', 'Apple', 0], ['PutObject', 'Apple', 'Plate']]
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

from planner.proposers.base import Proposer, ProposerError
from planner.types import ActionPair, FailureContext, Goal, PlanningContext, PlanProposal, Triplet


class ScriptedProposer(Proposer):
    """Replays ``triplets`` (minus the indices in ``drop``); delegates the rest to ``fallback``."""

    name = "scripted"

    def __init__(self, triplets: Iterable[Any] = (), drop: Iterable[int] = (), goal: Goal | None = None,
                 fallback: Proposer | None = None, replans: Sequence[Sequence[Any]] | None = None) -> None:
        super().__init__()
        self.script = [Triplet.from_list(t) for t in triplets]
        self.drop = set(drop)
        self.goal = goal
        if fallback is None:
            from planner.proposers.symbolic import SymbolicProposer

            fallback = SymbolicProposer()
        self.fallback = fallback
        self.replans = [list(r) for r in replans] if replans is not None else None

    def propose(self, context: PlanningContext) -> PlanProposal:
        goal = self.goal or context.oracle_goal or context.parsed_goal
        if goal is None:
            raise ProposerError("the scripted proposer needs a goal (given, oracle or parsed)")
        kept = [t for i, t in enumerate(self.script) if i not in self.drop]
        return PlanProposal(goal=goal, triplets=kept, raw={"dropped": sorted(self.drop)})

    def repair(self, context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> list[Triplet]:
        return self.fallback.repair(context, rejected, explanation, done)

    def replan(self, context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> list[Triplet]:
        if self.replans is not None:
            return [Triplet.from_list(t) for t in self.replans.pop(0)] if self.replans else []
        return self.fallback.replan(context, goal, unmet, done)

    def rank(self, failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> list[int]:
        return self.fallback.rank(failure, candidates)
