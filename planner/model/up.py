"""The ground task as a Unified Planning problem: Fast Downward, PDDL out, and the plan validator.

:func:`to_up_problem` states a :class:`~planner.model.compile.Task` in Unified Planning's model:

* one 0-ary boolean fluent per dynamic atom (``isOpen__Fridge_m0053_p0000_m0155__true``); the
  actions are ground already, so lifted predicates would only make Fast Downward ground again;
* one ``InstantaneousAction`` per ground action, its precondition as And/Or/Not;
* its effects, per atom, as two conditional effects over the pre-state (one that makes the atom
  true, one that makes it false), so they never conflict: delete-then-add, as ``Task.apply``;
* the world rules (``task.rules``) folded into the actions whose effects can change what a rule
  reads or writes: the rule's condition regressed through the action's effects (an atom holds after
  the action iff an effect whose condition holds adds it, or it held and no such effect deletes it),
  in ``Task.settle``'s order, and for three rounds where one rule's effect feeds another's condition;
* the goal formula as the goal.

For planners (``for_planners=True``: Fast Downward, the PDDL files) an atom that nothing reads is left
out (the hand's link to every receptacle it was never in), and a precondition whose DNF is large
("not inside any closed drawer" over fourteen drawers is 2^14 disjuncts, which Fast Downward's
translator would split into as many operators) is stated by its violation instead: the action sets
``precondition_violated`` where it did not hold, every action and the goal require it false, so the
valid plans are the same. The plan validator checks the faithful statement.

:func:`solve_with_up` runs a Unified Planning ``OneshotPlanner`` (Fast Downward by default) and
maps its plan back to the task's ground actions; the plan is replayed with ``Task.apply``, so a
disagreement between the two models is an error, not a silent wrong plan. :func:`validate_plan`
checks a plan with Unified Planning's sequential plan validator; :func:`write_pddl` writes the
domain and problem files with ``PDDLWriter``.
"""
from __future__ import annotations

import re
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from rdflib import Literal, URIRef

from planner.knowledge import local
from planner.model.compile import GroundAction, GroundRule, Task
from planner.model.formula import FALSE, Atom, Formula, atom, atoms_of, conj, disj, holds, neg, substitute
from planner.model.search import SearchFailed, SearchResult
from planner.model.sparql import CondEffect

SETTLE_ROUNDS = 3  # Task.settle's bound on rule rounds
# Fast Downward's invariant synthesis takes seconds on hundreds of 0-ary fluents and finds nothing a
# ground task needs; with it off the translator gives binary variables in ~0.1 s (its --help's advice).
FD_TRANSLATE_OPTIONS = ["--invariant-generation-max-candidates", "0"]


class ModelMismatch(RuntimeError):
    """A plan from Unified Planning that the task's own semantics (``Task.apply``) does not accept."""


def _env() -> Any:
    import unified_planning.shortcuts as ups

    env = ups.get_environment()
    env.credits_stream = None  # the engines' credits banner would go to stdout on every call
    return env


# ------------------------------------------------------------------------------------ names
_SIGN = str.maketrans({"+": "p", "-": "m", ".": "", "|": "_"})


def _clean(text: str) -> str:
    out = re.sub(r"[^A-Za-z0-9_]", "_", text.translate(_SIGN))
    return out if out[:1].isalpha() else "x" + out


def _term_name(task: Task, term: Any) -> str:
    if term == task.agent:
        return "agent"
    if term in task.ids:
        return _clean(task.ids[term])
    if isinstance(term, Literal):
        return _clean(str(term.toPython()).lower())
    if isinstance(term, URIRef):
        return _clean(local(term))
    return _clean(str(term))


class _Names:
    """Readable PDDL-safe names, unique case-insensitively (PDDL is case-insensitive)."""

    def __init__(self) -> None:
        self.used: set[str] = set()

    def __call__(self, base: str) -> str:
        name, k = base, 1
        while name.lower() in self.used:
            k += 1
            name = f"{base}_{k}"
        self.used.add(name.lower())
        return name


# ------------------------------------------------------------------------------------ regression
def _regress(f: Formula, val: Mapping[Atom, Formula]) -> Formula:
    """``f`` over the state after an action, as a formula over the state before it (``val``: the changed atoms)."""
    return substitute(f, val)


def _rule_atoms(r: GroundRule) -> set[Atom]:
    return {x for x, _ in atoms_of(r.cond)} | {x for x, _ in atoms_of(r.trigger)}


