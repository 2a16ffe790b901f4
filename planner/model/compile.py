"""Compile the goal-relevant part of the SDT into a ground planning task.

``compile_task(sdt, goal)`` reads, for the scene the SDT holds now:

* the actions that have an ``sdt:effectTemplate``: their C_a parts (``sdt:askTemplate``) become
  preconditions and their effect templates become effects, both by partial evaluation
  (:mod:`planner.model.sparql`);
* the contextual rules (``sdt:InteractionRule`` individuals and tool rules with
  ``sdt:performedBy``) as world effects: a rule with an activator acts when its activator is
  switched on with the object in place (ALFRED's bookkeeping, and what Unity does at that
  moment); a rule without one acts when its condition becomes true (closing the Fridge). Of the
  rules producing one state for one object, only those of the highest ``sdt:priority`` that the
  scene can use are kept, as the ontology prescribes;
* the live ABox: the dynamic atoms of the relevant objects are the initial state;
* the goal (:mod:`planner.goal.language`) as a disjunction over assignments of distinct
  objects to its variables.

Pieces that slicing would create are placeholder objects (``sdt:pieceOf`` their source) that
exist once an effect has asserted their ``sdt:sliceOf``.

No action or object type is named here: adding an action with an effect template, or a rule,
to the ``.ttl`` changes the task.
"""
from __future__ import annotations

import dataclasses
import itertools
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from rdflib import Literal, URIRef
from rdflib.namespace import RDF

from sdt_kg.namespaces import INFERRED_GRAPH, TBOX_GRAPH

from planner.goal.language import Goal, GoalError, Held, InReceptacle, Near, ObjectVar, State
from planner.knowledge import Knowledge, local
from planner.memo import remember
from planner.model.formula import (FALSE, TRUE, Atom, Formula, Tests, atom, atoms_of, conj, disj, neg, positive_dnf,
                                   required_atoms, substitute)
from planner.model.sparql import (SDT_NS, CondEffect, Domain, StaticFacts, UnsupportedTemplate, compile_ask, compile_update,
                                  merge_effects, norm, template_properties, template_variables, written_properties)

SDT = lambda n: URIRef(SDT_NS + n)  # noqa: E731  (one namespace, read like a prefix)
PRODUCED = SDT("producedState")  # planning history: (object, producedState, State) once a rule produced it
PIECE_OF = SDT("pieceOf")
SLICE_OF = SDT("sliceOf")
IN = SDT("inReceptacle")
HOLDS = SDT("holds")
NEAR = SDT("isNear")
TOGGLED = SDT("isToggled")
OPEN = SDT("isOpen")


def always_true(state: Any) -> bool:
    """The test of an unconditional effect (recognised by identity, so that it is never called)."""
    return True


class UnstateableGoal(GoalError):
    """The goal names something the SDT cannot state or the scene cannot provide."""


@dataclass(frozen=True)
class GroundAction:
    """One action on concrete objects: ``pre`` over dynamic atoms, conditional effects."""

    name: str
    args: tuple[Any, ...]
    pre: Formula
    effects: tuple[CondEffect, ...]


@dataclass(frozen=True)
class GroundRule:
    """A world effect: after any action, when ``cond`` holds (and ``trigger`` was false before, if given)."""

    name: str
    cond: Formula
    trigger: Formula  # the activation that must switch on in this step; TRUE when the rule has no activator
    add: frozenset
    delete: frozenset


@dataclass
class Task:
    """A ground planning task over the relevant objects of one scene."""

    init: frozenset
    goal: Formula
    actions: list[GroundAction]
    rules: list[GroundRule]
    ids: dict[Any, str]  # instance IRI → objectId (placeholder pieces get '<source>|<PieceType>_p<n>')
    types: dict[Any, str]
    agent: Any
    placeholders: dict[Any, Any] = field(default_factory=dict)  # placeholder IRI → source IRI
    dynamic: frozenset = frozenset()
    notes: list[str] = field(default_factory=list)
    atoms: list[Atom] = field(default_factory=list)  # atom id → (subject, property, value); states hold ids
    atom_ids: dict[Atom, int] = field(default_factory=dict)
    action_key: Any = None  # equal keys: the same ground actions and rules (the heuristic's operators are reused);
    # it names the objects, static facts, goal, refused steps and the state the actions were grounded from
    tests: Tests = field(default_factory=Tests, compare=False, repr=False)  # formula → its closure, for this task
    _effects: dict = field(default_factory=dict, compare=False, repr=False)  # id(action) → (action, its effect tests)
    _rules: Any = field(default=None, compare=False, repr=False)  # (rule list, its length, its tests)

    def atom(self, i: int) -> Atom:
        return self.atoms[i]

    def ids_of(self, triples: Iterable[Atom]) -> frozenset:
        """The ids of the atoms of ``triples`` that the task knows (others cannot matter to it)."""
        get = self.atom_ids.get
        return frozenset(i for i in (get(t) for t in triples) if i is not None)

    def apply(self, action: GroundAction, state: frozenset) -> frozenset:
        """The state after ``action`` (applicable in ``state``), with the world's rules applied."""
        adds: set = set()
        dels: set = set()
        for test, add, delete in self.effect_tests(action):
            if test is always_true or test(state):
                dels |= delete
                adds |= add
        after = (state - dels) | adds
        return self.settle(state, after) if self.rules else frozenset(after)

    def settle(self, before: frozenset, after: frozenset) -> frozenset:
        rules = self.rule_tests()
        for _ in range(3):  # rules do not feed each other in the SDT; a bound keeps a bad edit finite
            changed = False
            for need, cond, trigger, add, delete in rules:
                # ``need``: atoms the condition cannot hold without (a subset test is cheaper than the closure)
                if need <= after and cond(after) and (trigger is None or not trigger(before)):
                    nxt = (after - delete) | add
                    if nxt != after:
                        after, changed = frozenset(nxt), True
            if not changed:
                break
        return frozenset(after)

    def rule_tests(self) -> tuple[tuple[frozenset, Any, Any, frozenset, frozenset], ...]:
        """(needed atoms, condition test, trigger test or None, add, delete) per rule, built once per rule list."""
        hit = self._rules
        if hit is not None and hit[0] is self.rules and hit[1] == len(self.rules):
            return hit[2]
        out = tuple((required_atoms(r.cond), self.tests(r.cond), None if r.trigger is True else self.tests(r.trigger),
                     r.add, r.delete) for r in self.rules)
        self._rules = (self.rules, len(self.rules), out)
        return out

    def applicable(self, state: frozenset) -> list[GroundAction]:
        return [a for a in self.actions if self.tests(a.pre)(state)]

    def effect_tests(self, action: GroundAction) -> tuple[tuple[Any, frozenset, frozenset], ...]:
        """(condition test, add, delete) per conditional effect, built once per action (applied on many states)."""
        hit = self._effects.get(id(action))
        if hit is not None and hit[0] is action:
            return hit[1]
        out = tuple((always_true if ce.cond is True else self.tests(ce.cond), ce.add, ce.delete) for ce in action.effects)
        self._effects[id(action)] = (action, out)
        return out

    def name(self, term: Any) -> str:
        return self.ids.get(term) or (local(term) if isinstance(term, URIRef) else str(term))


