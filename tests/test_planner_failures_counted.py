"""The paper's "No. Failure" column counts execution failures in every setup, resolved or not."""
from __future__ import annotations

from planner.solver import solve
from sim.alfred import iter_paper_tasks

WINE = next(t for t in iter_paper_tasks() if t.paper_task_id == 9)


def test_triplets_only_setup_counts_its_unresolved_failure() -> None:
    ep = solve(WINE, goal="oracle", faults="paper", setup="planner")
    # the pickup low in the fridge fails, and so does every repair's retry of it: all counted, none resolved
    assert ep.no_failures >= 1 and ep.iterations_per_failure == [0] * ep.no_failures
    assert all(not f.resolved and f.kind == "not_visible" for f in ep.failures)
    assert not ep.success


def test_resolver_setup_counts_the_same_failure_resolved() -> None:
    ep = solve(WINE, goal="oracle", faults="paper", setup="resolver")
    assert ep.no_failures == 1 and ep.failures[0].resolved and ep.success
