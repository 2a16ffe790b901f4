"""The ground task in Unified Planning: the encoding agrees with ``Task.apply``, the in-process plans pass UP's
plan validator, Fast Downward solves one task per ALFRED type (directly and from the exported PDDL)."""
from __future__ import annotations

import itertools

import pytest

from planner.model.compile import GroundAction, GroundRule, Task
from planner.model.formula import TRUE, atom, conj, disj, holds, neg
from planner.model.sparql import CondEffect

from planner.model import up  # noqa: E402  (unified-planning and up-fast-downward are dependencies: no skip)

# one small valid_seen trajectory per ALFRED task type (few relevant objects: quick to ground and solve)
ONE_PER_TYPE = {
    "look_at_obj_in_light": "look_at_obj_in_light-BaseballBat-None-DeskLamp-303/trial_T20190907_060414_846460",
    "pick_and_place_simple": "pick_and_place_simple-Book-None-Sofa-229/trial_T20190907_042856_259139",
    "pick_and_place_with_movable_recep": "pick_and_place_with_movable_recep-AppleSliced-Plate-Fridge-13/trial_T20190919_001342_371546",
    "pick_clean_then_place_in_recep": "pick_clean_then_place_in_recep-ButterKnife-None-CounterTop-8/trial_T20190909_105559_983897",
    "pick_cool_then_place_in_recep": "pick_cool_then_place_in_recep-Apple-None-GarbageCan-2/trial_T20190906_195943_081289",
    "pick_heat_then_place_in_recep": "pick_heat_then_place_in_recep-Apple-None-DiningTable-26/trial_T20190907_060234_011675",
    "pick_two_obj_and_place": "pick_two_obj_and_place-Book-None-Desk-313/trial_T20190908_125930_920681",
}


# ------------------------------------------------------------------------------------ a toy task
IN, CLOSED, COLD, OPEN_, WET, CLEAN = (("apple", "in", "fridge"), ("fridge", "closed", True), ("apple", "cold", True),
                                        ("fridge", "open", True), ("apple", "wet", True), ("apple", "clean", True))


def _toy(rules: list[GroundRule]) -> Task:
    put = GroundAction("Put", ("apple", "fridge"), neg(atom(IN)), (CondEffect(TRUE, frozenset({IN}), frozenset()),))
    close = GroundAction("Close", ("fridge",), atom(OPEN_),
                         (CondEffect(TRUE, frozenset({CLOSED}), frozenset({OPEN_})),))
    open_ = GroundAction("Open", ("fridge",), atom(CLOSED),
                         (CondEffect(TRUE, frozenset({OPEN_}), frozenset({CLOSED})),))
    # delete-then-add under two conditions at once: "wet" is deleted by one effect and added by another
    shake = GroundAction("Shake", ("apple",), TRUE, (CondEffect(atom(IN), frozenset(), frozenset({WET})),
                                                    CondEffect(atom(CLOSED), frozenset({WET}), frozenset())))
    return Task(frozenset({OPEN_}), conj([atom(COLD), atom(OPEN_)]), [put, close, open_, shake], rules, {}, {}, "agent")


COOL = GroundRule("cool", conj([atom(IN), atom(CLOSED)]), TRUE, frozenset({COLD}), frozenset())
RINSE = GroundRule("rinse", atom(COLD), TRUE, frozenset({WET}), frozenset())  # reads what COOL writes: a chain
DRY = GroundRule("dry", atom(WET), TRUE, frozenset({CLEAN}), frozenset({WET}))  # and a third link that undoes one


def _states(task: Task) -> list[frozenset]:
    atoms = sorted({IN, CLOSED, COLD, OPEN_, WET, CLEAN}, key=str)
    return [frozenset(a for a, on in zip(atoms, bits) if on) for bits in itertools.product((0, 1), repeat=len(atoms))]