# ------------------------------------------------------------------------------------ model reading
@dataclass(frozen=True)
class ActionModel:
    name: str
    arity: int
    templates: tuple[str, ...]  # C_a parts, by order
    effect: str


_MODELS_CACHE: dict[tuple[str, frozenset[str]], list[ActionModel]] = {}  # (ontology content key, policies) → models
_IMPLICIT_CACHE: dict[tuple[str], frozenset[str]] = {}  # (ontology content key,) → actions the executor runs before others


def action_models(sdt: Any, policies: frozenset[str] = frozenset()) -> list[ActionModel]:
    """The actions of the ontology that have an effect template, with their C_a parts.

    Read from the TBox: an SDT that knows its ontology's content (``tbox_key``) answers from a cache keyed by it.
    """
    return list(_by_tbox(_MODELS_CACHE, sdt, (policies,), lambda: _read_action_models(sdt, policies)))


def implicit_actions(sdt: Any) -> frozenset[str]:
    """Local names of the actions marked ``sdt:implicitBefore`` (cached per ontology content, as :func:`action_models`)."""
    return _by_tbox(_IMPLICIT_CACHE, sdt, (), lambda: frozenset(
        local(r["a"]) for r in sdt.select("SELECT ?a WHERE { ?a sdt:implicitBefore true }")))


def _by_tbox(cache: dict, sdt: Any, key: tuple, build: Callable[[], Any]) -> Any:
    """``build()``, remembered per ontology content (``sdt.tbox_key``) and ``key``; an SDT without a key always builds."""
    tbox_key = getattr(sdt, "tbox_key", None)
    if not isinstance(tbox_key, str):
        return build()
    full = (tbox_key, *key)
    hit = cache.get(full)
    if hit is None:
        if len(cache) > 16:  # a few ontologies and policy sets per process
            cache.clear()
        hit = cache[full] = build()
    return hit


def _read_action_models(sdt: Any, policies: frozenset[str]) -> list[ActionModel]:
    rows = sdt.select("SELECT ?a ?e WHERE { ?a sdt:effectTemplate ?e }")
    effect_of = {local(r["a"]): str(r["e"]) for r in rows}
    for r in sdt.select("SELECT DISTINCT ?a WHERE { ?rule sdt:performedBy ?a }"):  # a tool rule's action acts through the rule
        effect_of.setdefault(local(r["a"]), "")
    out = []
    for name, spec in sorted(sdt.actions.items()):
        iri_name = local(spec.iri)
        if iri_name not in effect_of:
            continue
        parts = spec.parts_with(policies) if hasattr(spec, "parts_with") else spec.parts
        out.append(ActionModel(name, spec.arity, tuple(p.ask for p in parts), effect_of[iri_name]))
    return out


_TBOX_CACHE: dict[tuple[int, int], StaticFacts] = {}
_GROUND_CACHE: dict[Any, tuple[GroundAction, ...]] = {}
_GROUNDED: dict[Any, tuple[tuple[GroundAction, ...], tuple[GroundRule, ...]]] = {}  # see compile_task: groundings by all they read
GROUNDED_ENTRIES = 8  # a few episodes' tasks: another annotation of a trajectory, a dry run before its episode


def _tbox_facts(sdt: Any, models: Sequence[ActionModel]) -> StaticFacts:
    """The TBox and closure triples over the properties the templates use (cached per SDT and TBox)."""
    props: set[Any] = set()
    for m in models:
        for t in m.templates:
            props |= template_properties(t)
        props |= template_properties(m.effect, update=True)
    key = (id(sdt), hash((id(getattr(sdt, "closure", None)), frozenset(props))))
    hit = _TBOX_CACHE.get(key)
    if hit is not None:
        return hit
    f = StaticFacts()
    values = " ".join(f"<{p}>" for p in sorted(props, key=str))
    if values:
        graphs = f"<{TBOX_GRAPH}> <{INFERRED_GRAPH}>"  # never a scene: instance facts come from the live ABox
        _, rows = sdt.select_terms(f"SELECT ?s ?p ?o WHERE {{ VALUES ?g {{ {graphs} }} VALUES ?p {{ {values} }} GRAPH ?g {{ ?s ?p ?o }} }}")
        f.extend((s_, p_, o_) for s_, p_, o_ in rows if s_ is not None)
    _TBOX_CACHE.clear()  # one SDT at a time: a reload or another SDT replaces it
    _TBOX_CACHE[key] = f
    return f


def warm_up(sdt: Any) -> None:
    """Parse every action template and index the TBox now, so that the first compile (or a forked worker's) does not."""
    from sdt_kg.conditions import policies_of
    from planner.model.sparql import _parsed_ask, _parsed_update

    everything = policies_of(getattr(sdt, "actions", {}))
    for m in action_models(sdt, everything):
        for t in m.templates:
            _parsed_ask(t)
        if m.effect.strip():
            _parsed_update(m.effect)
    _tbox_facts(sdt, action_models(sdt, policies_of(getattr(sdt, "actions", {}), "alfred")))  # what ALFRED episodes use


