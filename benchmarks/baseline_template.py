"""Baseline for the benchmarks only: the offline proposer as it was before planning became a search.

It builds one plan shape (pick → transform → place) with its own action semantics in Python; the
benchmarks time it beside the search planner in the same run. Nothing in the product imports it.

The text below is its original docstring.

The default offline proposer: plans from the SDT's rules, repairs from object states, ranks from relations.

It never names an object type. Everything it knows comes from the PlanningContext that
:mod:`planner.context` filled by SDT queries:

* which rule produces each required state for the object (``rule_views``, best
  ``sdt:priority`` first, only rules whose container/activator/tool is in the scene and
  whose container accepts the object);
* whether that container must be open to place into (``MustBeOpenToPlaceReceptacle``), and
  whether it must be closed while active (``requiresClosed``);
* how the rule is switched on (the container itself, or a separate activator);
* which tool produces the transforming state (``sdt:usesTool``) and which class the
  pieces are (``sdt:slicesInto``).

Containers the plan opens are closed again and appliances it switches on are switched off,
so the plan leaves the world as it found it (and ALFRED's cool/heat checks see a close/toggle).
"""
from __future__ import annotations

from typing import Iterable, Sequence

from planner.proposers.base import Proposer, ProposerError
from planner.types import (ActionPair, ClassView, FailureContext, Goal, ObjectView, PlanningContext, PlanProposal,
                           RuleView, Triplet)

MUST_OPEN = "MustBeOpenToPlaceReceptacle"
MUST_CLOSE_TO_TOGGLE = "MustBeClosedToToggleOn"
MUST_OFF_TO_OPEN = "MustBeOffToOpen"
SPECIFIC = "ObjectSpecificReceptacle"


def T(action: str, obj: str | None = None, target: str | None = None) -> Triplet:
    return Triplet(action, obj, target)


class _Facts:
    """Read-only helpers over a PlanningContext (types, markers, presence, rules)."""

    def __init__(self, ctx: PlanningContext) -> None:
        self.ctx = ctx

    def cls(self, name: str) -> ClassView:
        return self.ctx.classes.get(name) or ClassView(name)

    def has(self, cls: str, marker: str) -> bool:
        c = self.cls(cls)
        return marker in c.superclasses or marker in c.affordances

    def present(self, cls: str) -> bool:
        return any(o.object_type == cls for o in self.ctx.objects)

    def view(self, slot: str | None) -> ObjectView | None:
        if slot is None:
            return None
        v = self.ctx.object(slot)
        if v is not None:
            return v
        of = self.ctx.objects_of(slot)
        return of[0] if of else None

    def type_of(self, slot: str | None) -> str | None:
        if slot is None:
            return None
        v = self.ctx.object(slot)
        return v.object_type if v is not None else slot.split("|", 1)[0]

    def accepts(self, recep: str, obj: str) -> bool:
        c = self.cls(recep)
        return obj in c.accepts

    def applies(self, rule: RuleView, cls: str) -> bool:
        c = self.cls(cls)
        return not rule.applies_to or any(d in c.affordances or d in c.superclasses for d in rule.applies_to)

    def is_transform(self, state: str, cls: str) -> bool:
        """A state reached with a held tool and no container, on a class that turns into pieces."""
        return self.cls(cls).slices_into is not None and any(
            state in r.produces and r.tools and not r.placed_in and self.applies(r, cls) for r in self.ctx.rule_views)

    def best_rule(self, state: str, cls: str) -> tuple[RuleView, str | None, str | None, str | None] | None:
        """(rule, container, activator, tool) of the best usable rule producing ``state`` for ``cls``."""
        for r in sorted(self.ctx.rule_views, key=lambda r: (-r.priority, r.name)):
            if state not in r.produces or not self.applies(r, cls):
                continue
            container = next((c for c in r.placed_in if self.present(c) and self.accepts(c, cls)), None)
            if r.placed_in and container is None:
                continue
            if r.container_placed_in:  # the container must already stand where the rule acts (a Pot on a burner)
                standing = [o for o in self.ctx.objects if o.object_type in r.placed_in and self.accepts(o.object_type, cls)
                            and any(self.type_of(loc) in r.container_placed_in for loc in o.location[:1])]
                if not standing:
                    continue
                container = standing[0].object_id
            activator = next((a for a in r.activated_by if self.present(a)), None)
            if r.activated_by and activator is None:
                continue
            tool = next((t for t in r.tools if self.present(t)), None)
            if r.tools and tool is None:
                continue
            return r, container, activator, tool
        return None


