"""The in-process engine: greedy best-first search with the additive heuristic over a ground :class:`Task`.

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
from typing import Any

from rdflib import Literal

from planner.model.compile import GroundAction, Task, always_true
from planner.model.formula import holds, positive_dnf

_GOAL = ("__goal__", "", "")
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


_OPS_CACHE: dict[Any, tuple[list, list, list, list]] = {}  # the action operators of the last task's actions


class _Relaxed:
    """Relaxed operators (precondition set → add set) for the additive heuristic."""

    def __init__(self, task: Task) -> None:
        comp = complements(task)
        hit = _OPS_CACHE.get(task.action_key) if task.action_key is not None else None
        if hit is None:
            hit = ([], [], [], [])
            for k, a in enumerate(task.actions):
                for pre in positive_dnf(a.pre, comp):
                    for ce in a.effects:
                        for cond in positive_dnf(ce.cond, comp):
                            if ce.add:
                                hit[0].append(pre | cond)
                                hit[1].append(ce.add)
                                hit[2].append(1)
                                hit[3].append(k)
            if task.action_key is not None:
                _OPS_CACHE.clear()
                _OPS_CACHE[task.action_key] = hit
        pres, adds, costs, owner = list(hit[0]), list(hit[1]), list(hit[2]), list(hit[3])
        for r in task.rules:
            for cond in positive_dnf(r.cond, comp):
                pres.append(cond)
                adds.append(r.add)
                costs.append(0)
                owner.append(-1)
        for g in positive_dnf(task.goal, comp):
            pres.append(g)
            adds.append(frozenset({_GOAL}))
            costs.append(0)
            owner.append(-1)
        self.owner = owner
        self.pres, self.adds, self.costs = pres, adds, costs
        self.by_atom: dict[Any, list[int]] = {}
        for i, p in enumerate(pres):
            for x in p:
                self.by_atom.setdefault(x, []).append(i)
        self.empty = [i for i, p in enumerate(pres) if not p]
        self.unsat0 = [len(p) for p in pres]

    def h(self, state: frozenset) -> tuple[float, set[int]]:
        """The FF heuristic and its helpful actions: a relaxed plan extracted from the layered relaxed
        planning graph (an atom's supporter is the first operator that reaches it; actions cost 1, the
        world's rules 0)."""
        reached = set(state)
        sup: dict[Any, int] = {}
        unsat = list(self.unsat0)
        get, adds, costs = self.by_atom.get, self.adds, self.costs
        layer = list(state)
        ready = list(self.empty)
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
            if _GOAL in reached:
                return self._relaxed_plan(state, sup)
            layer = nxt
        return float("inf"), set()

    def _relaxed_plan(self, state: frozenset, sup: dict[Any, int]) -> tuple[float, set[int]]:
        ops: set[int] = set()
        stack = [_GOAL]
        while stack:
            x = stack.pop()
            if x in state or x not in sup:
                continue
            i = sup[x]
            if i in ops:
                continue
            ops.add(i)
            stack.extend(self.pres[i])
        helpful = {self.owner[i] for i in ops if self.owner[i] >= 0 and self.pres[i] <= state}
        return float(sum(self.costs[i] for i in ops)), helpful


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


def search(task: Task, *, max_expansions: int = 20000, max_seconds: float = 20.0) -> SearchResult:
    """A plan from ``task.init`` to ``task.goal`` (greedy best-first, additive heuristic, duplicate detection)."""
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
                states = [s2]
                cur = s2
                while parent[cur][0] is not None:
                    prev, act = parent[cur]
                    plan.append(act)  # type: ignore[arg-type]
                    states.append(prev)  # type: ignore[arg-type]
                    cur = prev  # type: ignore[assignment]
                return SearchResult(plan[::-1], expanded, generated, time.perf_counter() - t0, states=states[::-1])
            pref = 0 if k in helpful else 1
            # weighted A* order (g + WEIGHT·h) on the parent's h; a helpful action's successor is taken before the others
            heapq.heappush(heap, (WEIGHT * (h - (1 if pref == 0 else 0)) + (g + 1) + pref, pref, g + 1, next(tie), s2, None, None))
    raise SearchFailed("the goal is unreachable from the current state: every reachable state was explored", "unreachable")