# ------------------------------------------------------------------------------------ relevance
def _is_a(knowledge: Knowledge, cls: str, of: str) -> bool:
    return cls == of or of in knowledge.supers(cls)


_eq = str.__eq__  # an IRI against an IRI's text, in C: these loops read every triple of the scene
_CONTROLS, _IN_RECEPTACLE = SDT_NS + "controls", SDT_NS + "inReceptacle"


def relevant_objects(goal: Goal, box: Any, knowledge: Knowledge, extra: Iterable[str] = ()) -> set[str]:
    """objectIds the task needs: goal candidates, the places, activators and tools of the rules that
    produce the goal's states, slicing tools, and every receptacle holding one of them."""
    types = {oid: box.types.get(oid, oid.split("|", 1)[0]) for oid in box.object_triples}
    want: set[str] = set(extra)
    held = [oid for oid in box.held()] if hasattr(box, "held") else []
    want |= set(held)
    classes: set[str] = set()
    for v in goal.variables:
        classes.add(v.type)
        src = knowledge.piece_source(v.type)
        if src:
            classes.add(src)
    state_needs: list[tuple[str, str]] = []  # (class, state)
    for v in goal.variables:
        for s in goal.states_of(v.name):
            state_needs.append((v.type, s))
            src = knowledge.piece_source(v.type)
            if src:
                state_needs.append((src, s))
    rule_classes: set[str] = set()
    present = set(types.values())
    for cls, s in state_needs:
        for r in usable_rules(knowledge, s, cls, present):
            rule_classes |= set(r.placed_in) | set(r.activated_by) | set(r.tools) | set(r.container_placed_in)
    if any(knowledge.piece_source(v.type) or "Sliced" in goal.states_of(v.name) for v in goal.variables):
        for r in knowledge.rules():
            if r.kind == "SlicingRule":
                rule_classes |= set(r.tools)
    for oid, t in types.items():
        if any(_is_a(knowledge, t, c) for c in classes | rule_classes):
            want.add(oid)
    # activators linked to a wanted place (a knob for a burner, a faucet over a basin)
    for oid, triples in box.object_triples.items():
        for _, p, o in triples:
            if _eq(p, _CONTROLS) and _oid(box, o) in want and any(_is_a(knowledge, types[oid], c) for c in rule_classes):
                want.add(oid)
    for s, p, o in getattr(box, "derived", ()):
        if local(p) == "flowsInto" and _oid(box, o) in want:
            want.add(_oid(box, s))
    # containers of what is wanted (transitively): the model must see a closed drawer around an object
    frontier = list(want)
    while frontier:
        oid = frontier.pop()
        for _, p, o in box.object_triples.get(oid, ()):
            if _eq(p, _IN_RECEPTACLE):
                c = _oid(box, o)
                if c and c not in want:
                    want.add(c)
                    frontier.append(c)
    return {w for w in want if w in box.object_triples}


def interchangeable_pieces(want: Iterable[str], box: Any, goal: Goal, knowledge: Knowledge, dynamic: frozenset,
                           keep: Iterable[str] = ()) -> set[str]:
    """The pieces among ``want`` that the task can leave out: of the pieces one source was cut into that stand
    in the same dynamic state (same class, same receptacle, same states), the goal can use only as many as it
    counts objects of their class, so the others are interchangeable with those kept.

    Slicing makes seven or more equal pieces at once; grounding every action for each of them made the
    compile after a slicing step two to three times the first. A piece the agent holds or has moved, heated
    or cooled stands in a state of its own and is kept. The kept ones are the first by objectId.

    >>> held = SDT("isPickedUp")
    >>> class Box:  # three pieces of one apple on the counter; the agent holds the third
    ...     object_triples = {f"Apple|1|AppleSliced_{k}": [(k, SLICE_OF, "apple"), (k, IN, "counter"),
    ...                                                    (k, held, Literal(k == 2))] for k in range(3)}
    ...     types = dict.fromkeys(object_triples, "AppleSliced")
    >>> class Classes:  # no class is a subclass of another here
    ...     supers = staticmethod(lambda cls: set())
    >>> goal = Goal("AppleSliced", [], "Fridge")  # one piece in the fridge
    >>> sorted(interchangeable_pieces(Box.object_triples, Box, goal, Classes, frozenset({SLICE_OF, IN, held})))
    ['Apple|1|AppleSliced_1']
    """
    counts: dict[str, int] = {}
    for v in goal.variables:
        counts[v.type] = counts.get(v.type, 0) + 1
    if not counts:
        return set()
    groups: dict[tuple, list[str]] = {}
    kept = set(keep)
    for oid in want:
        triples = box.object_triples.get(oid, ())
        if oid in kept or not any(p == SLICE_OF for _, p, _ in triples):
            continue
        cls = box.types.get(oid, oid.split("|", 1)[0])
        need = sum(n for c, n in counts.items() if _is_a(knowledge, cls, c))
        if not need:
            continue
        state = frozenset((p, norm(o)) for _, p, o in triples if p in dynamic)
        groups.setdefault((cls, need, state), []).append(oid)
    out: set[str] = set()
    for (_, need, _), oids in groups.items():
        out.update(sorted(oids, key=_natural)[need:])
    return out