@pytest.mark.parametrize("rules", [[], [COOL], [COOL, RINSE], [COOL, RINSE, DRY]], ids=["none", "one", "chain", "chain3"])
def test_regressed_effects_equal_task_apply_in_every_state(rules):
    task = _toy(rules)
    for a in task.actions:
        post = up.post_values(task, a, task.rules)
        touched = up.rules_for(task, a)
        post_touched = up.post_values(task, a, touched)
        for s in _states(task):
            after = task.apply(a, s)
            for x in {IN, CLOSED, COLD, OPEN_, WET, CLEAN}:
                assert holds(post.get(x, atom(x)), s) == (x in after), (a.name, sorted(s), x)
                if task.settle(s, s) == s:  # settled states: the rules the action can set off are enough
                    assert holds(post_touched.get(x, atom(x)), s) == (x in after), (a.name, sorted(s), x)


def test_rule_is_folded_into_the_action_that_makes_its_condition_true_and_validated_by_up():
    task = _toy([COOL])
    put, close, open_ = task.actions[:3]
    assert [r.name for r in up.rules_for(task, close)] == ["cool"]
    assert up.rules_for(task, task.actions[3]) == []  # Shake touches nothing the rule reads or writes
    plan = [put, close, open_]
    assert holds(task.goal, up.replay(task, plan)[-1])
    assert up.validate_plan(task, plan)
    assert not up.validate_plan(task, [close, open_])  # nothing in the fridge: never cold
    assert not up.validate_plan(task, [put, open_])  # Open needs the fridge closed


def test_fast_downward_solves_the_toy_task_with_its_world_rule():
    task = _toy([COOL])
    r = up.solve_with_up(task)
    assert r.engine == "fast-downward"
    assert [a.name for a in r.plan] == ["Put", "Close", "Open"]
    assert holds(task.goal, r.states[-1])


def test_unreachable_goal_is_a_typed_search_failure():
    from planner.model.search import SearchFailed

    task = _toy([])  # no rule: nothing makes the apple cold
    with pytest.raises(SearchFailed) as exc:
        up.solve_with_up(task)
    assert exc.value.reason == "unreachable"


def test_large_negated_precondition_is_stated_by_its_violation_with_the_same_valid_plans():
    pairs = [((f"d{i}", "closed", True), ("knife", "in", f"d{i}")) for i in range(14)]
    pre = neg(disj(conj([atom(c), atom(i)]) for c, i in pairs))  # "not inside a closed drawer": 2^14 disjuncts
    assert up.dnf_size(pre) == 2 ** 14
    kept, violated = up.split_precondition(pre)
    assert kept is TRUE and up.dnf_size(violated) == 14
    held = ("agent", "holds", "knife")
    pick = GroundAction("Pick", ("knife",), pre, (CondEffect(TRUE, frozenset({held}), frozenset()),))
    opens = [GroundAction("Open", (f"d{i}",), atom(c), (CondEffect(TRUE, frozenset(), frozenset({c})),))
             for i, (c, _) in enumerate(pairs)]
    c3, i3 = pairs[3]
    task = Task(frozenset({c3, i3}), atom(held), [pick, *opens], [], {}, {}, "agent")
    assert not up.validate_plan(task, [pick])
    assert up.validate_plan(task, [opens[3], pick])
    r = up.solve_with_up(task)
    assert [a.name for a in r.plan] == ["Open", "Pick"] and r.plan[0].args == ("d3",)


# ------------------------------------------------------------------------------------ ALFRED tasks
@pytest.fixture(scope="module")
def alfred_tasks():
    import sdt_kg.conditions as conditions
    from planner.goal.oracle import goal_from_pddl
    from planner.knowledge import Knowledge
    from planner.model.compile import compile_task
    from planner.solver import default_sdt
    from sim.alfred.initial_state import build_initial_state
    from sim.alfred.tasks import load_compact_valid_seen

    sdt = default_sdt()
    sdt.policies = conditions.policies_of(sdt.actions, "alfred")
    knowledge = Knowledge.of(sdt)
    by_key = {t.key: t for t in load_compact_valid_seen()}
    out = {}
    for task_type, key in ONE_PER_TYPE.items():
        t = by_key[key]
        assert t.task_type == task_type
        sdt.load_scene(build_initial_state(t).metadata)
        goal = goal_from_pddl(t.pddl_params, t.task_type, knowledge)
        produced = frozenset(s for s in goal.states if not knowledge.transforms(s))  # as planner/episode.py does
        out[task_type] = compile_task(sdt, goal, policies=sdt.policies, produced=produced)
    return out