class _PlanBuilder:
    """Emits triplets while tracking what is held and what the plan opened."""

    def __init__(self, facts: _Facts) -> None:
        self.f = facts
        held = facts.ctx.object(facts.ctx.holding) if facts.ctx.holding else None
        self.held: str | None = held.object_type if held else None
        self.out: list[Triplet] = []

    def emit(self, *ts: Triplet) -> None:
        self.out.extend(ts)

    def free_hand(self, keep: str | None = None) -> None:
        if self.held and self.held != keep:
            self.place(self.held, self.surface_for(self.held))

    def hold(self, cls: str) -> None:
        if self.held == cls:
            return
        self.free_hand()
        self.emit(T("PickupObject", cls))
        self.held = cls

    def place(self, cls: str, recep: str | None) -> None:
        if recep is None:
            return
        rtype = self.f.type_of(recep) or recep
        if self.f.has(rtype, MUST_OPEN):
            self.emit(T("OpenObject", recep), T("PutObject", cls, recep), T("CloseObject", recep))
        else:
            self.emit(T("PutObject", cls, recep))
        self.held = None

    def take_out(self, cls: str, container: str) -> None:
        if self.f.has(container, MUST_OPEN):  # closed again by the plan, so open to take out
            self.emit(T("OpenObject", container), T("PickupObject", cls), T("CloseObject", container))
        else:
            self.emit(T("PickupObject", cls))
        self.held = cls

    def surface_for(self, cls: str, near: str | None = None) -> str | None:
        """Where to put a held object down: the receptacle of ``near`` or its own, if they accept it."""
        for ref in (near, cls):
            v = self.f.view(ref) if ref else None
            for loc in (v.location if v else [])[:1]:
                lt = self.f.type_of(loc)
                if lt and (self.f.accepts(lt, cls) or not self.f.cls(lt).accepts) and lt != cls:
                    return loc
        for o in self.f.ctx.objects:  # any open receptacle of the context that accepts it
            if self.f.accepts(o.object_type, cls) and not self.f.has(o.object_type, MUST_OPEN) and not self.f.has(o.object_type, SPECIFIC):
                return o.object_id
        return None

    def apply_rule(self, cls: str, state: str) -> bool:
        found = self.f.best_rule(state, cls)
        if found is None:
            return False
        rule, container, activator, tool = found
        if tool is not None and container is None:  # a tool rule: hold the tool, act on the object
            self.hold(tool)
            self.emit(T("SliceObject", cls))
            self.place(tool, self.surface_for(tool, near=cls))
            return True
        self.hold(cls)
        if container is not None:
            self.place(cls, container)
            if rule.requires_closed and self.f.has(container, "Openable") and not self.f.has(container, MUST_OPEN):
                self.emit(T("CloseObject", container))
        if activator is not None:
            switch = container if (rule.activator_relation == "self" or activator == container) and container else activator
            self.emit(T("ToggleObjectOn", switch), T("ToggleObjectOff", switch))
        if container is not None:
            self.take_out(cls, container)
        return True


def plan_for(ctx: PlanningContext, goal: Goal, states: Sequence[str], place: bool = True) -> tuple[list[Triplet], list[str]]:
    """Triplets that bring ``goal.object_type`` into ``states`` (and the destination when ``place``).

    Returns the triplets and notes about states no usable rule produces.
    """
    f = _Facts(ctx)
    b = _PlanBuilder(f)
    notes: list[str] = []
    obj = goal.object_type
    piece = f.cls(obj).slices_into
    cur = obj
    transforming = [s for s in states if f.is_transform(s, obj)]
    for s in transforming[:1]:
        if not b.apply_rule(obj, s):
            notes.append(f"no usable rule produces {s} for {obj}")
        cur = piece or obj
    if not transforming and piece and any(o.states.get("isSliced") for o in ctx.objects_of(obj)):
        cur = piece  # the object is already in pieces: work on a piece
    for s in states:
        if s in transforming:
            continue
        if not b.apply_rule(cur, s):
            notes.append(f"no usable rule produces {s} for {cur}")
    if place and goal.destination_type:
        b.hold(cur)
        b.place(cur, goal.destination_type)
    return b.out, notes


def parse_unmet(unmet: Iterable[str]) -> tuple[list[str], bool]:
    """``["state Cold: …", "location DiningTable: …"]`` → (states, location unmet)."""
    states, loc = [], False
    for u in unmet:
        head = u.split(":", 1)[0].split()
        if len(head) >= 2 and head[0] == "state":
            states.append(head[1])
        elif head and head[0] == "location":
            loc = True
    return states, loc