def with_pieces_made(task: Task, box: Any, new: Iterable[str], involving: Iterable[str] = ()) -> Task | None:
    """``task`` after the world cut sources it has placeholder pieces for: each placeholder renamed to a piece
    the world made of its source, or None when the scene's ``new`` objects are anything else (then compile again).

    A placeholder stands for one of the equal pieces a cut makes (see :func:`interchangeable_pieces`), so the
    task compiled before the cut already holds the one the task compiled after it would keep: its actions,
    rules and goal are the same formulas over the same atom ids, and only the atoms name the real piece. The
    pieces a step is about to use are taken first, then the first by objectId. The atom table is copied,
    never changed: a remembered grounding shares it.
    """
    if not task.placeholders:
        return None
    by_source: dict[Any, list[Any]] = {}
    for p_iri, src in task.placeholders.items():
        by_source.setdefault(src, []).append(p_iri)
    made: dict[Any, list[str]] = {}
    for oid in new:
        src = next((o for _, p, o in box.object_triples.get(oid, ()) if p == SLICE_OF), None)
        if src not in by_source:
            return None  # an object that is no piece of a source the task cut in its model
        made.setdefault(src, []).append(oid)
    first = set(x for x in involving if x)
    mapping: dict[Any, str] = {}
    for src, pieces in made.items():
        placeholders = sorted(by_source[src], key=str)
        order = sorted(pieces, key=lambda o: (o not in first, _natural(o)))
        if len(order) < len(placeholders) or any(o in first for o in order[len(placeholders):]):
            return None
        mapping.update(zip(placeholders, order))
    if not mapping:
        return None
    iri = {p_iri: box.iri(oid) for p_iri, oid in mapping.items()}
    old = task.atoms
    keys = old.keys if isinstance(old, _AtomTable) else [_atom_key(a) for a in old]
    table = _AtomTable()
    table.keys = []
    for a, k in zip(old, keys):
        s, p, o = a
        if s in iri or o in iri:
            a = (iri.get(s, s), p, iri.get(o, o))
            k = _atom_key(a)
        table.append(a)
        table.keys.append(k)
    atom_ids = {a: i for i, a in enumerate(table)}
    if len(atom_ids) != len(table):
        return None
    # the actions keep their arguments (the placeholder IRIs): their objectIds are now the pieces'
    ids = {**task.ids, **mapping}
    placeholders = {p_iri: src for p_iri, src in task.placeholders.items() if p_iri not in mapping}
    return dataclasses.replace(task, atoms=table, atom_ids=atom_ids, ids=ids, placeholders=placeholders, action_key=None)


def renamed_atoms(atoms: Iterable[Atom], before: Task, after: Task) -> set[Atom]:
    """``atoms`` of ``before`` named as in ``after`` (see :func:`with_pieces_made`; other atoms stay)."""
    table, get = after.atoms, before.atom_ids.get  # one atom id for an atom and its renamed form
    return {a if (i := get(a)) is None else table[i] for a in atoms}


_DIGITS = re.compile(r"(\d+)")


def _natural(oid: str) -> tuple:
    """objectId order with numbers compared as numbers (``AppleSliced_2`` before ``AppleSliced_10``)."""
    return tuple(int(t) if t.isdigit() else t for t in _DIGITS.split(oid))


def _oid(box: Any, iri: Any) -> str | None:
    from sdt_kg.namespaces import object_id_of

    try:
        return object_id_of(iri)
    except Exception:  # not an instance IRI
        return None


def usable_rules(knowledge: Knowledge, state: str, cls: str, present: set[str]) -> list[Any]:
    """The rules of the highest priority producing ``state`` for ``cls`` whose classes the scene has."""
    def ok(r: Any) -> bool:
        need = [r.placed_in, r.activated_by, r.tools, r.container_placed_in]
        return all(not cs or any(any(_is_a(knowledge, p, c) for p in present) for c in cs) for cs in need)

    rules = [r for r in knowledge.rules_producing(state, cls) if ok(r) and (r.placed_in or r.performed_by)]
    if not rules:
        return []
    top = max(r.priority for r in rules)
    return [r for r in rules if r.priority == top]


