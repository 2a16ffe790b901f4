"""The in-process engine: greedy best-first search with the FF heuristic over a ground :class:`Task`.

It plans on exactly the task that :mod:`planner.model.up` hands to Unified Planning (the same
ground actions, effects and world rules); the tests check its plans with Unified Planning's
plan validator. It serves the hot path because it skips a process start and the PDDL
round trip.

>>> from planner.model.compile import GroundAction, Task
>>> from planner.model.formula import atom, conj
>>> from planner.model.sparql import CondEffect
>>> a, b = ("x", "at", "a"), ("x", "at", "b")
>>> move = GroundAction("Go", ("b",), atom(a), (CondEffect(True, frozenset({b}), frozenset({a})),))
>>> t = Task(frozenset({a}), atom(b), [move], [], {}, {}, "agent")
>>> [x.name for x in search(t).plan]
['Go']
"""
from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

from rdflib import Literal

from planner.model.compile import GroundAction, Task, always_true
from planner.model.formula import holds, positive_dnf, relaxed_dnf

_GOAL = ("__goal__", "", "")
ELIMINATE_UP_TO = 60  # plan length up to which redundant actions are looked for (quadratic in the length)
WEIGHT = 5.0  # of the heuristic in f = g + WEIGHT·h (measured on valid_seen: 2 stalls on plateaus, 5 does not)


class SearchFailed(RuntimeError):
    """No plan: the goal is unreachable in the task, or the search ran out of its budget."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason  # "unreachable" | "budget"


@dataclass
class SearchResult:
    plan: list[GroundAction]
    expanded: int
    generated: int
    seconds: float
    engine: str = "gbfs"
    states: list[frozenset] = field(default_factory=list, repr=False)


def complements(task: Task) -> dict[Any, Any]:
    """Boolean atoms whose opposite the task can hold: (x, p, true) ↔ (x, p, false)."""
    possible = set(task.init)
    for a in task.actions:
        for ce in a.effects:
            possible |= ce.add
    for r in task.rules:
        possible |= r.add
    out = {}
    table = task.atoms
    for i in possible:
        s, p, o = table[i] if table else i
        if isinstance(o, Literal) and isinstance(o.toPython(), bool):
            other = task.atom_ids.get((s, p, Literal(not o.toPython()))) if table else (s, p, Literal(not o.toPython()))
            if other is not None and other in possible:
                out[other] = i
    return out


def _not(i: Any) -> Any:
    """The relaxation's atom for "atom ``i`` does not hold": for an interned task's atom id, a negative int (an
    int, not a tuple: the relaxation's sets must iterate in the same order in every process, whatever its
    string hash seed); for a task of plain atoms, a tagged tuple."""
    return -1 - i if type(i) is int else ("¬", i)


_DERIVED = -(1 << 40)  # the relaxation's derived atoms count down from here, below every ``_not(i)``


class _Negations:
    """What "does not hold" means to the relaxation, built once per formula.

    A negated atom is its boolean complement where the task has one (``isOpen false`` for "not open"), else
    an atom of its own that holds where the atom does not and that whatever deletes the atom adds (the usual
    compilation of negative conditions). A negated compound is a derived atom with free rules: "not (A or B)"
    from "not A" and "not B" together, "not (A and B)" from either. So "not inside a closed receptacle" stays
    a condition the relaxation must meet (open it, or take the object out) without a product of choices
    over every receptacle.
    """

    def __init__(self, complement: Mapping[Any, Any]) -> None:
        self.complement = complement
        self.atoms: set[Any] = set()  # negated atoms without a complement
        self.rules: list[tuple[frozenset, Any]] = []  # (needed atoms, derived atom): free rules
        self._done: dict[Any, Any] = {}
        self._next = _DERIVED

    def __call__(self, g: Any) -> Any:
        hit = self._done.get(g)
        if hit is not None or g in self._done:
            return hit
        if g is True:
            out = self._fresh()  # "not true": an atom no rule derives, never reached
        elif g is False:
            out = None  # "not false" always holds: the condition is dropped
        elif g[0] == "atom":
            out = self.complement.get(g[1])
            if out is None:
                self.atoms.add(g[1])
                out = _not(g[1])
        else:
            out = self._fresh()
            self._done[g] = out  # before the parts: a formula never contains itself, but keep the walk finite
            if g[0] == "not":  # not (not h) is h: derived from each relaxed way of h
                for d in relaxed_dnf(g[1], self):
                    self.rules.append((d, out))
            elif g[0] == "or":  # not (A or B): not A and not B
                parts = [self(x) for x in g[1]]
                self.rules.append((frozenset(x for x in parts if x is not None), out))
            else:  # not (A and B): not A, or not B
                for x in g[1]:
                    y = self(x)
                    self.rules.append((frozenset() if y is None else frozenset({y}), out))
        self._done[g] = out
        return out

    def _fresh(self) -> int:
        self._next -= 1
        return self._next

    def copy(self) -> "_Negations":
        """An independent copy: what a task's goal and rules add to it leaves the remembered one as it was."""
        out = _Negations(self.complement)
        out.atoms, out.rules, out._done, out._next = set(self.atoms), list(self.rules), dict(self._done), self._next
        return out