class TemplateProposer(Proposer):
    """The old offline proposer/ranker (a fixed plan shape)."""

    name = "template"

    def __init__(self) -> None:
        super().__init__()
        self.notes: list[str] = []

    def propose(self, context: PlanningContext) -> PlanProposal:
        goal = context.oracle_goal or context.parsed_goal
        if goal is None or not goal.object_type:
            raise ProposerError(f"cannot read a goal from {context.instruction!r} with the ontology's labels")
        triplets, notes = plan_for(context, goal, goal.states, place=True)
        self.notes = notes
        return PlanProposal(goal=goal, triplets=triplets, raw={"notes": notes})

    def replan(self, context: PlanningContext, goal: Goal, unmet: Sequence[str], done: Sequence[Triplet]) -> list[Triplet]:
        states, loc = parse_unmet(unmet)
        f = _Facts(context)
        place = loc or any(not f.is_transform(s, goal.object_type) for s in states)
        triplets, self.notes = plan_for(context, goal, states, place=place)
        return triplets

    def repair(self, context: PlanningContext, rejected: Triplet, explanation: str, done: Sequence[Triplet]) -> list[Triplet]:
        """Fix a triplet the reasoner refused, from the refused objects' states and class markers."""
        f = _Facts(context)
        a, o, t = rejected.action, f.view(rejected.object), f.view(rejected.target)
        held = f.view(context.holding) if context.holding else None
        missing = [slot for slot in (rejected.object, rejected.target) if slot and f.view(slot) is None]
        for slot in missing:  # pieces that do not exist yet: make them first (e.g. slice before taking a slice)
            piece = f.type_of(slot)
            for src in sorted(c.name for c in context.classes.values() if c.slices_into == piece):
                b = _PlanBuilder(f)
                states = [r.produces[0] for r in context.rule_views if r.produces and f.is_transform(r.produces[0], src)]
                if states and f.present(src) and b.apply_rule(src, states[0]):
                    return b.out + [rejected]
        subject = t if a == "PutObject" else o
        if subject is not None:  # already in the requested state: nothing to do
            st = subject.states
            if (a == "OpenObject" and st.get("isOpen") is True) or (a == "CloseObject" and st.get("isOpen") is False) \
                    or (a == "ToggleObjectOn" and st.get("isToggled") is True) or (a == "ToggleObjectOff" and st.get("isToggled") is False):
                return []
        if a == "PutObject" and held is None and rejected.object:
            return [T("PickupObject", rejected.object), rejected]
        if a == "PickupObject" and held is not None and (o is None or held.object_id != o.object_id):
            where = _PlanBuilder(f).surface_for(held.object_type, near=rejected.object)
            return ([T("PutObject", held.object_id, where)] if where else []) + [rejected]
        if a == "PickupObject" and held is not None and o is not None and held.object_id == o.object_id:
            return []  # already held
        if subject is not None:
            if f.has(subject.object_type, "Openable") and subject.states.get("isOpen") is False and a in ("PutObject",):
                return [T("OpenObject", subject.object_id), rejected]
            if a == "ToggleObjectOn" and f.has(subject.object_type, MUST_CLOSE_TO_TOGGLE) and subject.states.get("isOpen"):
                return [T("CloseObject", subject.object_id), rejected]
            if a == "OpenObject" and f.has(subject.object_type, MUST_OFF_TO_OPEN) and subject.states.get("isToggled"):
                return [T("ToggleObjectOff", subject.object_id), rejected]
            for loc in subject.location[:1]:  # inside a closed container
                lv = context.object(loc)
                if lv is not None and f.has(lv.object_type, "Openable") and lv.states.get("isOpen") is False:
                    return [T("OpenObject", loc), rejected]
        if a == "PutObject" and t is not None:  # another receptacle of the same type
            others = [v for v in context.objects_of(t.object_type) if v.object_id != t.object_id]
            others.sort(key=lambda v: (len(v.states.get("contains", [])), v.states.get("distance", 99)))
            for v in others[:1]:
                pre = [T("OpenObject", v.object_id)] if f.has(v.object_type, "Openable") and v.states.get("isOpen") is False else []
                return pre + [Triplet(a, rejected.object, v.object_id)]
        return []

    def rank(self, failure: FailureContext, candidates: Sequence[Sequence[ActionPair]]) -> list[int]:
        """Score candidate pairs from the SDT relations of the failure (higher first, stable)."""
        scores = [score_pair(failure, list(c)) for c in candidates]
        return sorted(range(len(candidates)), key=lambda i: (-scores[i], i))


from planner.proposers.symbolic import score_pair  # noqa: E402  (the ranking is unchanged: shared, not copied)