# ------------------------------------------------------------------------------------ compile
def compile_task(sdt: Any, goal: Goal, *, policies: frozenset[str] = frozenset(), history: Iterable[Atom] = (),
                 extra_objects: Iterable[str] = (), pieces_per_source: int | None = None,
                 produced: Iterable[str] = (), forbidden: frozenset = frozenset()) -> Task:
    """The ground task of reaching ``goal`` from the SDT's current scene."""
    knowledge = Knowledge.of(sdt)
    box = sdt.scene()
    goal = pieces_form(goal, knowledge)
    models = action_models(sdt, policies)
    dynamic = set()
    for m in models:
        dynamic |= written_properties(m.effect)
    sem = knowledge.state_semantics()
    for r in knowledge.rules():
        for s in r.produces:
            if s in sem:
                dynamic.add(SDT(sem[s].prop))
    dynamic.add(PRODUCED)
    extra_objects = tuple(extra_objects)
    want = relevant_objects(goal, box, knowledge, extra_objects)
    want -= interchangeable_pieces(want, box, goal, knowledge, frozenset(dynamic), keep=extra_objects)
    ids: dict[Any, str] = {box.iri(o): o for o in sorted(want)}
    types: dict[Any, str] = {box.iri(o): box.types.get(o, o.split("|", 1)[0]) for o in want}
    agent = box.agent_uri
    static = _tbox_facts(sdt, models).layer()
    init: set[Atom] = set()
    facts: list[tuple[Any, Any, Any]] = []  # the static ABox facts of the task (they key the ground-action cache)
    for oid in want:
        for s, p, o in box.object_triples[oid]:
            (init.add((s, p, norm(o))) if p in dynamic else facts.append((s, p, o)))
    for s, p, o in box.agent:
        (init.add((s, p, norm(o))) if p in dynamic else facts.append((s, p, o)))
    facts.extend(getattr(box, "derived", ()))
    static.extend(facts)
    # keep only dynamic atoms among task objects (a link to an excluded object is invisible to the task)
    inst = set(ids) | {agent}
    init = {a for a in init if a[0] in inst and (not isinstance(a[2], URIRef) or a[2] in inst or not str(a[2]).startswith(str(agent).rsplit("/", 1)[0]))}
    placeholders: dict[Any, Any] = {}
    per = pieces_per_source or max(1, max((goal.count(v.type) for v in goal.variables if knowledge.piece_source(v.type)), default=1))
    for iri, t in list(types.items()):
        piece = knowledge.slices_into(t)
        if piece is None or not any(v.type == piece or _is_a(knowledge, piece, v.type) for v in goal.variables):
            continue
        sliced = (iri, SDT("isSliced"), Literal(True))  # built once per object, not once per atom of the state
        if any(a == sliced for a in init):
            continue  # already in pieces: the world's pieces are in the task
        for k in range(per):
            pid = f"{ids[iri]}|{piece}_p{k}"
            p_iri = URIRef(str(iri) + f"%7C{piece}_p{k}")
            ids[p_iri], types[p_iri] = pid, piece
            placeholders[p_iri] = iri
            static.add(p_iri, PIECE_OF, iri)
            static.add(p_iri, SDT("objectId"), Literal(pid))
            for c in sdt.types_of(piece):
                static.add(p_iri, RDF.type, c)
    inst = frozenset(ids) | {agent}
    # the scene's other instances: never bound (their facts are not in the task's static layer anyway)
    excluded = frozenset(i for i in (box.iri(o) for o in box.object_triples) if i not in inst)
    values: dict[Any, set] = {}
    for st in sem.values():
        values.setdefault(SDT(st.prop), set()).add(norm(Literal(st.value)))
    for s, p, o in init:
        if isinstance(o, Literal):
            values.setdefault(p, set()).add(o)
    dom = Domain(static, frozenset(dynamic), inst, excluded, {k: frozenset(v) for k, v in values.items()})
    init_f = frozenset(init) | frozenset(history)
    task = Task(init_f, FALSE, [], [], ids, types, agent, placeholders, frozenset(dynamic))
    objs = sorted(ids, key=str)
    tool_rules = [r for r in knowledge.rules() if r.performed_by and r.tools]
    # ground actions depend on the objects and the static facts only, never on the state: reuse them
    # equal keys: the same objects, static facts, domain and goal, so the same ground actions (another
    # annotation of the same trajectory, or a replan in the same episode)
    cache_key = (id(sdt), tuple(sorted(ids.items(), key=lambda kv: str(kv[0]))), hash(frozenset(facts)), excluded,
                 tuple(sorted((str(k), tuple(sorted(map(str, v)))) for k, v in dom.values.items())), policies, len(models), goal)
    goal_f = goal_formula(goal, knowledge, types, agent, sem, placeholders, produced)  # whichever grounding serves
    if goal_f is False:
        raise UnstateableGoal(_why_unreachable(goal, knowledge, types))
    cached = _GROUND_CACHE.get(cache_key)
    if cached is not None:
        actions, rules_i, table, table_ids, origin = cached
        task.actions, task.rules, task.goal = _allowed(actions, ids, forbidden), list(rules_i), goal_f
        task.action_key = (cache_key, origin, forbidden)
        return intern(task, table, table_ids, actions_done=True)
    tbox_key = getattr(sdt, "tbox_key", None)
    # the grounding reads the ontology, the task's objects and static facts, and the initial state (relaxed
    # reachability): with all of those equal a grounding is what it was, and the rest runs as after one
    fresh_key = (cache_key, tbox_key, frozenset(facts), init_f) if isinstance(tbox_key, str) else None
    grounded = _GROUNDED.get(fresh_key) if fresh_key is not None else None
    if grounded is None:
        grounded = _ground_task(sdt, models, objs, agent, placeholders, dom, init_f, tool_rules, knowledge, types, sem,
                                static, goal, box)
        if fresh_key is not None:
            remember(_GROUNDED, fresh_key, grounded, GROUNDED_ENTRIES)
    task.actions, task.rules, task.goal = list(grounded[0]), list(grounded[1]), goal_f
    task = intern(task, [], {})
    _GROUND_CACHE.clear()  # one episode's objects and goal: the next compile is almost always the same
    # relaxed reachability grounds from the initial state: the key names the state it was grounded from, so
    # equal keys mean equal actions (a reused grounding keeps the state it came from)
    origin = init_f
    _GROUND_CACHE[cache_key] = (tuple(task.actions), tuple(task.rules), task.atoms, task.atom_ids, origin)
    task.actions = _allowed(task.actions, ids, forbidden)
    task.action_key = (cache_key, origin, forbidden)
    return task


def _ground_task(sdt: Any, models: Sequence[ActionModel], objs: Sequence[Any], agent: Any, placeholders: Mapping[Any, Any],
                 dom: Domain, init_f: frozenset, tool_rules: Sequence[Any], knowledge: Knowledge, types: Mapping[Any, str],
                 sem: Mapping[str, Any], static: StaticFacts, goal: Goal, box: Any) -> tuple[tuple[GroundAction, ...], tuple[GroundRule, ...]]:
    """The task's ground actions (world rules with an activator attached) and its other ground rules, before interning."""
    actions: list[GroundAction] = []
    implicit = implicit_actions(sdt)
    walks = [m for m in models if local(sdt.actions[m.name].iri) in implicit]
    walk_effects: dict[Any, list[CondEffect]] = {}  # per object walked to: the same for every action on it
    # relaxed reachability (as Fast Downward grounds): an action instance whose precondition needs an atom
    # no action can ever add (a held Drawer) is dropped; instances deferred for want of an atom are
    # retried once the atoms the other instances add are known
    possible: set[Atom] = set(init_f)
    single: dict[tuple[str, Any], frozenset | None] = {}  # (C_a part, its one argument) → the atoms it needs (a conjunction of literals)
    pending: list[tuple[ActionModel, tuple, Any]] = [
        (m, args, None) for m in sorted(models, key=lambda m: m.arity) for args in _arg_tuples(m.arity, objs, _dead_args(m, objs, agent, dom))]
    for _ in range(4):
        deferred = []
        grew = False
        for m, args, need in pending:
            # a retried instance defers again at the same C_a part while no way of meeting the precondition up
            # to it is possible yet (the parts before it held with fewer atoms, so they hold now)
            if need is None and m.arity == 2:
                need = _unmet_single_part(m, args, agent, dom, possible, single)
            if need is not None and not any(d <= possible for d in need):
                deferred.append((m, args, need))
                continue
            ga = _ground_action(m, args, agent, placeholders, dom, possible, tool_rules, knowledge, types, sem, objs,
                                walks, walk_effects)
            if ga is None:
                continue
            if isinstance(ga, _Deferred):
                deferred.append((m, args, ga.need))
                continue
            actions.append(ga)
            for ce in ga.effects:
                if not ce.add <= possible:
                    possible |= ce.add
                    grew = True
        pending = deferred
        if not pending or not grew:
            break
    rules = _ground_rules(knowledge, static, types, objs, sem, goal, box)
    return (tuple(_attach_activated_rules(actions, [r for r in rules if r.trigger is not True])),
            tuple(r for r in rules if r.trigger is True))