def post_values(task: Task, action: GroundAction, rules: Sequence[GroundRule] | None = None) -> dict[Atom, Formula]:
    """Each atom ``action`` may change (with the world's rules): its value after, as a formula over the pre-state."""
    rules = task.rules if rules is None else rules
    adds: dict[Atom, list[Formula]] = {}
    dels: dict[Atom, list[Formula]] = {}
    for ce in action.effects:
        for x in ce.add:
            adds.setdefault(x, []).append(ce.cond)
        for x in ce.delete:
            dels.setdefault(x, []).append(ce.cond)
    val: dict[Atom, Formula] = {}
    for x in set(adds) | set(dels):
        a, d = disj(adds.get(x, ())), disj(dels.get(x, ()))
        val[x] = disj([a, conj([atom(x), neg(d)])])
    if not rules:
        return val
    written = set().union(*(r.add | r.delete for r in rules))
    read = set().union(*(_rule_atoms(r) for r in rules))
    rounds = 1 if not (written & read) else SETTLE_ROUNDS  # independent rules: a second round repeats the first
    for _ in range(rounds):
        for r in rules:
            c = _regress(r.cond, val)
            if r.trigger is not True:
                c = conj([c, neg(r.trigger)])  # the trigger is read before the action, as Task.settle does
            if c is False:
                continue
            for x in r.delete - r.add:
                val[x] = conj([neg(c), val.get(x, atom(x))])
            for x in r.add:
                val[x] = disj([c, val.get(x, atom(x))])
    return {x: f for x, f in val.items() if f != atom(x)}


def rules_for(task: Task, action: GroundAction, unsettled: bool | None = None) -> list[GroundRule]:
    """The world rules ``action`` can set off: its effects touch what a rule reads or writes (closed over rule chains).

    Where the initial state is not settled (a rule's condition holds and its effect is missing), the
    first action of any kind sets the rule off, so then every rule goes with every action.
    """
    if not task.rules:
        return []
    if _unsettled_init(task) if unsettled is None else unsettled:
        return list(task.rules)
    touched = set().union(*(ce.add | ce.delete for ce in action.effects)) if action.effects else set()
    chosen: set[int] = set()
    grew = True
    while grew:
        grew = False
        for i, r in enumerate(task.rules):
            if i not in chosen and touched & (_rule_atoms(r) | r.add | r.delete):
                chosen.add(i)
                touched |= r.add | r.delete
                grew = True
    return [r for i, r in enumerate(task.rules) if i in chosen]


def _unsettled_init(task: Task) -> bool:
    return task.settle(task.init, task.init) != task.init


# ------------------------------------------------------------------------------------ the problem
class UPTask:
    """A task stated in Unified Planning, with the maps between the two."""

    def __init__(self, task: Task, problem: Any, fluents: dict[Atom, Any], actions: dict[str, GroundAction]) -> None:
        self.task = task
        self.problem = problem
        self.fluents = fluents
        self.actions = actions  # UP action name → ground action
        self.names = {id(a): n for n, a in actions.items()}

    def instance(self, a: GroundAction) -> Any:
        from unified_planning.plans import ActionInstance

        return ActionInstance(self.problem.action(self.names[id(a)]))


def to_up_problem(task: Task, name: str = "sdt_task", *, for_planners: bool = False) -> Any:
    """The task as a ``unified_planning.model.Problem`` (see the module docstring for the encoding).

    ``for_planners``: state a precondition whose disjunctive normal form is large by its violation
    (:func:`split_precondition`), so that Fast Downward's translator does not split it into
    exponentially many operators; the two problems have the same valid plans.
    """
    return build(task, name, for_planners=for_planners).problem


MAX_PRE_DNF = 16  # disjuncts Fast Downward may split one precondition into before its violation is stated instead


def dnf_size(f: Formula, positive: bool = True, cap: int = 1 << 20) -> int:
    """How many disjuncts the negation normal form of ``f`` (or of ``¬f``) has in DNF (capped)."""
    if f is True or f is False:
        return 1
    k = f[0]
    if k == "atom":
        return 1
    if k == "not":
        return dnf_size(f[1], not positive, cap)
    if (k == "and") == positive:  # a conjunction multiplies
        n = 1
        for x in f[1]:
            n = min(cap, n * dnf_size(x, positive, cap))
        return n
    return min(cap, sum(dnf_size(x, positive, cap) for x in f[1]))


