"""The planner searches the SDT's own action model: plans follow the ontology, and C_a and the model agree."""
from __future__ import annotations

import random

import pytest

from planner.goal.language import Goal, GoalError, Held, InReceptacle, ObjectVar, State
from planner.model.compile import compile_task
from planner.model.formula import Tests, atom, compiled, conj, disj, holds, neg
from planner.model.search import search
from sim.scenes import load_scene_metadata, list_scenes

SCRUB_RULE = """
@prefix sdt: <https://w3id.org/sdt-planner/ontology#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
sdt:CleanObject a owl:NamedIndividual, sdt:HighLevelAction ;
    rdfs:label "CleanObject" ; sdt:thorAction "CleanObject" ; sdt:arity 1 ;
    sdt:hasPrecondition [ a sdt:Precondition ; sdt:order 1 ; rdfs:label "object is dirtyable" ;
        sdt:askTemplate "ASK { ?object a sdt:DirtyableObject }" ; sdt:explanation "{object} cannot be cleaned" ] ,
      [ a sdt:Precondition ; sdt:order 2 ; rdfs:label "object is not in hand" ;
        sdt:askTemplate "ASK { ?object sdt:objectId ?id . FILTER NOT EXISTS { ?agent sdt:holds ?object } }" ;
        sdt:explanation "{object} is in the agent's hand" ] .
sdt:SpongeScrubbingRule a owl:NamedIndividual, sdt:InteractionRule ;
    rdfs:label "sponge scrubbing rule" ;
    rdfs:comment "A Dirtyable object becomes clean when scrubbed (CleanObject) with a DishSponge in hand." ;
    sdt:usesTool sdt:DishSponge ; sdt:appliesTo sdt:Dirtyable ; sdt:producesState sdt:Clean ;
    sdt:performedBy sdt:CleanObject ; sdt:priority 20 .
"""


@pytest.fixture()
def sdt():
    from planner.solver import default_sdt

    s = default_sdt()
    s.policies = frozenset()
    return s


def _scene_with(*types: str, twice: str | None = None) -> dict:
    for name in list_scenes():
        md = load_scene_metadata(name)
        present = [o["objectType"] for o in md["objects"]]
        if all(t in present for t in types) and (twice is None or present.count(twice) >= 2):
            return md
    pytest.skip(f"no scene has {types}")


def test_a_tool_rule_added_in_turtle_plans_with_its_own_action(tmp_path):
    from sdt_kg import SDT

    sdt = SDT.load(extra_turtle=[SCRUB_RULE])
    md = _scene_with("Mug", "DishSponge")
    for o in md["objects"]:
        if o["objectType"] == "Mug":
            o["isDirty"] = True
    sdt.load_scene(md)
    task = compile_task(sdt, Goal("Mug", ["Clean"]))
    plan = [(a.name, task.types[a.args[0]]) for a in search(task).plan]
    assert ("CleanObject", "Mug") in plan
    assert plan.index(("PickupObject", "DishSponge")) < plan.index(("CleanObject", "Mug"))
    assert all(name != "SliceObject" for name, _ in plan)


def test_a_goal_with_no_condition_is_an_error():
    with pytest.raises(GoalError):
        Goal(variables=[ObjectVar("o", "Apple")], conditions=[])


def test_look_goal_is_planned_as_holding_under_a_switched_on_lamp(sdt):
    md = _scene_with("DeskLamp", "Book")
    for o in md["objects"]:
        if o["objectType"] == "DeskLamp":
            o["isToggled"] = False
    sdt.load_scene(md)
    goal = Goal(variables=[ObjectVar("o", "Book"), ObjectVar("l", "DeskLamp")], conditions=[Held("o"), State("l", "On")])
    task = compile_task(sdt, goal)
    result = search(task)
    names = [a.name for a in result.plan]
    assert "PickupObject" in names and "ToggleObjectOn" in names
    assert holds(task.goal, result.states[-1])


def test_a_goal_needing_two_values_of_one_state_at_once_is_refused_before_the_search(sdt):
    from planner.model.search import SearchFailed, exclusive_goal_atoms

    sdt.load_scene(_scene_with("Tomato", "Fridge", "Microwave"))
    task = compile_task(sdt, Goal("Tomato", ["Cold", "Hot"]))  # temperature takes one value: the rules producing each delete the other
    assert exclusive_goal_atoms(task) is not None
    with pytest.raises(SearchFailed) as exc:
        search(task, max_expansions=50)  # refused before any expansion, not at the budget
    assert exc.value.reason == "unreachable"
    assert exclusive_goal_atoms(compile_task(sdt, Goal("Tomato", ["Cold"]))) is None


