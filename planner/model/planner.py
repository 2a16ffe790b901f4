"""Plan from the SDT's current state: compile the task, run an engine, return triplets.

``SearchPlanner`` is what the ``symbolic`` proposer and the replanner call, and what fills
the gaps behind any other proposer: the proposer proposes, the search completes, the reasoner
(the C_a gate) decides.

It also keeps the episode's planning history (which states the world's rules have produced,
as the model predicts them for each executed step), so a replan from the current state knows
that the apple was already washed.
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Any, Iterable

from planner.goal.language import Goal
from planner.memo import remember
from planner.model.compile import NEAR, PRODUCED, Atom, GroundAction, Task, compile_task, renamed_atoms, with_pieces_made

TRACKED = frozenset({PRODUCED, NEAR})  # model-only facts: the ABox never asserts them
from planner.model.formula import holds
from planner.model.engines import get_engine
from planner.model.sparql import norm
from planner.types import ActionPair, Triplet


_SEARCHES: dict[tuple, tuple[Any, Any]] = {}  # search input → (its atom table, the engine's result), newest last
SEARCH_ENTRIES = 8  # a trajectory's annotations and their replans ask the same few searches


@dataclass
class Plan:
    """A plan as triplets (objectIds; a piece that does not exist yet is named by its class)."""

    triplets: list[Triplet]
    actions: list[GroundAction]
    task: Task
    engine: str
    seconds: dict[str, float] = field(default_factory=dict)
    expanded: int = 0


class SearchPlanner:
    """Compile + search over one SDT (its current scene), with an episode's history."""

    def __init__(self, sdt: Any, *, engine: str = "gbfs", produced: Iterable[str] = ()) -> None:
        self.sdt = sdt
        self.engine = engine
        self.produced = frozenset(produced)
        self.history: set = set()
        self.forbidden: frozenset = frozenset()  # (action, objectIds) the world refused for good this episode
        self._forbidden_with: dict[tuple, tuple[str, frozenset]] = {}  # forbidden step → (receptacle, its contents then)
        self.task: Task | None = None
        self.goal: Goal | None = None
        self.timings: dict[str, float] = {"compile": 0.0, "search": 0.0}
        self.calls = 0
        self._atom_memo: tuple | None = None  # ((atom table, its size, dynamic), objectId → (its groups, ids per group, all its ids))

    def compile(self, goal: Goal, involving: Iterable[str] = ()) -> Task:
        t0 = time.perf_counter()
        task = compile_task(self.sdt, goal, policies=getattr(self.sdt, "policies", frozenset()), history=self.history,
                            produced=self.produced, forbidden=self.forbidden, extra_objects=involving)
        self.timings["compile"] += time.perf_counter() - t0
        self.task, self.goal = task, goal
        return task

    def satisfied(self, goal: Goal) -> bool:
        """The model's verdict on the goal in the current state (with the episode's history)."""
        if self.task is not None and self.goal == goal:
            atoms = self.current_atoms()  # recompiles when the world made new objects
            if atoms is not None and self.task is not None:
                return holds(self.task.goal, atoms)
        task = self.compile(goal)
        return holds(task.goal, task.init)

    def plan(self, goal: Goal) -> Plan:
        task = self.compile(goal)
        t0 = time.perf_counter()
        # the same ground actions (one atom table), the same initial state in the same order and the same goal:
        # the search would find the same plan again (a replanner about to repeat itself asks exactly this)
        # and so would any episode of this process that asks it (another annotation of the same trajectory)
        key = (task.action_key, tuple(task.init), task.goal, self.engine)
        hit = _SEARCHES.get(key) if task.action_key is not None else None
        if hit is not None and _same_problem(hit, task):
            result = hit[1]
        else:
            result = get_engine(self.engine)(task)
            if task.action_key is not None:
                remember(_SEARCHES, key, (task.atoms, result), SEARCH_ENTRIES)
        dt = time.perf_counter() - t0
        self.timings["search"] += dt
        self.calls += 1
        return Plan([to_triplet(task, a) for a in result.plan], result.plan, task, result.engine,
                    {"search": dt}, result.expanded)

    def forbid(self, pair: ActionPair, contents: Iterable[str] | None = None) -> None:
        """Never plan ``pair`` again in this episode (the world refused it for a reason a retry meets again).

        With ``contents`` (what ``pair``'s receptacle held when it refused), the ban lasts only while all of
        that is still in it: taking something out makes room, see :meth:`release`.
        """
        key = (pair.action, tuple(x for x in (pair.object_id, pair.target_id) if x))
        self.forbidden = self.forbidden | {key}
        if contents is not None and pair.target_id:
            self._forbidden_with[key] = (pair.target_id, frozenset(contents))

    @property
    def bans_on_contents(self) -> bool:
        """Some ban lasts only while a receptacle keeps its contents (see :meth:`forbid`)."""
        return bool(self._forbidden_with)

    def release(self, contents_of: Any) -> list[tuple]:
        """Lift the bans on receptacles that something was taken out of since; ``contents_of(id)`` → what it holds now."""
        freed = [k for k, (rid, before) in self._forbidden_with.items() if before - frozenset(contents_of(rid))]
        for k in freed:
            del self._forbidden_with[k]
        if freed:
            self.forbidden = self.forbidden - set(freed)
        return freed

    def observe_step(self, pair: ActionPair, before: frozenset | None) -> None:
        """After ``pair`` succeeded: add the states the model says the world's rules produced."""
        task = self.task
        if task is None or before is None:
            return
        a = ground_action_of(task, pair)
        if a is None:  # not a ground action of the task (relaxed reachability dropped it): nothing to predict
            return
        after = task.apply(a, before) if holds(a.pre, before) else before
        # what the world does not report (rules' history, where the agent stands) is kept as the model predicts it
        kept = {t for t in self.history if t not in task.atom_ids}  # facts about objects outside this task stay
        self.history = kept | {t for t in (task.atom(i) for i in after) if t[1] in TRACKED}

    def current_atoms(self, involving: Iterable[str | None] = ()) -> frozenset | None:
        """The dynamic atoms of the last task's objects in the SDT's current scene (plus history), as atom ids.

        ``involving``: the objects of the step about to run. The task is compiled again when the world made
        objects (pieces) since, or when the step uses an object the task left out (one of interchangeable pieces).
        """
        task = self.task
        if task is None:
            return None
        box = self.sdt.scene()
        objects = box.object_triples
        known = task.ids.values()
        missing = tuple(x for x in involving if x and x in objects and x not in known)
        seen = getattr(task, "_scene_objects", None)  # the scene's objects when this task was last read
        grew = seen is not None and len(objects) != len(seen)
        if self.goal is not None and (missing or grew):
            cut = None
            if grew:
                cut = with_pieces_made(task, box, [o for o in objects if o not in seen], involving=missing)
                if cut is not None and not set(missing) <= set(cut.ids.values()):
                    cut = None  # the step uses an object the task never had: compile
            if cut is not None:  # the world made the pieces the task has placeholders for: they are named, not compiled
                self.history = renamed_atoms(self.history, task, cut)
                self.task = task = cut
            else:
                task = self.compile(self.goal, involving=missing)  # the model must see the objects it acts on
            seen = None
        if seen is None:
            task._scene_objects = frozenset(objects)  # type: ignore[attr-defined]
        get = task.atom_ids.get
        dynamic, triples = task.dynamic, box.object_triples
        # a group's frozenset is replaced, never changed (SceneABox.parts): its ids hold while the atom table does
        memo_key = (task.atom_ids, len(task.atom_ids), dynamic)
        memo = self._atom_memo
        if memo is None or memo[0][0] is not memo_key[0] or memo[0][1:] != memo_key[1:] or len(memo[1]) > 50_000:
            memo = self._atom_memo = (memo_key, {})
        known = memo[1]
        parts_of = getattr(box, "parts", None)
        out: set[int] = {i for i in map(get, self.history) if i is not None}
        for oid in task.ids.values():
            parts = parts_of(oid) if parts_of is not None else None
            if parts is None:  # a placeholder piece, or an object built without field groups
                out.update(_dynamic_ids(triples.get(oid, ()), dynamic, get))
                continue
            hit = known.get(oid)
            if hit is None or len(hit[0]) != len(parts):
                per = [_dynamic_ids(part, dynamic, get) for part in parts]
            elif hit[0] == parts:  # no group replaced (or replaced by equal triples): the same ids
                out.update(hit[2])
                continue
            else:  # a step replaced some groups (a walk: the distance): only those are read again
                per = [ids if old is part else _dynamic_ids(part, dynamic, get)
                       for old, part, ids in zip(hit[0], parts, hit[1])]
            flat = tuple(itertools.chain.from_iterable(per))
            known[oid] = (parts, per, flat)
            out.update(flat)
        out.update(_dynamic_ids(box.agent, dynamic, get))
        return frozenset(out)


def _same_problem(hit: tuple[Any, Any], task: Task) -> bool:
    """Whether a remembered search (its atom table) was over ``task``'s very problem.

    Equal action keys mean equal ground actions, but the key's ids mean the same atoms only in an equal table:
    a grounding remembered by its state is interned into a new, equal table each time.
    """
    return hit[0] is task.atoms or hit[0] == task.atoms


def _dynamic_ids(triples: Iterable[Atom], dynamic: frozenset, get: Any) -> tuple[int, ...]:
    """The atom ids of the dynamic triples among ``triples`` that the task knows."""
    ids = (get((s, p, norm(o))) for s, p, o in triples if p in dynamic)
    return tuple(i for i in ids if i is not None)


def to_triplet(task: Task, a: GroundAction) -> Triplet:
    names = [task.types[x] if x in task.placeholders else task.ids.get(x, str(x)) for x in a.args]
    return Triplet(a.name, names[0] if names else None, names[1] if len(names) > 1 else None)


def ground_action_of(task: Task, pair: ActionPair) -> GroundAction | None:
    want = tuple(x for x in (pair.object_id, pair.target_id) if x)
    for a in task.actions:
        if a.name == pair.action and tuple(task.ids.get(x) for x in a.args) == want:
            return a
    return None