def split_precondition(pre: Formula, bound: int = MAX_PRE_DNF) -> tuple[Formula, Formula]:
    """``pre`` as (kept, violated): ``pre ≡ kept ∧ ¬violated``, ``kept``'s DNF within ``bound`` where it can be.

    The conjuncts with the smallest DNF stay preconditions; each other conjunct moves to ``violated``,
    when its negation's DNF is the smaller of the two.
    """
    parts = list(pre[1]) if isinstance(pre, tuple) and pre[0] == "and" else [pre]
    kept: list[Formula] = []
    violated: list[Formula] = []
    size = 1
    for p in sorted(parts, key=lambda x: (dnf_size(x), str(x))):
        n = dnf_size(p)
        if size * n <= bound or dnf_size(p, positive=False) >= n:
            kept.append(p)
            size *= n
        else:
            violated.append(neg(p))
    return conj(kept), disj(violated)


def build(task: Task, name: str = "sdt_task", *, for_planners: bool = False) -> UPTask:
    from unified_planning.model import Fluent, InstantaneousAction, Problem

    original: Task = task
    origin: dict[int, GroundAction] = {}
    if for_planners:  # the text PDDLWriter and Fast Downward read grows with every action that can never apply
        task, origin = prune(task)
        if task.goal is False:
            raise SearchFailed("the goal is unreachable: no sequence of the SDT's actions and rules can make it true "
                               "(even ignoring what actions undo)", "unreachable")
    env = _env()
    em = env.expression_manager
    bool_t = env.type_manager.BoolType()
    names = _Names()
    fluents: dict[Atom, Any] = {}
    problem = Problem(_clean(name), env)

    def fluent(x: Atom) -> Any:
        f = fluents.get(x)
        if f is None:
            s, p, o = task.atoms[x] if isinstance(x, int) else x  # states may hold interned atom ids
            base = f"{_term_name(task, p)}__{_term_name(task, s)}"
            if not (isinstance(o, Literal) and o.toPython() is True):
                base += f"__{_term_name(task, o)}"
            f = Fluent(names(base), bool_t, environment=env)
            problem.add_fluent(f, default_initial_value=False)
            fluents[x] = f
        return f

    def expr(f: Formula) -> Any:
        if f is True or f is False:
            return em.TRUE() if f else em.FALSE()
        k = f[0]
        if k == "atom":
            return em.FluentExp(fluent(f[1]))
        if k == "not":
            return em.Not(expr(f[1]))
        parts = [expr(x) for x in f[1]]
        return em.And(parts) if k == "and" else em.Or(parts)

    read = read_atoms(task) if for_planners else None  # for planners, an atom nothing reads is left out
    for x in sorted(task.init, key=str):  # a fixed fluent order: the same task gives the same PDDL
        if read is None or x in read:
            fluent(x)
    violated = None  # the flag an action sets where its precondition did not hold (for_planners only)
    split = {id(a): split_precondition(a.pre) if for_planners else (a.pre, FALSE) for a in task.actions}
    if any(v is not False for _, v in split.values()):
        violated = Fluent(names("precondition_violated"), bool_t, environment=env)
        problem.add_fluent(violated, default_initial_value=False)
    actions: dict[str, GroundAction] = {}
    unsettled = bool(task.rules) and _unsettled_init(task)
    for a in task.actions:
        ua = InstantaneousAction(names(_clean("__".join([a.name, *(_term_name(task, x) for x in a.args)]))), _env=env)
        pre, bad = split[id(a)]
        if violated is not None:
            ua.add_precondition(em.Not(em.FluentExp(violated)))  # nothing follows a violated precondition
        if pre is not True:
            ua.add_precondition(expr(pre))
        if bad is not False:
            ua.add_effect(violated, em.TRUE(), expr(bad))
        for x, f in sorted(post_values(task, a, rules_for(task, a, unsettled)).items(), key=lambda kv: str(kv[0])):
            if read is not None and x not in read:
                continue
            make_true = substitute(f, {x: False})  # where it held already, adding it changes nothing
            make_false = neg(substitute(f, {x: True}))
            if make_true is not False:
                ua.add_effect(fluent(x), em.TRUE(), expr(make_true))
            if make_false is not False:
                ua.add_effect(fluent(x), em.FALSE(), expr(make_false))
        if for_planners and not any(e.fluent.fluent() != violated for e in ua.effects):
            continue  # it changes nothing anything reads (and PDDL has no action without an effect)
        problem.add_action(ua)
        actions[ua.name] = origin.get(id(a), a)
    for x in task.init:
        if x in fluents:
            problem.set_initial_value(fluents[x], True)
    if task.goal is not True:
        problem.add_goal(expr(task.goal))
    if violated is not None:
        problem.add_goal(em.Not(em.FluentExp(violated)))
    return UPTask(original, problem, fluents, actions)