def test_two_objects_of_one_type_are_distinct(sdt):
    md = _scene_with("CD", "Drawer", twice="CD")
    sdt.load_scene(md)
    goal = Goal.build({"a": "CD", "b": "CD", "d": "Drawer"}, [InReceptacle("a", "d"), InReceptacle("b", "d")])
    task = compile_task(sdt, goal)
    plan = search(task).plan
    put = {a.args[0] for a in plan if a.name == "PutObject"}
    assert len({task.types[x] for x in put}) == 1 and len(put) >= 2


def test_ca_and_the_planning_model_agree_on_random_states_in_twenty_scenes(sdt):
    """Preconditions are compiled from the C_a templates: the gate and the model agree (≥ 99%).

    States come from short random walks in the emulator (each step one the gate allows); the actions
    checked are half random (action, objects) tuples and half actions the model calls applicable.
    """
    from sim.emulator import Emulator

    rng = random.Random(7)
    names = list_scenes()
    scenes = [names[i] for i in sorted(rng.sample(range(len(names)), 20))]
    agree = total = 0
    misses: list[str] = []
    for scene in scenes:
        emu = Emulator()
        emu.reset(scene)
        md = emu.last_event.metadata
        pickable = [o["objectId"] for o in md["objects"] if o.get("pickupable")]
        if not pickable:
            continue
        target = rng.choice(pickable)
        extra = rng.sample(sorted(o["objectId"] for o in md["objects"]), min(8, len(md["objects"])))
        for step in range(4):
            sdt.load_scene(emu.last_event.metadata)
            task = compile_task(sdt, Goal.build({"o": target.split("|", 1)[0]}, [Held("o")]), extra_objects=extra)
            objs = [x for x in task.ids if x not in task.placeholders]
            arity = {a.name: len(a.args) for a in task.actions}
            ground = {(a.name, a.args): a for a in task.actions}
            applicable = [a for a in task.actions if holds(a.pre, task.init) and not any(x in task.placeholders for x in a.args)]
            picks = []
            for _ in range(8):
                name = rng.choice(sorted(arity))
                if len(objs) >= arity[name]:
                    picks.append((name, tuple(rng.sample(objs, arity[name]))))
            picks += [(a.name, a.args) for a in rng.sample(applicable, min(8, len(applicable)))]
            for name, args in picks:
                ids = [task.ids[x] for x in args]
                gate = sdt.check(name, *ids).valid
                g = ground.get((name, args))
                model = holds(g.pre, task.init) if g is not None else False
                total += 1
                if gate == model:
                    agree += 1
                elif len(misses) < 5:
                    misses.append(f"{scene} step {step} {name} {ids}: C_a {gate}, model {model}")
            if not applicable:
                break
            a = rng.choice(applicable)  # move the world on with a step the gate allows
            ids = [task.ids[x] for x in a.args]
            kwargs = {"objectId": ids[-1]} if ids else {}
            emu.step(dict(action=a.name, forceAction=True, **kwargs))
    rate = agree / total
    print(f"C_a vs planning model: {agree}/{total} = {rate:.1%} agree")
    assert total >= 600
    assert rate >= 0.99, misses


def test_compiled_formulas_agree_with_holds_on_random_formulas_and_states() -> None:
    rng = random.Random(7)

    def formula(depth: int):
        r = rng.random()
        if depth == 0 or r < 0.3:
            return atom(rng.randrange(6))
        if r < 0.45:
            return neg(formula(depth - 1))
        parts = [formula(depth - 1) for _ in range(rng.randrange(1, 5))]
        return (conj if rng.random() < 0.5 else disj)(parts)

    tests = Tests()
    for _ in range(2000):
        f = formula(4)
        test = tests(f)
        assert tests(f) is test  # built once per formula object
        for _ in range(6):
            state = frozenset(i for i in range(6) if rng.random() < 0.5)
            assert test(state) == holds(f, state) == test(set(state))
    def literal():
        a = atom(rng.randrange(12))
        return a if rng.random() < 0.75 else neg(a)

    for _ in range(300):  # a goal-sized disjunction of conjunctions (the indexed form)
        parts = [conj([literal() for _ in range(rng.randrange(1, 5))]) for _ in range(rng.randrange(16, 60))]
        parts += [literal() for _ in range(rng.randrange(0, 3))] + [disj([literal(), conj([literal(), literal()])])]
        f = disj(parts)
        test = compiled(f)
        for _ in range(10):
            state = frozenset(i for i in range(12) if rng.random() < 0.6)
            assert test(state) == holds(f, state)
    for f in (True, False, ("and", ()), ("or", ()), ("and", (True, atom(1))), ("or", (False, atom(1)))):
        for state in (frozenset(), frozenset({1})):
            assert compiled(f)(state) == holds(f, state)