def _allowed(actions: Sequence[GroundAction], ids: Mapping[Any, str], forbidden: frozenset) -> list[GroundAction]:
    """Without the actions the world has refused for good in this episode (``(name, objectIds)``)."""
    if not forbidden:
        return list(actions)
    return [a for a in actions if (a.name, tuple(ids[x] for x in a.args)) not in forbidden]


def _atom_key(a: Atom) -> str:
    """The atom's terms as one string that sorts as the tuple of their strings would (one C comparison, not three).

    NUL joins the terms as "\\0\\0" and stands for itself as "\\0\\1": a term that ends sorts before one that
    goes on, whatever follows, as in a tuple.

    >>> a, b, c = ("s", "p", "o"), ("s", "pp", "a"), ("s", "p\\0", "o")
    >>> sorted([b, c, a], key=_atom_key) == sorted([b, c, a], key=lambda t: tuple(map(str, t)))
    True
    """
    return "\0\0".join(str(x).replace("\0", "\0\1") for x in a)


def _first(item: tuple) -> Any:
    return item[0]


class _AtomTable(list):
    """A task's atom table (atom id → atom) with each atom's sort key beside it (:func:`intern` sorts by them)."""

    keys: list[str]


def intern(task: Task, table: list[Atom], ids: dict[Atom, int], actions_done: bool = False) -> Task:
    """Number the atoms: states become sets of small ints, which hash and compare fast.

    ``table``/``ids`` may be shared with earlier tasks of the same objects (ids stay stable; new atoms
    are appended), and ``actions_done`` says the actions and rules are interned already.
    """

    done: dict[int, tuple[Any, Any]] = {}  # id → (formula or effect, its interned form): grounding shares them among actions

    def f(x: Formula) -> Formula:
        if x is True or x is False:
            return x
        k = x[0]
        if k == "atom":
            return ("atom", n(x[1]))
        hit = done.get(id(x))
        if hit is not None and hit[0] is x:
            return hit[1]
        out = ("not", f(x[1])) if k == "not" else (k, tuple(f(y) for y in x[1]))
        done[id(x)] = (x, out)
        return out

    keys = table.keys if isinstance(table, _AtomTable) else None
    if keys is None:
        table = _AtomTable(table)
        keys = table.keys = [_atom_key(a) for a in table]
    get = ids.get

    def n(a: Atom) -> int:
        i = get(a)
        if i is None:
            i = ids[a] = len(table)
            table.append(a)
            keys.append(_atom_key(a))
        return i

    def ns(atoms: Iterable[Atom]) -> frozenset:
        # numbered and inserted in a sorted order: a set's own order follows the string hash seed, and the
        # search's ties follow the numbers and the sets' order (a known atom's sort key is kept beside it)
        if not isinstance(atoms, (frozenset, set, tuple, list)):
            atoms = list(atoms)  # read twice below
        known = [get(a) for a in atoms]
        if None not in known:  # every atom numbered already: sort the ids by their atoms' keys (stable, as below)
            known.sort(key=keys.__getitem__)
            return frozenset(known)
        items = []
        fresh = False
        for a, i in zip(atoms, known):
            if i is None:
                fresh = True
                items.append((_atom_key(a), a, i))
            else:
                items.append((keys[i], a, i))
        items.sort(key=_first)  # stable, as sorted() was: equal keys keep the set's order
        if fresh:
            return frozenset(n(a) if i is None else i for _, a, i in items)
        return frozenset(i for _, _, i in items)

    def ce(e: CondEffect) -> CondEffect:
        hit = done.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        out = CondEffect(f(e.cond), ns(e.add), ns(e.delete))
        done[id(e)] = (e, out)
        return out

    task.init = ns(task.init)
    task.goal = f(task.goal)
    if not actions_done:
        task.actions = [GroundAction(a.name, a.args, f(a.pre), tuple(ce(e) for e in a.effects)) for a in task.actions]
        task.rules = [GroundRule(r.name, f(r.cond), f(r.trigger), ns(r.add), ns(r.delete)) for r in task.rules]
    task.atoms, task.atom_ids = table, ids
    f = n = None  # type: ignore[assignment]  # the closures refer to themselves: a cycle would keep ``done`` for the collector
    return task


def _ground_action(m: ActionModel, args: tuple, agent: Any, placeholders: Mapping[Any, Any], dom: Domain,
                   possible: set, tool_rules: Sequence[Any], knowledge: Knowledge, types: Mapping[Any, str],
                   sem: Mapping[str, Any], objs: Sequence[Any], walks: Sequence[ActionModel],
                   walk_effects: dict[Any, list[CondEffect]]) -> "GroundAction | _Deferred | None":
    """One action instance, None when its precondition can never hold, :class:`_Deferred` when it needs an
    atom that nothing known so far adds."""
    params = {"agent": agent, "object": args[0] if args else None, "target": args[1] if len(args) > 1 else None}
    pre = TRUE
    try:
        for t in m.templates:
            pre = conj([pre, compile_ask(t, params, dom)])
            if pre is False:
                return None
            need = positive_dnf(pre)
            if not any(d <= possible for d in need):
                return _Deferred(need)
        effects = compile_update(m.effect, params, dom) if m.effect.strip() else []
    except UnsupportedTemplate as exc:
        raise UnsupportedTemplate(f"action {m.name}: {exc}") from None
    for p in args:  # a placeholder piece takes part only once it exists
        if p in placeholders:
            pre = conj([pre, atom((p, SLICE_OF, placeholders[p]))])
    effects += _tool_rule_effects(m.name, args, tool_rules, knowledge, types, agent, sem, objs)
    if args and m not in walks:  # the executor walks to the action's last object first (sdt:implicitBefore)
        if args[-1] not in walk_effects:
            walk_effects[args[-1]] = [e for w in walks for e in compile_update(w.effect, {"agent": agent, "object": args[-1]}, dom)]
        effects = list(effects) + walk_effects[args[-1]]
    return GroundAction(m.name, tuple(args), pre, tuple(merge_effects(effects)))


