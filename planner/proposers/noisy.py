"""``NoisyProposer``: wrap any proposer and inject seeded errors into its triplets.

This emulates an imperfect LLM for the proposer-noise study (``--noise P``). Whatever it
produces is **emulated proposer error**, never an LLM result: results built on it must carry
:attr:`NoisyProposer.label`.

>>> from planner.types import PlanningContext, Triplet
>>> class Fixed(Proposer):
...     def propose(self, context): return PlanProposal(Goal("Apple"), [Triplet("PickupObject", "Apple")])
...     def repair(self, *a): return []
...     def replan(self, *a): return []
...     def rank(self, failure, candidates): return list(range(len(candidates)))
>>> ctx = PlanningContext("take an apple", actions=["PickupObject", "PutObject"])
>>> NoisyProposer(Fixed(), p=0.0).propose(ctx).triplets
[Triplet(action='PickupObject', object='Apple', target=None)]
>>> NoisyProposer(Fixed(), p=1.0, seed=3).label
'emulated proposer error'
"""
from __future__ import annotations

import hashlib
import random
from dataclasses import dataclass, replace
from typing import Any, Sequence

from planner.proposers.base import Proposer
from planner.types import ActionPair, FailureContext, Goal, PlanningContext, PlanProposal, Slot, Triplet

LABEL = "emulated proposer error"
OPERATIONS = ("drop", "swap", "corrupt_object", "corrupt_action")

# Used only when the context lists no actions (the ontology normally supplies them).
_FALLBACK_ACTIONS = (
    "PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn", "ToggleObjectOff", "SliceObject",
)


@dataclass(frozen=True)
class NoiseChange:
    """One injected error: which call, which operation, at which input index, before and after."""

    call: str  # e.g. "propose#0", "repair#2", "rank#1"
    op: str  # drop | swap | corrupt_object | corrupt_action | shuffle
    index: int
    before: list[Slot] | list[int]
    after: list[Slot] | list[int] | None  # None for a dropped triplet

    def to_dict(self) -> dict[str, Any]:
        return {"label": LABEL, "call": self.call, "op": self.op, "index": self.index, "before": self.before, "after": self.after}


def _names(slot: str) -> set[str]:
    # A slot may be a type, an objectId ("Apple|…") or the slice form ("Apple+01.38|…"): all name its type.
    return {slot, slot.split("|", 1)[0].split("+", 1)[0]}