def _toy(actions, init, goal):  # type: ignore[no-untyped-def]
    from planner.model.compile import Task

    return Task(frozenset(init), goal, actions, [], {}, {}, "agent")


def test_the_heuristic_counts_what_a_negative_condition_demands_not_inside_a_closed_box_means_open_it() -> None:
    from planner.model.compile import GroundAction
    from planner.model.search import _Relaxed
    from planner.model.sparql import CondEffect

    closed, inside, held, opened = ("box", "open", "false"), ("x", "in", "box"), ("agent", "holds", "x"), ("box", "open", "true")
    open_box = GroundAction("Open", ("box",), atom(closed), (CondEffect(True, frozenset({opened}), frozenset({closed})),))
    # taking x needs it not inside a closed box: a negated conjunction, which a relaxation that drops negations ignores
    take = GroundAction("Take", ("x",), neg(conj([atom(closed), atom(inside)])),
                        (CondEffect(True, frozenset({held}), frozenset({inside})),))
    task = _toy([open_box, take], {closed, inside}, atom(held))
    h, helpful = _Relaxed(task).h(task.init)
    assert h == 2 and helpful == {0}  # open, then take; only the opening applies now
    assert [a.name for a in search(task).plan] == ["Open", "Take"]
    outside = _toy([open_box, take], {closed}, atom(held))  # x is not in the box: nothing to open
    assert _Relaxed(outside).h(outside.init) == (1.0, {1})


def test_the_heuristic_takes_the_goal_way_with_the_cheapest_relaxed_plan_among_those_reached_together() -> None:
    from planner.model.compile import GroundAction
    from planner.model.search import _Relaxed
    from planner.model.sparql import CondEffect

    a_ready, a_done = ("a", "ready", "true"), ("a", "done", "true")
    b_step = ("b", "step", "true")
    # two ways to the goal, both one layer away: "a" takes one action; "b" takes two actions in parallel
    acts = [GroundAction("FinishA", ("a",), atom(a_ready), (CondEffect(True, frozenset({a_done}), frozenset()),)),
            GroundAction("StepB", ("b",), True, (CondEffect(True, frozenset({b_step}), frozenset()),)),
            GroundAction("StepB2", ("b",), True, (CondEffect(True, frozenset({("b", "step2", "true")}), frozenset()),))]
    goal = disj([conj([atom(b_step), atom(("b", "step2", "true"))]), atom(a_done)])
    task = _toy(acts, {a_ready}, goal)
    assert _Relaxed(task).h(task.init)[0] == 1  # the way through "a", though the goal lists "b" first


def _needed_everywhere(task, plan) -> list[int]:  # type: ignore[no-untyped-def]
    """Indexes of actions the goal does not need: dropping one (and whatever then cannot apply) still reaches it."""
    at_goal, idle = task.tests(task.goal), []
    for i in range(len(plan)):
        state = task.init
        for k, a in enumerate(plan):
            if k != i and task.tests(a.pre)(state):
                state = task.apply(a, state)
        if at_goal(state):
            idle.append(i)
    return idle


def test_a_searched_plan_has_no_action_the_goal_does_not_need(monkeypatch):
    import planner.model.engines as engines
    import planner.model.search as search_mod
    from planner.solver import solve
    from sim.alfred.tasks import iter_paper_tasks

    searched = []
    original = search_mod.search

    def recording(task, **kw):  # type: ignore[no-untyped-def]
        r = original(task, **kw)
        searched.append((task, r.plan))
        return r

    engines.engine_names()  # the built-in engines registered
    monkeypatch.setitem(engines._ENGINES, "gbfs", recording)
    import planner.model.planner as planner_mod

    monkeypatch.setattr(planner_mod, "_SEARCHES", {})  # searched here, not served from an earlier test's search
    # paper task 4, a heated apple slice: greedy search had carried the apple out of the fridge to cut it
    task = next(t for t in iter_paper_tasks() if t.paper_task_id == 4)
    ep = solve(task, faults="paper", goal="oracle")
    assert ep.success and searched
    for t, plan in searched:
        assert _needed_everywhere(t, plan) == [], [a.name for a in plan]
