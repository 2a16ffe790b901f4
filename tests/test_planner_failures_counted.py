"""The paper's "No. Failure" column counts execution failures in every setup, resolved or not."""
from __future__ import annotations

from planner.solver import solve
from sim.alfred import iter_paper_tasks

WINE = next(t for t in iter_paper_tasks() if t.paper_task_id == 9)


def test_triplets_only_setup_counts_its_unresolved_failure() -> None:
    ep = solve(WINE, goal="oracle", faults="paper", setup="planner")
    # the pickup low in the fridge fails; repairs that retry the same step are the same failure case
    assert ep.no_failures == 1 and ep.iterations_per_failure == [0]
    assert not ep.failures[0].resolved and ep.failures[0].kind == "not_visible"
    assert not ep.success


def test_resolver_setup_counts_the_same_failure_resolved() -> None:
    ep = solve(WINE, goal="oracle", faults="paper", setup="resolver")
    assert ep.no_failures == 1 and ep.failures[0].resolved and ep.success
