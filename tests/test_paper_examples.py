"""The paper's three worked examples, each running the whole loop against the emulator."""
from __future__ import annotations

import pytest

from planner.proposers.scripted import ScriptedProposer
from planner.solver import default_sdt, solve
from sim.alfred.tasks import iter_paper_tasks
from sim.faults import FaultContext

PAPER = {inst.paper_task_id: inst for inst in iter_paper_tasks()}


@pytest.fixture(scope="module")
def sdt():
    return default_sdt()


def test_wine_bottle_low_in_fridge_is_recovered_by_crouch(sdt):
    ep = solve(PAPER[9], faults=["needs_crouch"], goal="oracle", sdt=sdt)
    fails = [f for f in ep.failures if f.grounded[0] == "PickupObject" and f.grounded[1].startswith("WineBottle")]
    assert fails, "PickupObject WineBottle should fail while the bottle is hidden from a standing agent"
    assert "Target object not found within the specified visibility" in fails[0].error
    assert fails[0].attempts[0].pair[0][0] == "Crouch"
    assert fails[0].resolved
    assert ep.success and ep.checks["alfred"]["satisfied"] and ep.checks["state"]["satisfied"]


def test_small_drawer_is_replaced_by_another_opened_drawer(sdt):
    clean = solve(PAPER[3], goal="oracle", sdt=sdt)
    drawer = next(s.grounded[2] for s in reversed(clean.steps) if s.grounded and s.grounded[0] == "PutObject" and s.success)
    ctx = FaultContext(target_type="ButterKnife", destination_type="Drawer", destination_ids=[drawer])
    ep = solve(PAPER[3], faults=["recep_small"], goal="oracle", sdt=sdt, fault_context=ctx)
    fails = [f for f in ep.failures if f.grounded[0] == "PutObject"]
    assert fails and "No valid positions to place object found" in fails[0].error
    assert fails[0].resolved
    (open_step, put_step) = fails[0].attempts[-1].pair
    assert open_step[0] == "OpenObject" and open_step[1].startswith("Drawer") and open_step[1] != drawer
    assert put_step[0] == "PutObject" and put_step[2] == open_step[1]
    assert ep.success


def test_forgotten_slice_is_added_by_the_search_from_the_current_state(sdt):
    plan = [["PickupObject", "Potato", 0], ["OpenObject", "Microwave", 0], ["PutObject", "Potato", "Microwave"],
            ["CloseObject", "Microwave", 0], ["ToggleObjectOn", "Microwave", 0], ["ToggleObjectOff", "Microwave", 0],
            ["OpenObject", "Microwave", 0], ["PickupObject", "Potato", 0], ["CloseObject", "Microwave", 0],
            ["PutObject", "Potato", "SinkBasin"], ["PickupObject", "ButterKnife", 0], ["SliceObject", "Potato", 0]]
    proposer = ScriptedProposer(plan, drop=[10, 11])  # the plan "forgets to slice"
    ep = solve(PAPER[2], proposer=proposer, goal="oracle", sdt=sdt)
    assert not any(t[0] == "SliceObject" for t in ep.proposed)
    # the search completes the plan from the current state (in a repair when the gate refuses a step of
    # the script, else in the replanner once the goal is unmet after the last triplet)
    added = [s for s in ep.steps if s.phase in ("repair", "replan") and s.executed and s.success]
    actions = [(s.grounded[0], str(s.grounded[1]).split("|")[0]) for s in added]
    assert ("SliceObject", "Potato") in actions
    assert any(a == "PickupObject" and "Knife" in o for a, o in actions)
    # the world's state check holds (slices of the heated potato are hot, in the sink); ALFRED's own
    # check does not: it counts only ids that were inside the microwave when it was switched on
    assert ep.checks["state"]["satisfied"]
    assert ep.planner_goal["satisfied"]


def test_a_triplet_refused_by_ca_is_never_executed(sdt):
    # PutObject before anything is held and into a closed fridge: C_a must refuse it
    proposer = ScriptedProposer([["PutObject", "WineBottle", "Fridge"], ["PickupObject", "WineBottle", 0]])
    ep = solve(PAPER[9], proposer=proposer, goal="oracle", sdt=sdt, setup="planner")
    refused = [s for s in ep.steps if s.validated is False]
    assert refused and ep.rejections == len(refused)
    assert all(not s.executed for s in refused)
    assert ep.executed_rejected() == []


def test_the_paper_small_drawer_is_the_one_the_fault_free_plan_reaches_for_and_nothing_runs_to_find_it(sdt, monkeypatch):
    import planner.episode as episode

    runs = []
    original = episode.EpisodeRunner.run
    monkeypatch.setattr(episode.EpisodeRunner, "run", lambda self: runs.append(1) or original(self))
    ep = solve(PAPER[3], faults="paper", goal="oracle", sdt=sdt)  # recep_small, aimed by the solver itself
    (fault,) = ep.faults
    fails = [f for f in ep.failures if f.grounded[0] == "PutObject"]
    assert fails and fails[0].grounded[2] in str(fault)  # the drawer the robot first reached for is the small one
    assert ep.success and runs == [1]  # one episode: the aim came from a plan, not from a run of its own


def test_an_oracle_goal_is_not_read_from_the_words(sdt, monkeypatch):
    import planner.context as context
    import planner.episode as episode

    def unread(*a, **k):  # noqa: ANN002, ANN003
        raise AssertionError("the instruction was read although the goal was given")

    monkeypatch.setattr(episode, "parse_goal", unread)
    monkeypatch.setattr(context, "parse_goal", unread)
    ep = solve(PAPER[11], goal="oracle", sdt=sdt)
    assert ep.success and ep.parsed_goal is None and ep.oracle_goal and "goal" not in ep.timings
