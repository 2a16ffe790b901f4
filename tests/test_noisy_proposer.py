"""NoisyProposer: seeded drop/swap/corrupt of any proposer's triplets (emulated proposer error)."""
from __future__ import annotations

from typing import Sequence

import pytest

from planner.proposers.base import Proposer
from planner.proposers.noisy import LABEL, NoisyProposer
from planner.types import ActionPair, FailureContext, Goal, ObjectView, PlanningContext, PlanProposal, Triplet

ACTIONS = ["PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn", "ToggleObjectOff", "SliceObject"]
PLAN = [Triplet.from_list(t) for t in [
    ["PickupObject", "WineBottle", 0], ["OpenObject", "Fridge", 0], ["PutObject", "WineBottle", "Fridge"],
    ["CloseObject", "Fridge", 0], ["OpenObject", "Fridge", 0], ["PickupObject", "WineBottle", 0],
    ["CloseObject", "Fridge", 0], ["PutObject", "WineBottle", "DiningTable"],
]]


class Scripted(Proposer):
    """Returns the same plan every time; counts its calls."""

    name = "scripted"

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def propose(self, context: PlanningContext) -> PlanProposal:
        self.calls += 1
        return PlanProposal(Goal("WineBottle", ["Cold"], "DiningTable"), list(PLAN), raw="inner-raw")

    def repair(self, context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> list[Triplet]:
        return list(PLAN[:3])

    def replan(self, context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> list[Triplet]:
        return list(PLAN[3:])

    def rank(self, failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> list[int]:
        return list(range(len(candidates)))


def ctx(instruction: str = "Set a chilled bottle of wine on the table.") -> PlanningContext:
    objects = [ObjectView(f"{t}|0|0|0", t) for t in ("WineBottle", "Fridge", "DiningTable", "Mug", "Apple")]
    return PlanningContext(instruction=instruction, objects=objects, actions=ACTIONS)


def failure(instruction: str = "Set a chilled bottle of wine on the table.") -> FailureContext:
    return FailureContext(instruction, Triplet("PickupObject", "WineBottle"), ActionPair("PickupObject", "WineBottle|0|0|0"),
                          "Target object not found within the specified visibility.", "not_visible")


CANDIDATES = [[ActionPair("Crouch")], [ActionPair("LookDown")], [ActionPair("OpenObject", "Fridge|0|0|0")], [ActionPair("Stand")]]


def test_p_zero_is_the_identity_on_every_method() -> None:
    noisy = NoisyProposer(Scripted(), p=0.0, seed=7)
    c = ctx()
    assert noisy.propose(c).triplets == PLAN
    assert noisy.repair(c, PLAN[0], "why", []) == PLAN[:3]
    assert noisy.replan(c, Goal("WineBottle", ["Cold"]), ["Cold"], []) == PLAN[3:]
    assert noisy.rank(failure(), CANDIDATES) == [0, 1, 2, 3]
    assert noisy.changes == []


def test_p_one_changes_every_triplet() -> None:
    for seed in range(20):
        noisy = NoisyProposer(Scripted(), p=1.0, seed=seed)
        out = noisy.propose(ctx()).triplets
        touched = sorted(c.index for c in noisy.changes)
        assert touched == list(range(len(PLAN))), seed
        assert all(c.before != c.after for c in noisy.changes)
        assert out != PLAN


def test_same_seed_gives_the_same_output() -> None:
    a, b = NoisyProposer(Scripted(), p=0.5, seed=11), NoisyProposer(Scripted(), p=0.5, seed=11)
    for _ in range(3):  # successive calls too
        assert a.propose(ctx()).triplets == b.propose(ctx()).triplets
        assert a.repair(ctx(), PLAN[0], "why", []) == b.repair(ctx(), PLAN[0], "why", [])
    assert [c.to_dict() for c in a.changes] == [c.to_dict() for c in b.changes]


def test_different_seeds_give_different_output() -> None:
    outputs = {tuple(NoisyProposer(Scripted(), p=0.5, seed=s).propose(ctx()).triplets) for s in range(5)}
    assert len(outputs) > 1


def test_output_does_not_depend_on_which_episode_ran_first() -> None:
    fresh = NoisyProposer(Scripted(), p=0.5, seed=3)
    used = NoisyProposer(Scripted(), p=0.5, seed=3)
    used.propose(ctx("Put a rinsed knife in a drawer."))
    assert used.propose(ctx()).triplets == fresh.propose(ctx()).triplets


def test_corruptions_use_object_types_from_the_context_or_its_actions() -> None:
    context = ctx()
    types = {o.object_type for o in context.objects}
    noisy = NoisyProposer(Scripted(), p=1.0, seed=5)
    for _ in range(10):
        noisy.propose(context)
    corrupted = [c for c in noisy.changes if c.op.startswith("corrupt")]
    assert {c.op for c in corrupted} == {"corrupt_object", "corrupt_action"}
    for c in corrupted:
        after = Triplet.from_list(c.after)
        assert after.action in ACTIONS
        assert {after.object, after.target} - {None} <= types


def test_every_change_is_recorded_and_labelled_as_emulated_proposer_error() -> None:
    noisy = NoisyProposer(Scripted(), p=1.0, seed=2)
    proposal = noisy.propose(ctx())
    assert noisy.label == "emulated proposer error"
    assert LABEL in (NoisyProposer.__doc__ or "")
    assert proposal.raw["label"] == LABEL and proposal.raw["inner"] == "inner-raw"
    assert proposal.raw["noise"] and all(d["label"] == LABEL and d["call"] == "propose#0" for d in proposal.raw["noise"])
    assert proposal.goal == Goal("WineBottle", ["Cold"], "DiningTable")  # the goal is not perturbed


def test_repair_and_replan_outputs_are_perturbed_too() -> None:
    noisy = NoisyProposer(Scripted(), p=1.0, seed=1)
    assert noisy.repair(ctx(), PLAN[0], "why", []) != PLAN[:3]
    assert noisy.replan(ctx(), Goal("WineBottle", ["Cold"]), ["Cold"], []) != PLAN[3:]
    assert {c.call.split("#")[0] for c in noisy.changes} == {"repair", "replan"}


def test_rankings_are_shuffled_with_probability_p_unless_disabled() -> None:
    assert NoisyProposer(Scripted(), p=1.0, seed=4).rank(failure(), CANDIDATES) != [0, 1, 2, 3]
    assert sorted(NoisyProposer(Scripted(), p=1.0, seed=4).rank(failure(), CANDIDATES)) == [0, 1, 2, 3]
    assert NoisyProposer(Scripted(), p=1.0, seed=4, shuffle_ranks=False).rank(failure(), CANDIDATES) == [0, 1, 2, 3]


def test_usage_is_the_inner_proposers_account() -> None:
    inner = Scripted()
    inner.usage.calls = 3
    assert NoisyProposer(inner, p=0.3).usage is inner.usage


@pytest.mark.parametrize("p", [-0.1, 1.5])
def test_probability_outside_zero_one_is_rejected(p: float) -> None:
    with pytest.raises(ValueError, match="must be in"):
        NoisyProposer(Scripted(), p=p)