_OPS_CACHE: dict[Any, tuple[list, _Negations]] = {}  # the relaxed actions of the last task's actions, see _Relaxed


class _Relaxed:
    """Relaxed operators (precondition set → add set) for the FF heuristic, negative conditions compiled in."""

    def __init__(self, task: Task) -> None:
        comp = complements(task)
        # the relaxation reads the complements too, and they depend on the initial state as well as the actions:
        # a remembered one serves only an equal pairing (else what one episode planned would depend on the last)
        key = (task.action_key, frozenset(comp.items())) if task.action_key is not None else None
        hit = _OPS_CACHE.get(key) if key is not None else None
        if hit is None:
            negs = _Negations(comp)
            # per action: (its index, its precondition's ways, per effect: (its condition's ways, add, delete))
            shapes = [(k, relaxed_dnf(a.pre, negs), [(relaxed_dnf(ce.cond, negs), ce.add, ce.delete) for ce in a.effects])
                      for k, a in enumerate(task.actions)]
            hit = (shapes, negs)
            if key is not None:
                _OPS_CACHE.clear()
                _OPS_CACHE[key] = hit
        shapes, cached = hit
        negs = cached.copy()  # the goal and the rules add their own negations
        rules = [(relaxed_dnf(r.cond, negs), r.add, r.delete) for r in task.rules]
        goals = relaxed_dnf(task.goal, negs)
        pres: list[frozenset] = []
        adds: list[frozenset] = []
        costs: list[int] = []
        owner: list[int] = []
        negated = negs.atoms

        def made(add: frozenset, delete: frozenset) -> frozenset:
            gone = delete & negated
            return add | frozenset(_not(x) for x in gone) if gone else add

        for k, pre_ways, effects in shapes:
            for pre in pre_ways:
                for cond_ways, add, delete in effects:
                    out = made(add, delete)
                    if out:
                        for cond in cond_ways:
                            pres.append(pre | cond)
                            adds.append(out)
                            costs.append(1)
                            owner.append(k)
        for cond_ways, add, delete in rules:
            out = made(add, delete)
            for cond in cond_ways:
                pres.append(cond)
                adds.append(out)
                costs.append(0)
                owner.append(-1)
        for need, derived in negs.rules:
            pres.append(need)
            adds.append(frozenset({derived}))
            costs.append(0)
            owner.append(-2)  # a derived "does not hold": true in a state when its rule's atoms are
        first_goal = len(pres)
        for g in goals:
            pres.append(g)
            adds.append(frozenset({_GOAL}))
            costs.append(0)
            owner.append(-1)
        self.goal_ops = range(first_goal, len(pres))
        self.negs = tuple(negated)
        self.owner = owner
        self.pres, self.adds, self.costs = pres, adds, costs
        self.by_atom: dict[Any, list[int]] = {}
        for i, p in enumerate(pres):
            for x in p:
                self.by_atom.setdefault(x, []).append(i)
        self.empty = [i for i, p in enumerate(pres) if not p]
        self.unsat0 = [len(p) for p in pres]

    def holding(self, state: frozenset) -> set[Any]:
        """``state`` with the relaxation's "does not hold" atoms of negated atoms that are true in it."""
        out = set(state)
        out.update(_not(x) for x in self.negs if x not in state)
        return out

    def h(self, state: frozenset) -> tuple[float, set[int]]:
        """The FF heuristic and its helpful actions: a relaxed plan extracted from the layered relaxed
        planning graph (an atom's supporter is the first operator that reaches it; actions cost 1, the
        world's rules 0)."""
        reached = self.holding(state)
        sup: dict[Any, int] = {}
        unsat = list(self.unsat0)
        get, adds, costs = self.by_atom.get, self.adds, self.costs
        layer = list(reached)
        ready = list(self.empty)
        now: set[Any] | None = None  # what holds in the state itself, derived atoms included (the first layer)
        while layer or ready:
            nxt: list[Any] = []
            k = 0
            while True:
                for x in itertools.islice(layer, k, None):  # the layer grows only below, with what free rules add
                    for i in get(x, ()):
                        u = unsat[i] - 1
                        unsat[i] = u
                        if not u:
                            ready.append(i)
                k = len(layer)
                if not ready:
                    break
                for i in ready:
                    into = layer if costs[i] == 0 else nxt
                    for y in adds[i]:
                        if y not in reached:
                            reached.add(y)
                            sup[y] = i
                            into.append(y)
                ready = []
            if now is None:  # the first layer: the state and what free rules derive from it
                now = set(layer)
            if _GOAL in reached:
                # of the ways of the goal reached in this layer, the one with the cheapest relaxed plan (the first
                # reached can take another object the long way: a second plate, where the one at hand is heated)
                cost, ops = min((self._relaxed_plan(sup, i) for i in self.goal_ops if not unsat[i]), key=lambda r: r[0])
                return cost, {self.owner[i] for i in ops if self.owner[i] >= 0 and self.pres[i] <= now}
            layer = nxt
        return float("inf"), set()

    def _relaxed_plan(self, sup: dict[Any, int], way: int) -> tuple[float, set[int]]:
        """The relaxed plan reaching the goal's ``way`` (an operator of :attr:`goal_ops`): its cost and its operators."""
        ops: set[int] = {way}
        stack = list(self.pres[way])
        while stack:
            x = stack.pop()
            if x not in sup:  # true in the state (a "does not hold" atom too), or never reached
                continue
            i = sup[x]
            if i in ops:
                continue
            ops.add(i)
            stack.extend(self.pres[i])
        return float(sum(self.costs[i] for i in ops)), ops


