"""All 14 paper tasks with the symbolic proposer, without faults and with the paper's faults."""
from __future__ import annotations

import pytest

from planner.solver import default_sdt, solve
from sim.alfred.tasks import iter_paper_tasks

PAPER = list(iter_paper_tasks())
# Every paper task is expected to succeed; a task listed here (id → reason) is a strict xfail.
KNOWN: dict[int, str] = {}
KNOWN_FAULTS: dict[int, str] = {**KNOWN}


def _param(inst, known):
    marks = [pytest.mark.xfail(reason=known[inst.paper_task_id], strict=True)] if inst.paper_task_id in known else []
    return pytest.param(inst, id=f"task{inst.paper_task_id}", marks=marks)


@pytest.mark.parametrize("inst", [_param(i, KNOWN) for i in PAPER])
def test_paper_task_succeeds_without_faults(inst):
    ep = solve(inst, goal="oracle", sdt=default_sdt())
    assert ep.executed_rejected() == []
    assert ep.success, ep.checks


@pytest.mark.parametrize("inst", [_param(i, KNOWN_FAULTS) for i in PAPER])
def test_paper_task_succeeds_with_paper_faults(inst):
    ep = solve(inst, goal="oracle", faults="paper", sdt=default_sdt())
    assert ep.executed_rejected() == []
    assert ep.success, ep.checks