class NoisyProposer(Proposer):
    """Wrap ``inner``; with probability ``p`` per triplet, drop it, swap it with the next, or corrupt it.

    Output is **emulated proposer error**, never an LLM result (:attr:`label`). Applies to the
    triplets of ``propose``, ``repair`` and ``replan``; a corruption replaces an object slot with
    another object type from the context, or the action with another of the context's actions.
    Rankings are shuffled with probability ``p`` per call (``shuffle_ranks=False`` passes them
    through). The same ``seed`` gives the same output for the same calls: each call's random
    stream is derived from (seed, method, instruction, how many times that method was called
    for that instruction), so the order in which episodes run does not matter. Every change is
    appended to :attr:`changes`.
    """

    name = "noisy"
    label = LABEL

    def __init__(self, inner: Proposer, p: float, seed: int = 0, *, shuffle_ranks: bool = True) -> None:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"noise probability p must be in [0, 1], got {p!r}")
        super().__init__()
        self.inner = inner
        self.p = float(p)
        self.seed = int(seed)
        self.shuffle_ranks = shuffle_ranks
        self.usage = inner.usage  # the wrapper makes no calls of its own; share the inner account
        self.changes: list[NoiseChange] = []
        self._counts: dict[tuple[str, str], int] = {}

    # ---- seeded randomness ----------------------------------------------------------------
    def _rng(self, method: str, instruction: str) -> tuple[random.Random, str]:
        n = self._counts.get((method, instruction), 0)
        self._counts[(method, instruction)] = n + 1
        digest = hashlib.sha256(f"{self.seed}\x00{method}\x00{instruction}\x00{n}".encode()).digest()
        return random.Random(int.from_bytes(digest[:8], "big")), f"{method}#{n}"

    # ---- the perturbation ---------------------------------------------------------------
    def _corrupt_object(self, t: Triplet, context: PlanningContext, rng: random.Random) -> Triplet | None:
        slots = [name for name in ("object", "target") if getattr(t, name)]
        if not slots:
            return None
        name = rng.choice(slots)
        current = getattr(t, name)
        types = sorted({o.object_type for o in context.objects} - _names(current))
        return replace(t, **{name: rng.choice(types)}) if types else None

    def _corrupt_action(self, t: Triplet, context: PlanningContext, rng: random.Random) -> Triplet | None:
        actions = sorted(set(context.actions or _FALLBACK_ACTIONS) - {t.action})
        return replace(t, action=rng.choice(actions)) if actions else None

    def perturb(self, triplets: Sequence[Triplet], context: PlanningContext, rng: random.Random, call: str) -> list[Triplet]:
        """Return ``triplets`` with seeded errors; each touched input triplet is recorded in :attr:`changes`."""
        items = list(triplets)
        out: list[Triplet] = []
        i = 0
        while i < len(items):
            t = items[i]
            if rng.random() >= self.p:
                out.append(t)
                i += 1
                continue
            op = rng.choice(OPERATIONS)
            if op == "swap" and (i + 1 >= len(items) or items[i + 1] == t):
                op = rng.choice(("corrupt_object", "corrupt_action"))  # nothing to swap with: corrupt instead
            if op == "swap":
                nxt = items[i + 1]
                out += [nxt, t]
                self.changes.append(NoiseChange(call, "swap", i, t.to_list(), nxt.to_list()))
                self.changes.append(NoiseChange(call, "swap", i + 1, nxt.to_list(), t.to_list()))
                i += 2
                continue
            new: Triplet | None = None
            if op == "corrupt_object":
                new = self._corrupt_object(t, context, rng) or self._corrupt_action(t, context, rng)
            elif op == "corrupt_action":
                new = self._corrupt_action(t, context, rng) or self._corrupt_object(t, context, rng)
            if new is None:  # "drop" chosen, or nothing to corrupt with
                self.changes.append(NoiseChange(call, "drop", i, t.to_list(), None))
            else:
                op = "corrupt_action" if new.action != t.action else "corrupt_object"
                self.changes.append(NoiseChange(call, op, i, t.to_list(), new.to_list()))
                out.append(new)
            i += 1
        return out

    def changes_for(self, call: str) -> list[dict[str, Any]]:
        return [c.to_dict() for c in self.changes if c.call == call]

    # ---- the Proposer interface ---------------------------------------------------------
    def propose(self, context: PlanningContext) -> PlanProposal:
        proposal = self.inner.propose(context)
        rng, call = self._rng("propose", context.instruction)
        triplets = self.perturb(proposal.triplets, context, rng, call)
        raw = {"label": LABEL, "inner": proposal.raw, "noise": self.changes_for(call)}
        return replace(proposal, triplets=triplets, raw=raw)

    def repair(self, context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> list[Triplet]:
        triplets = self.inner.repair(context, rejected, explanation, done)
        rng, call = self._rng("repair", context.instruction)
        return self.perturb(triplets, context, rng, call)

    def replan(self, context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> list[Triplet]:
        triplets = self.inner.replan(context, goal, unmet, done)
        rng, call = self._rng("replan", context.instruction)
        return self.perturb(triplets, context, rng, call)

    def rank(self, failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> list[int]:
        ranking = list(self.inner.rank(failure, candidates))
        rng, call = self._rng("rank", failure.instruction)
        if not self.shuffle_ranks or len(ranking) < 2 or rng.random() >= self.p:
            return ranking
        shuffled = ranking[:]
        rng.shuffle(shuffled)
        if shuffled == ranking:  # a shuffle that changed nothing is no error: rotate instead
            shuffled = ranking[1:] + ranking[:1]
        self.changes.append(NoiseChange(call, "shuffle", 0, ranking, shuffled))
        return shuffled