def exclusive_goal_atoms(task: Task) -> tuple[Any, Any] | None:
    """Two atoms that every way of meeting the goal needs at once and that no reachable state holds together.

    Only atoms about one subject and property with two values are tried (a Tomato both Cold and Hot). They
    exclude each other when the initial state does not hold both, no action or rule adds both, and whatever
    adds one deletes the other: then no sequence of steps makes both true (PDDL's mutex invariant). None
    when the goal has a way out or nothing is proven."""
    f = task.goal
    if f is True or f is False:
        return None
    atom_of = task.atom if task.atoms else (lambda i: i)
    pairs_per_disjunct = []
    for d in (f[1] if f[0] == "or" else (f,)):
        parts = d[1] if d is not True and d is not False and d[0] == "and" else (d,)
        by_sp: dict[tuple[Any, Any], list[Any]] = {}
        for x in parts:
            if x is True or x is False or x[0] not in ("atom", "not"):
                return None
            if x[0] == "atom":
                s, p, _ = atom_of(x[1])
                by_sp.setdefault((s, p), []).append(x[1])
        pairs = [(a, b) for group in by_sp.values() if len(group) > 1 for a, b in itertools.combinations(sorted(group, key=str), 2)]
        if not pairs:
            return None  # a disjunct with no such pair: nothing to prove (the usual goal stops here, at its first)
        pairs_per_disjunct.append(pairs)
    candidates = {x for pairs in pairs_per_disjunct for pair in pairs for x in pair}
    adders: dict[Any, list[tuple[frozenset, frozenset]]] = {}  # atom → (what the same step adds, what it deletes) per adder
    for a in task.actions:
        step_adds = frozenset().union(*(ce.add for ce in a.effects))
        for ce in a.effects:
            for x in ce.add & candidates:
                adders.setdefault(x, []).append((step_adds, ce.delete))
    for r in task.rules:  # the world's rules act one at a time after a step
        for x in r.add & candidates:
            adders.setdefault(x, []).append((r.add, r.delete))

    def exclusive(a: Any, b: Any) -> bool:
        if a in task.init and b in task.init:
            return False
        return all(y not in adds and y in dels for x, y in ((a, b), (b, a)) for adds, dels in adders.get(x, ()))

    found = None
    for pairs in pairs_per_disjunct:
        hit = next((pair for pair in pairs if exclusive(*pair)), None)
        if hit is None:
            return None
        found = found or hit
    return found


