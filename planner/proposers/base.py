"""The one interface every proposer/ranker implements (symbolic, claude, scripted, noisy).

The LLM layer only proposes and ranks; the reasoner gate decides what runs.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Sequence

from planner.types import ActionPair, FailureContext, Goal, PlanningContext, PlanProposal, Triplet, Usage


class ProposerError(RuntimeError):
    """A proposer could not produce a usable answer (bad LLM output, no key, transport failure)."""


class Proposer(ABC):
    """Proposes triplets and a goal, repairs rejected triplets, replans unmet goals, ranks fixes."""

    name: str = "abstract"
    #: whether the proposer reads the context's scene views (objects, rules, classes: what a language model's
    #: prompt shows); one that plans from the SDT itself is given a context without them
    reads_scene_views: bool = True

    def __init__(self) -> None:
        self.usage = Usage()  # summed over every call this proposer made

    @abstractmethod
    def propose(self, context: PlanningContext) -> PlanProposal:
        """Return the goal condition and a triplet sequence for ``context.instruction``."""

    @abstractmethod
    def repair(self, context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> list[Triplet]:
        """Return triplets to run instead of ``rejected``, which the reasoner refused with ``explanation``."""

    @abstractmethod
    def replan(self, context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> list[Triplet]:
        """Return extra triplets that should satisfy the ``unmet`` goal conditions."""

    @abstractmethod
    def rank(self, failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> list[int]:
        """Return candidate indices, best first (the query generator's question to the ranker)."""