@pytest.mark.parametrize("task_type", sorted(ONE_PER_TYPE))
def test_in_process_plan_is_valid_per_up_validator_and_fast_downward_reaches_the_goal(alfred_tasks, task_type):
    from planner.model.search import search

    task = alfred_tasks[task_type]
    plan = search(task).plan
    assert plan, "the goal should not hold in the initial state"
    assert up.validate_plan(task, plan)
    assert not up.validate_plan(task, plan[1:])  # the validator does reject: the first step is needed
    fd = up.solve_with_up(task)
    assert fd.engine == "fast-downward" and fd.plan
    assert holds(task.goal, up.replay(task, fd.plan)[-1])
    assert up.validate_plan(task, fd.plan)


@pytest.mark.parametrize("task_type", sorted(ONE_PER_TYPE))
def test_exported_pddl_is_solved_by_the_shipped_fast_downward_and_its_plan_maps_back(alfred_tasks, task_type, tmp_path):
    task = alfred_tasks[task_type]
    domain, problem = up.write_pddl(task, tmp_path)
    assert domain.read_text().startswith("(define (domain") and problem.read_text().startswith("(define (problem")
    names = up.pddl_action_names(task)
    plan = [names[n] for n in up.run_fast_downward(domain, problem)]
    assert plan and holds(task.goal, up.replay(task, plan)[-1])


def test_exported_pddl_round_trips_through_pddl_reader(tmp_path):
    from unified_planning.io import PDDLReader

    task = _toy([COOL])
    domain, problem = up.write_pddl(task, tmp_path)
    parsed = PDDLReader().parse_problem(str(domain), str(problem))
    assert len(parsed.goals) == 1
    names = up.pddl_action_names(task)
    assert {a.name for a in parsed.actions} == set(names)
    assert sorted(a.name for a in names.values()) == ["Close", "Open", "Put"]  # Shake changes nothing read


def test_onto_export_format_pddl_writes_files_fast_downward_solves(tmp_path, capsys):
    from planner.cli import main

    out = tmp_path / "heat"
    assert main(["onto", "export", "--format", "pddl", "--alfred", ONE_PER_TYPE["pick_heat_then_place_in_recep"],
                 "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().err
    plan = up.run_fast_downward(out / "domain.pddl", out / "problem.pddl")
    assert any(n.startswith("toggleobjecton__microwave") for n in plan)


@pytest.mark.parametrize("argv, says", [
    (["--scene", "FloorPlan1", "--goal", "{bad"], "--goal is not JSON"),
    (["--scene", "FloorPlan1"], "needs both --scene S and --goal GOAL"),
    (["--goal", '{"object_type": "Apple", "states": ["Cold"]}'], "needs both --scene S and --goal GOAL"),
])
def test_onto_export_format_pddl_bad_input_exits_2_saying_what_is_expected(tmp_path, capsys, argv, says):
    from planner.cli import main

    assert main(["onto", "export", "--format", "pddl", *argv, "-o", str(tmp_path)]) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "domain.pddl").exists()


def test_engine_without_conditional_effects_is_refused_naming_what_it_lacks():
    with pytest.raises(ValueError, match="CONDITIONAL_EFFECTS"):
        up.solve_with_up(_toy([COOL]), "fast-downward-opt")


def test_planner_statement_drops_actions_that_can_never_apply_and_maps_plans_to_the_tasks_own_actions():
    task = _toy([COOL])
    ghost = ("ghost", "held", True)  # nothing ever adds it
    task.actions.append(GroundAction("Haunt", ("ghost",), atom(ghost), (CondEffect(TRUE, frozenset({COLD}), frozenset()),)))
    assert ghost not in up.reachable_atoms(task) and COLD in up.reachable_atoms(task)
    pruned, origin = up.prune(task)
    assert [a.name for a in pruned.actions] == ["Put", "Close", "Open", "Shake"]
    # Shake only changes "wet", which nothing reads: planners do not see it either
    assert len(up.to_up_problem(task, for_planners=True).actions) == 3 and len(up.to_up_problem(task).actions) == 5
    plan = up.solve_with_up(task).plan
    assert all(any(a is b for b in task.actions) for a in plan)