def _watch(a: GroundAction) -> Any:
    """An atom every way of satisfying ``a.pre`` needs (None when there is none), to index actions."""
    ds = positive_dnf(a.pre)
    if not ds:
        return False
    common = frozenset.intersection(*ds) if ds else frozenset()
    return min(common, key=str) if common else None


def _say(task: Task, a: Any) -> str:
    s, p, o = a
    return f"{task.name(p)}({task.name(s)}, {task.name(o)})"


def eliminate_actions(task: Task, plan: list[GroundAction], goal_test: Any, max_len: int = ELIMINATE_UP_TO) -> list[GroundAction]:
    """``plan`` without the actions the goal does not need (greedy action elimination, Nakhost and Müller 2010).

    Greedy search finds a plan, not a short one: it may, say, take an apple out of the fridge to slice it on
    the counter when the open fridge would do. Each action in turn is dropped, with every later one that
    can then no longer apply; the shorter plan is kept when it still reaches the goal in the task's model.

    >>> from planner.model.compile import GroundAction, Task
    >>> from planner.model.formula import atom
    >>> from planner.model.sparql import CondEffect
    >>> at = lambda p: ("x", "at", p)
    >>> go = lambda a, b: GroundAction("Go", (b,), atom(at(a)), (CondEffect(True, frozenset({at(b)}), frozenset({at(a)})),))
    >>> t = Task(frozenset({at("a")}), atom(at("c")), [go("a", "b"), go("b", "c"), go("a", "c")], [], {}, {}, "agent")
    >>> [a.args for a in eliminate_actions(t, [go("a", "b"), go("b", "a"), go("a", "c")], t.tests(t.goal))]
    [('c',)]
    """
    if len(plan) > max_len:
        return plan
    i = 0
    while i < len(plan):
        state, kept = task.init, []
        for k, a in enumerate(plan):
            if k == i:
                continue
            if task.tests(a.pre)(state):
                state = task.apply(a, state)
                kept.append(a)
        if goal_test(state):
            plan = kept  # the same index now holds the next action
        else:
            i += 1
    return plan


