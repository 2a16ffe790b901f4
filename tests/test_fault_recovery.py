"""Faults the resolver recovers from with chains read from the ontology's failure table."""
from __future__ import annotations

import pytest

from planner.solver import solve
from sim.alfred.tasks import iter_paper_tasks

PAPER = {p.paper_task_id: p for p in iter_paper_tasks()}


def _attempts(ep):
    return [(f.kind, [tuple(s) for s in a.pair], a.outcome) for f in ep.failures for a in f.attempts]


def test_a_hidden_potato_in_the_fridge_is_reached_by_crouching_then_looking_up():
    ep = solve(PAPER[1], faults="needs_crouch", goal="oracle")
    assert ep.success
    resolved = [pair for kind, pair, outcome in _attempts(ep) if kind == "not_visible" and outcome == "resolved"]
    assert any([s[0] for s in pair[:2]] == ["Crouch", "LookUp"] for pair in resolved)


def test_the_only_sink_full_of_produce_is_cleared_before_the_slice_goes_in():
    ep = solve(PAPER[1], faults="recep_full", goal="oracle")
    assert ep.success
    (kind, pair, outcome), = [a for a in _attempts(ep) if a[2] == "resolved" and a[0] == "no_valid_position"]
    held, dest = pair[-1][1], pair[-1][2]
    assert [s[0] for s in pair] == ["PutObject", "PickupObject", "PutObject", "PickupObject", "PutObject"]
    assert pair[0][1] == held and pair[3][1] == held and "SinkBasin" in dest
    assert pair[1][1] != held  # an occupant of the sink taken out


@pytest.mark.parametrize("pid", [9, 12])
def test_a_full_destination_with_a_second_instance_or_an_occupant_is_still_reached(pid):
    assert solve(PAPER[pid], faults="recep_full", goal="oracle").success