def _unmet_single_part(m: ActionModel, args: tuple, agent: Any, dom: Domain, possible: set,
                       single: dict[tuple[str, Any], frozenset | None]) -> list[frozenset] | None:
    """The atoms a C_a part naming one argument of a pair needs, when they are not all possible yet (else None).

    Only parts that are a conjunction of literals count: every relaxed way of meeting the pair's precondition
    then contains their positive atoms, so the pair could not be grounded now (PutObject of something nothing
    picks up); one part computed per object serves all its pairs."""
    for t in m.templates:
        names = template_variables(t)
        for pos, name in enumerate(("object", "target")):
            if name not in names or ("target", "object")[pos] in names:
                continue
            key = (t, args[pos])
            if key not in single:
                f = compile_ask(t, {"agent": agent, name: args[pos]}, dom)
                lits = _literals(f) if f is not False else None
                single[key] = lits
            req = single[key]
            if req is not None and not req <= possible:
                return [req]
    return None


def _literals(f: Formula) -> frozenset | None:
    """The positive atoms of a literal or a conjunction of literals; None for anything else."""
    if f is True:
        return frozenset()
    if f is False:
        return None
    parts = f[1] if f[0] == "and" else (f,)
    out = []
    for x in parts:
        if x is True or x is False:
            return None
        if x[0] == "atom":
            out.append(x[1])
        elif not (x[0] == "not" and x[1] is not True and x[1] is not False and x[1][0] == "atom"):
            return None
    return frozenset(out)


@dataclass(frozen=True)
class _Deferred:
    """An action instance put off: ``need`` is the relaxed precondition up to the C_a part that none of the
    atoms possible so far meets (a retry is owed only once one of its disjuncts is possible)."""

    need: list[frozenset]


def _attach_activated_rules(actions: list[GroundAction], rules: Sequence[GroundRule]) -> list[GroundAction]:
    """A rule with an activator acts through the action that switches the activator on: it becomes that
    action's conditional effect (the rest of its condition read before the action, which does not change it)."""
    if not rules:
        return actions
    by_trigger: dict[Atom, list[GroundRule]] = {}
    for r in rules:
        for x, pos in atoms_of(r.trigger):
            if pos:
                by_trigger.setdefault(x, []).append(r)
    out = []
    for a in actions:
        extra = []
        for ce in a.effects:
            for x in ce.add:
                for r in by_trigger.get(x, ()):
                    cond = conj([ce.cond, substitute(r.cond, {x: True}), neg(atom(x))])
                    if cond is not False:
                        extra.append(CondEffect(cond, r.add, r.delete))
        out.append(GroundAction(a.name, a.args, a.pre, a.effects + tuple(extra)) if extra else a)
    return out


def _arg_tuples(arity: int, objs: Sequence[Any], dead: tuple[set, set] = (set(), set())) -> Iterable[tuple[Any, ...]]:
    if arity == 0:
        return [()]
    if arity == 1:
        return [(o,) for o in objs]
    return [(a, b) for a in objs if a not in dead[0] for b in objs if a != b and b not in dead[1]]


def _dead_args(m: ActionModel, objs: Sequence[Any], agent: Any, dom: Domain) -> tuple[set, set]:
    """Objects that make a two-argument action's precondition false whatever the other argument is: a C_a
    part naming only one of them is false for it (a non-receptacle as PutObject's target). Those pairs would
    all be dropped, one by one; the parts' values are the ones the pairs' grounding reads (the same memo)."""
    dead: tuple[set, set] = (set(), set())
    if m.arity != 2:
        return dead
    try:
        for t in m.templates:
            names = template_variables(t)
            for pos, name in enumerate(("object", "target")):
                if name in names and ("target", "object")[pos] not in names:
                    for o in objs:
                        params = {"agent": agent, "object": o if pos == 0 else None, "target": o if pos == 1 else None}
                        if compile_ask(t, params, dom) is False:
                            dead[pos].add(o)
    except UnsupportedTemplate as exc:
        raise UnsupportedTemplate(f"action {m.name}: {exc}") from None
    return dead


def _state_atoms(o: Any, state: str, sem: Mapping[str, Any]) -> tuple[frozenset, frozenset]:
    """(add, delete) that put ``o`` in ``state`` (a boolean false is the absence of true, as the ABox reads)."""
    st = sem[state]
    prop = SDT(st.prop)
    val = norm(Literal(st.value))
    others = {norm(Literal(x.value)) for x in sem.values() if x.prop == st.prop and x.value != st.value}
    if isinstance(st.value, bool):
        others.add(norm(Literal(not st.value)))
    return frozenset({(o, prop, val)}), frozenset((o, prop, v) for v in others)


def _state_holds(o: Any, state: str, sem: Mapping[str, Any]) -> Formula:
    st = sem[state]
    prop = SDT(st.prop)
    if st.value is False:
        return neg(atom((o, prop, Literal(True))))
    return atom((o, prop, norm(Literal(st.value))))


def _tool_rule_effects(action: str, args: tuple, rules: Sequence[Any], knowledge: Knowledge, types: Mapping[Any, str],
                       agent: Any, sem: Mapping[str, Any], objs: Sequence[Any]) -> tuple[CondEffect, ...]:
    out = []
    if not args:
        return ()
    o = args[0]
    for r in rules:
        if r.performed_by != action or not knowledge.rule_applies(r, types[o]):
            continue
        tools = [h for h in objs if any(_is_a(knowledge, types[h], t) for t in r.tools)]
        cond = disj(atom((agent, HOLDS, h)) for h in tools)
        for s in r.produces:
            if s in sem:
                add, dele = _state_atoms(o, s, sem)
                out.append(CondEffect(cond, add | {(o, PRODUCED, SDT(s))}, dele))
    return tuple(out)