def search(task: Task, *, max_expansions: int = 20000, max_seconds: float = 20.0) -> SearchResult:
    """A plan from ``task.init`` to ``task.goal`` (greedy best-first, FF heuristic with helpful actions, duplicate detection)."""
    t0 = time.perf_counter()
    if holds(task.goal, task.init):
        return SearchResult([], 0, 0, time.perf_counter() - t0, states=[task.init])
    rel = _Relaxed(task)
    h0, helpful = rel.h(task.init)
    if h0 == float("inf"):
        raise SearchFailed("the goal is unreachable: no sequence of the SDT's actions and rules can make it true "
                           "(even ignoring what actions undo)", "unreachable")
    both = exclusive_goal_atoms(task)
    if both is not None:  # the relaxation ignores deletes, so it cannot see this: the search would run to its budget
        a, b = (task.atom(x) if task.atoms else x for x in both)
        raise SearchFailed(f"the goal is unreachable: it needs {_say(task, a)} and {_say(task, b)} at once, and whatever "
                           "makes one true makes the other false", "unreachable")
    # per action, built once: (the action, its precondition test, its effect tests, its index)
    ops = [(a, task.tests(a.pre), task.effect_tests(a), k) for k, a in enumerate(task.actions)]
    watched: dict[Any, list[tuple]] = {}
    free: list[tuple] = []
    for op in ops:
        w = _watch(op[0])
        if w is False:
            continue
        (free if w is None else watched.setdefault(w, [])).append(op)
    at_goal = task.tests(task.goal)
    parent: dict[frozenset, tuple[frozenset | None, GroundAction | None]] = {task.init: (None, None)}
    tie = itertools.count()
    settle = task.settle if task.rules else None
    # lazy evaluation (Fast Downward's lazy search): a successor is queued with its parent's heuristic and
    # evaluated when it is taken out; the parent's helpful actions go first
    heap: list[tuple[float, int, int, int, frozenset, float | None, set[int] | None]] = [
        (WEIGHT * h0, 0, 0, next(tie), task.init, h0, helpful)]
    expanded = generated = 0
    while heap:
        _, _, g, _, s, h, helpful = heapq.heappop(heap)
        if helpful is None:  # not evaluated yet
            h, helpful = rel.h(s)
            if h == float("inf"):
                continue
        expanded += 1
        if expanded > max_expansions or time.perf_counter() - t0 > max_seconds:
            raise SearchFailed(f"no plan within the search budget ({expanded - 1} states, "
                               f"{time.perf_counter() - t0:.1f} s)", "budget")
        cands = list(free)
        for x in s:
            cands.extend(watched.get(x, ()))
        for a, pre, effects, k in cands:
            if not pre(s):
                continue
            adds: set = set()
            dels: set = set()
            for test, add, delete in effects:  # Task.apply, inlined: it runs for every successor
                if test is always_true or test(s):
                    dels |= delete
                    adds |= add
            s2 = (s - dels) | adds
            if settle is not None:
                s2 = settle(s, s2)
            if s2 in parent:
                continue
            parent[s2] = (s, a)
            generated += 1
            if at_goal(s2):
                plan: list[GroundAction] = []
                cur = s2
                while parent[cur][0] is not None:
                    prev, act = parent[cur]
                    plan.append(act)  # type: ignore[arg-type]
                    cur = prev  # type: ignore[assignment]
                plan = eliminate_actions(task, plan[::-1], at_goal)
                states = [task.init]
                for act in plan:
                    states.append(task.apply(act, states[-1]))
                return SearchResult(plan, expanded, generated, time.perf_counter() - t0, states=states)
            pref = 0 if k in helpful else 1
            # weighted A* order (g + WEIGHT·h) on the parent's h; a helpful action's successor is taken before the others
            heapq.heappush(heap, (WEIGHT * (h - (1 if pref == 0 else 0)) + (g + 1) + pref, pref, g + 1, next(tie), s2, None, None))
    raise SearchFailed("the goal is unreachable from the current state: every reachable state was explored", "unreachable")