def _relaxed(f: Formula, reached: set) -> bool:
    """``f`` under the delete relaxation: atoms of ``reached`` may hold, negations may hold."""
    if f is True or f is False:
        return f
    k = f[0]
    if k == "atom":
        return f[1] in reached
    if k == "not":
        return True
    return all(_relaxed(x, reached) for x in f[1]) if k == "and" else any(_relaxed(x, reached) for x in f[1])


def reachable_atoms(task: Task) -> set[Atom]:
    """The atoms some sequence of actions could make true, ignoring what actions delete (an over-approximation)."""
    reached = set(task.init)
    changed = True
    while changed:
        changed = False
        for a in task.actions:
            if not _relaxed(a.pre, reached):
                continue
            for ce in a.effects:
                if not ce.add <= reached and _relaxed(ce.cond, reached):
                    reached |= ce.add
                    changed = True
        for r in task.rules:
            if not r.add <= reached and _relaxed(r.cond, reached):
                reached |= r.add
                changed = True
    return reached


def prune(task: Task) -> tuple[Task, dict[int, GroundAction]]:
    """``task`` without what can never happen: atoms never reachable read as false, actions never applicable
    dropped (Fast Downward's translator does the same, after the PDDL text is written and parsed); with the
    map from each kept action (by ``id``) to the task's own."""
    reached = reachable_atoms(task)
    used = read_atoms(task)
    false = {x: False for x in used - reached}
    cut = (lambda f: substitute(f, false)) if false else (lambda f: f)  # noqa: E731
    kept: list[GroundAction] = []
    origin: dict[int, GroundAction] = {}
    for a in task.actions:
        pre = cut(a.pre)
        if pre is False or not _relaxed(pre, reached):
            continue
        effects = tuple(CondEffect(c, ce.add, ce.delete) for ce in a.effects
                        if (c := cut(ce.cond)) is not False and _relaxed(c, reached))
        b = GroundAction(a.name, a.args, pre, effects)
        kept.append(b)
        origin[id(b)] = a
    rules = [GroundRule(r.name, c, cut(r.trigger), r.add, r.delete) for r in task.rules
             if (c := cut(r.cond)) is not False]
    return replace(task, actions=kept, rules=rules, goal=cut(task.goal)), origin


def read_atoms(task: Task) -> set[Atom]:
    """The atoms some precondition, effect condition, rule or the goal reads: the others cannot change a plan."""
    out = {x for x, _ in atoms_of(task.goal)}
    for a in task.actions:
        out |= {x for x, _ in atoms_of(a.pre)}
        for ce in a.effects:
            out |= {x for x, _ in atoms_of(ce.cond)}
    for r in task.rules:
        out |= _rule_atoms(r)
    return out


_CACHE: list[tuple[Task, bool, UPTask]] = []


def _built(task: Task, for_planners: bool) -> UPTask:
    for t, mode, u in _CACHE:
        if t is task and mode == for_planners:
            return u
    u = build(task, for_planners=for_planners)
    _CACHE.insert(0, (task, for_planners, u))
    del _CACHE[8:]
    return u


# ------------------------------------------------------------------------------------ engines
def solve_with_up(task: Task, engine_name: str = "fast-downward", *, max_seconds: float = 60.0) -> SearchResult:
    """A plan for ``task`` from a Unified Planning OneshotPlanner, as the task's ground actions."""
    import unified_planning.shortcuts as ups
    from unified_planning.engines import PlanGenerationResultStatus as Status

    t0 = time.perf_counter()
    if holds(task.goal, task.init):
        return SearchResult([], 0, 0, time.perf_counter() - t0, engine=engine_name, states=[task.init])
    u = _built(task, True)
    _env()
    params = {"fast_downward_translate_options": FD_TRANSLATE_OPTIONS} if engine_name == "fast-downward" else {}
    with ups.OneshotPlanner(name=engine_name, params=params) as planner:
        if not planner.supports(u.problem.kind):  # e.g. fast-downward-opt: LM-cut has no conditional effects
            missing = [f for f in u.problem.kind.features if f not in planner.supported_kind().features]
            raise ValueError(f"engine {engine_name!r} cannot solve this task: it lacks {', '.join(sorted(missing))}; "
                             "fast-downward can")
        result = planner.solve(u.problem, timeout=max_seconds)
    if result.status in (Status.UNSOLVABLE_PROVEN, Status.UNSOLVABLE_INCOMPLETELY):
        raise SearchFailed(f"{engine_name}: the goal is unreachable from the current state", "unreachable")
    if result.status in (Status.TIMEOUT, Status.MEMOUT):
        raise SearchFailed(f"{engine_name}: no plan within its budget ({result.status.name})", "budget")
    if result.plan is None:
        raise RuntimeError(f"{engine_name} returned no plan: {result.status.name}")
    plan = [u.actions[ai.action.name] for ai in result.plan.actions]
    states = replay(task, plan)
    return SearchResult(plan, _expanded(result), 0, time.perf_counter() - t0, engine=engine_name, states=states)