def _ground_rules(knowledge: Knowledge, static: StaticFacts, types: Mapping[Any, str], objs: Sequence[Any],
                  sem: Mapping[str, Any], goal: Goal, box: Any) -> list[GroundRule]:
    present = set(types.values())
    out: list[GroundRule] = []
    of = lambda cs: [x for x in objs if any(_is_a(knowledge, types[x], c) for c in cs)]  # noqa: E731
    # the rules that touch what the goal asks for: its states, and the states sharing their ABox property
    props = {sem[s].prop for v in goal.variables for s in goal.states_of(v.name) if s in sem}
    states = sorted({s for r in knowledge.rules() for s in r.produces if s in sem and sem[s].prop in props})
    for o in objs:
        for s in states:
            for r in usable_rules(knowledge, s, types[o], present):
                if not r.placed_in:
                    continue  # tool rules act through their action
                for c in of(r.placed_in):
                    if c == o:
                        continue
                    places = [(c, TRUE)]
                    if r.container_placed_in:
                        places = [(b, atom((c, IN, b))) for b in of(r.container_placed_in)]
                    for p, on_place in places:
                        act = _activation(r, p, static, objs, types, knowledge)
                        if act is False:
                            continue
                        cond = conj([atom((o, IN, c)), on_place, act if act is not None else TRUE,
                                     atom((c, OPEN, Literal(False))) if r.requires_closed else TRUE])
                        add, dele = _state_atoms(o, s, sem)
                        out.append(GroundRule(f"{r.name}({types[o]})", cond, act if act is not None else TRUE,
                                              add | {(o, PRODUCED, SDT(s))}, dele))
    return out


def _activation(r: Any, place: Any, static: StaticFacts, objs: Sequence[Any], types: Mapping[Any, str],
                knowledge: Knowledge) -> Formula | None:
    """What switches the rule on at ``place``: None when nothing needs to (the Fridge)."""
    if not r.activated_by:
        return None
    on = lambda x: atom((x, TOGGLED, Literal(True)))  # noqa: E731
    if r.activator_relation in (None, "self"):
        return on(place) if any(_is_a(knowledge, types[place], a) for a in r.activated_by) else FALSE
    rel = SDT(r.activator_relation)
    acts = [k for k in objs if any(_is_a(knowledge, types[k], a) for a in r.activated_by) and place in static.objects(rel, k)]
    return disj(on(k) for k in acts)


# ------------------------------------------------------------------------------------ goals
def pieces_form(goal: Goal, knowledge: Knowledge) -> Goal:
    """``Sliced`` on a class that slices into pieces → a variable of the piece class (ALFRED's reading)."""
    variables, conds, changed = [], [], False
    for v in goal.variables:
        piece = knowledge.slices_into(v.type)
        sliced = [s for s in goal.states_of(v.name) if knowledge.transforms(s)] if piece else []
        if piece and sliced:
            variables.append(ObjectVar(v.name, piece))
            changed = True
        else:
            variables.append(v)
    for c in goal.conditions:
        if isinstance(c, State) and knowledge.slices_into(goal.var(c.var).type) and knowledge.transforms(c.state):
            continue
        conds.append(c)
    if not changed:
        return goal
    if not conds:  # "slice the apple": a piece must exist
        return Goal(variables=variables, conditions=[State(variables[0].name, "__exists__")])  # type: ignore[arg-type]
    return Goal(variables=variables, conditions=conds)


def goal_formula(goal: Goal, knowledge: Knowledge, types: Mapping[Any, str], agent: Any, sem: Mapping[str, Any],
                 placeholders: Mapping[Any, Any], produced: Iterable[str] = ()) -> Formula:
    """The goal over the task's objects: a disjunction over assignments of distinct objects."""
    for c in goal.conditions:
        if isinstance(c, State) and c.state != "__exists__" and c.state not in sem:
            raise UnstateableGoal(f"unknown state {c.state!r}; the SDT's states are: {', '.join(sorted(sem))}")
    cands = {v.name: sorted((x for x, t in types.items() if _is_a(knowledge, t, v.type)), key=str) for v in goal.variables}
    for v in goal.variables:
        if not cands[v.name]:
            raise UnstateableGoal(f"the scene has no {v.type} (nor a subclass of it) for the goal's {v.name}")
    produced = set(produced)
    names = [v.name for v in goal.variables]
    alts = []
    for combo in itertools.product(*(cands[n] for n in names)):
        if len(set(combo)) != len(combo):
            continue
        b = dict(zip(names, combo))
        parts: list[Formula] = []
        for x in combo:
            if x in placeholders:
                parts.append(atom((x, SLICE_OF, placeholders[x])))
        for c in goal.conditions:
            if isinstance(c, State):
                if c.state == "__exists__":
                    continue
                parts.append(_state_holds(b[c.var], c.state, sem))
                if c.state in produced:
                    parts.append(atom((b[c.var], PRODUCED, SDT(c.state))))
            elif isinstance(c, InReceptacle):
                parts.append(atom((b[c.var], IN, b[c.receptacle])))
            elif isinstance(c, Held):
                parts.append(atom((agent, HOLDS, b[c.var])))
            elif isinstance(c, Near):
                parts.append(atom((agent, NEAR, b[c.var])))
        f = conj(parts)
        if f is not False:
            alts.append(f)
        if len(alts) > 4000:
            break
    return disj(alts)


def _why_unreachable(goal: Goal, knowledge: Knowledge, types: Mapping[Any, str]) -> str:
    """Say which variables the scene cannot fill with distinct objects."""
    parts = []
    for t in goal.types():
        need = goal.count(t)
        have = sum(1 for x in types.values() if _is_a(knowledge, x, t))
        if have < need:
            parts.append(f"the goal needs {need} distinct {t} objects and the scene has {have}")
    why = "; ".join(parts) or "no assignment of distinct scene objects meets every condition"
    return f"{why} (goal: {goal})"