def replay(task: Task, plan: Iterable[GroundAction]) -> list[frozenset]:
    """The states ``plan`` passes through under ``Task.apply``; :class:`ModelMismatch` where it breaks."""
    s = task.init
    states = [s]
    for k, a in enumerate(plan):
        if not holds(a.pre, s):
            raise ModelMismatch(f"step {k + 1} ({a.name} {' '.join(task.name(x) for x in a.args)}) is not applicable "
                                "under the task's semantics")
        s = task.apply(a, s)
        states.append(s)
    if not holds(task.goal, s):
        raise ModelMismatch("the plan does not reach the goal under the task's semantics")
    return states


def _expanded(result: Any) -> int:
    for m in getattr(result, "log_messages", None) or ():  # Fast Downward's own count, for the benchmark's table
        found = re.findall(r"Expanded (\d+) state", m.message)
        if found:
            return int(found[-1])
    return 0


def validate_plan(task: Task, plan_actions: Sequence[GroundAction]) -> bool:
    """Unified Planning's sequential plan validator on ``plan_actions`` for ``task``."""
    import unified_planning.shortcuts as ups
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.plans import SequentialPlan

    u = _built(task, False)  # the faithful statement: preconditions as they are
    plan = SequentialPlan([u.instance(a) for a in plan_actions], environment=u.problem.environment)
    with ups.PlanValidator(name="sequential_plan_validator") as validator:
        return validator.validate(u.problem, plan).status == ValidationResultStatus.VALID


# ------------------------------------------------------------------------------------ PDDL out
def write_pddl(task: Task, directory: str | Path, name: str = "sdt_task") -> tuple[Path, Path]:
    """``domain.pddl`` and ``problem.pddl`` for ``task`` in ``directory`` (created), by ``PDDLWriter``.

    The problem is the planner-friendly statement (``to_up_problem(..., for_planners=True)``).
    """
    from unified_planning.io import PDDLWriter

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    writer = PDDLWriter(build(task, name, for_planners=True).problem)
    domain, problem = out / "domain.pddl", out / "problem.pddl"
    writer.write_domain(str(domain))
    writer.write_problem(str(problem))
    return domain, problem


def run_fast_downward(domain: str | Path, problem: str | Path, *, timeout: float = 60.0) -> list[str]:
    """The plan (PDDL action names) that the Fast Downward build shipped in ``up_fast_downward`` finds for two PDDL files."""
    import importlib.resources
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp, importlib.resources.as_file(
            importlib.resources.files("up_fast_downward").joinpath("downward/fast-downward.py")) as driver:
        plan_file = Path(tmp) / "plan"
        cmd = [sys.executable, str(driver), "--plan-file", str(plan_file), "--alias", "lama-first",
               str(Path(domain).resolve()), str(Path(problem).resolve()), "--translate-options", *FD_TRANSLATE_OPTIONS]
        done = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=timeout)
        if not plan_file.exists():
            tail = (done.stdout + done.stderr).strip().splitlines()[-3:]
            raise SearchFailed(f"Fast Downward found no plan (exit {done.returncode}): {' | '.join(tail)}",
                               "unreachable" if done.returncode in (10, 11, 12) else "budget")
        return [line.strip()[1:-1].split()[0] for line in plan_file.read_text().splitlines()
                if line.startswith("(")]


def pddl_action_names(task: Task, name: str = "sdt_task") -> dict[str, GroundAction]:
    """The name each ground action has in :func:`write_pddl`'s files, so a plan from any PDDL planner maps back."""
    from unified_planning.io import PDDLWriter

    u = build(task, name, for_planners=True)
    writer = PDDLWriter(u.problem)
    writer.get_domain()  # the writer fixes its names while it writes
    return {writer.get_pddl_name(u.problem.action(n)): a for n, a in u.actions.items()}
