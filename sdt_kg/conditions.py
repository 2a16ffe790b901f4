"""C_a: action preconditions read from the ontology and evaluated as SPARQL ASK.

Each ``sdt:Action`` individual carries ordered ``sdt:Precondition`` parts (an ASK
template and an explanation template, see ``ontology/sdt-actions.ttl``). This module
compiles them once per TBox:

* the *fast path* is one ASK, the conjunction of all parts, evaluated with the
  variables ``?agent ?object ?target`` bound (prepared-query style, no string
  substitution);
* only when it fails are the parts evaluated one by one, to name every failing part
  and fill the explanation of the first one (optionally with its ``sdt:detailQuery``);
* when it holds, the action's ``sdt:noOpWhen`` conditions are asked: the world would do the
  step but nothing would change (OpenObject on an open object), so the result stays valid and
  carries ``no_op=True`` with a note the planner uses to skip the step;
* ``sdt:ActionPolicy`` individuals add parts to an action's C_a only while they are switched
  on (``policies``): e.g. ALFRED's knife rule for SliceObject, enforced by ALFRED's task layer
  and not by the raw 5.x world.

Nothing about a particular action lives in code: editing a template in the Turtle
changes the condition.
"""
from __future__ import annotations

import functools
import re
import string
from dataclasses import dataclass, field
from typing import Any, Mapping

from rdflib import Literal, URIRef
from rdflib.term import Node

from .errors import SDTError, SDTQueryError
from .namespaces import INST_BASE, SDT, local_name, object_id_of
from .store import Store

_VARS = ("agent", "object", "target")
# VALUES with UNDEF puts the three variables in scope, which SEP-0007 substitution needs
_VALUES = "VALUES (?agent ?object ?target) { (UNDEF UNDEF UNDEF) } "
_ASK_RE = re.compile(r"^\s*ASK\s*(?:WHERE\s*)?\{(?P<body>.*)\}\s*$", re.S | re.I)


@dataclass(frozen=True)
class Part:
    """One precondition part of an action."""

    order: int
    label: str
    ask: str  # the template as written in the ontology
    explanation: str
    detail: str | None
    query: str  # the executable ASK (variables put in scope)
    detail_query: str | None


@dataclass(frozen=True)
class Effect:
    """An expected effect: ``on`` ∈ {object, target, agent} gets ``property`` = ``value``."""

    on: str
    property: URIRef
    value: Any


@dataclass(frozen=True)
class ActionSpec:
    """An action as the ontology defines it."""

    name: str
    iri: URIRef
    arity: int
    kind: str  # HighLevelAction | RecoveryAction | Action
    parts: tuple[Part, ...]
    effects: tuple[Effect, ...]
    combined: str  # the conjunction of all parts, as one ASK
    no_ops: tuple[Part, ...] = ()  # sdt:noOpWhen: valid, but the world would not change
    policy_parts: tuple[tuple[str, Part], ...] = ()  # (policy local name, part) of sdt:ActionPolicy individuals
    policy_contexts: tuple[tuple[str, str], ...] = ()  # (policy local name, sdt:policyContext)
    _combined_by_policies: dict[frozenset[str], str] = field(default_factory=dict, compare=False, repr=False)

    def policies(self) -> frozenset[str]:
        """Local names of the policies that extend this action."""
        return frozenset(n for n, _ in self.policy_parts)

    def parts_with(self, policies: frozenset[str]) -> tuple[Part, ...]:
        """The parts of C_a with the given policies switched on, by order."""
        extra = [p for n, p in self.policy_parts if n in policies]
        if not extra:
            return self.parts
        return tuple(sorted(self.parts + tuple(extra), key=lambda p: (p.order, p.label)))

    def combined_with(self, policies: frozenset[str]) -> str:
        """The one-ASK conjunction of :meth:`parts_with` (cached per policy set)."""
        active = policies & self.policies()
        if not active:
            return self.combined
        q = self._combined_by_policies.get(active)
        if q is None:
            q = self._combined_by_policies[active] = _conjunction(self.parts_with(active), self.name)
        return q


@dataclass(frozen=True)
class CheckResult:
    """The verdict of C_a for one grounded action; ``bool(result) == result.valid``."""

    valid: bool
    explanation: str
    failed_parts: tuple[str, ...]
    action: str
    object_id: str | None = None
    target_id: str | None = None
    candidates_tried: int = 1
    extra: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    no_op: bool = False  # valid, but the world would not change (an sdt:noOpWhen condition holds)
    note: str = ""  # the no-op condition's explanation

    def __bool__(self) -> bool:
        return self.valid

    @property
    def failed(self) -> list[str]:
        """Labels of the failing precondition parts (ARCHITECTURE.md name)."""
        return list(self.failed_parts)

    def triplet(self) -> list[Any]:
        """The paper's triplet form ``[Action, Object1, Object2 | 0]``."""
        return [self.action, self.object_id or 0, self.target_id or 0]

    def to_dict(self) -> dict[str, Any]:
        return {
            "valid": self.valid,
            "explanation": self.explanation,
            "failed_parts": list(self.failed_parts),
            "action": self.action,
            "object": self.object_id,
            "target": self.target_id,
            "no_op": self.no_op,
            "note": self.note,
        }


def _body(template: str, where: str) -> str:
    m = _ASK_RE.match(template)
    if not m:
        raise SDTError(f"{where}: the askTemplate must have the form 'ASK {{ ... }}', got: {template.strip()[:120]!r}")
    return m.group("body")


def _in_scope(query: str) -> str:
    """Insert the VALUES clause just inside the first '{' (the WHERE group)."""
    i = query.find("{")
    if i < 0:
        raise SDTError(f"query has no group pattern: {query[:120]!r}")
    return query[: i + 1] + " " + _VALUES + query[i + 1 :]


_ACTIONS_Q = """
SELECT ?a ?name ?arity ?kind WHERE {
  ?a a ?kind ; sdt:thorAction ?name .
  FILTER (?kind IN (sdt:HighLevelAction, sdt:RecoveryAction, sdt:Action))
  OPTIONAL { ?a sdt:arity ?arity }
}"""
_PARTS_Q = """
SELECT ?a ?order ?label ?ask ?expl ?detail WHERE {
  ?a sdt:thorAction ?name ; sdt:hasPrecondition ?p .
  ?p sdt:askTemplate ?ask .
  OPTIONAL { ?p sdt:order ?order }
  OPTIONAL { ?p rdfs:label ?label }
  OPTIONAL { ?p sdt:explanation ?expl }
  OPTIONAL { ?p sdt:detailQuery ?detail }
}"""
_NOOPS_Q = """
SELECT ?a ?label ?ask ?expl WHERE {
  ?a sdt:thorAction ?name ; sdt:noOpWhen ?n .
  ?n sdt:askTemplate ?ask .
  OPTIONAL { ?n rdfs:label ?label }
  OPTIONAL { ?n sdt:explanation ?expl }
}"""
_POLICY_Q = """
SELECT ?pol ?a ?order ?label ?ask ?expl ?detail WHERE {
  ?pol a sdt:ActionPolicy ; sdt:policyFor ?a ; sdt:hasPrecondition ?p .
  ?p sdt:askTemplate ?ask .
  OPTIONAL { ?p sdt:order ?order }
  OPTIONAL { ?p rdfs:label ?label }
  OPTIONAL { ?p sdt:explanation ?expl }
  OPTIONAL { ?p sdt:detailQuery ?detail }
}"""
_EFFECTS_Q = """
SELECT ?a ?tmpl WHERE { ?a sdt:thorAction ?name ; sdt:effectTemplate ?tmpl }"""
_ROLES = ("object", "target", "agent")


@functools.lru_cache(maxsize=256)  # the same few templates are read by C_a's loader and the goal validator
def template_effects(template: str) -> tuple[Effect, ...]:
    """The state an effect template sets: each INSERT of a constant on ``?object``, ``?target`` or ``?agent``.

    The effect template (``sdt:effectTemplate``) is the one statement of what an action does; this reads
    the part of it that names a fixed value, for those who reason about single properties (the failure
    resolver's enabling steps, the goal validator's reachable states).

    >>> [(e.on, e.property.split("#")[1], e.value) for e in template_effects(
    ...     "DELETE { ?object sdt:isOpen false } INSERT { ?object sdt:isOpen true } WHERE { }")]
    [('object', 'isOpen', True)]
    """
    from rdflib.plugins.sparql.algebra import translateUpdate
    from rdflib.plugins.sparql.parser import parseUpdate
    from rdflib.term import Variable

    try:
        update = translateUpdate(parseUpdate(f"PREFIX sdt: <{SDT}>\n{template}"))
    except Exception as exc:  # noqa: BLE001 - the parser raises several types; report one
        raise SDTError(f"effect template is not SPARQL Update: {exc}\n{template}") from exc
    out: list[Effect] = []
    for op in update.algebra:
        for s, p, o in ((getattr(op, "insert", None) or {}).get("triples") or ()):
            if isinstance(s, Variable) and str(s) in _ROLES and isinstance(p, URIRef) and isinstance(o, (Literal, URIRef)) \
                    and not isinstance(o, Variable):
                e = Effect(str(s), p, o.toPython() if isinstance(o, Literal) else o)
                if e not in out:
                    out.append(e)
    return tuple(sorted(out, key=lambda e: (e.on, str(e.property))))


def _part(where: str, order: Any, label: Any, ask: Any, expl: Any, detail: Any) -> Part:
    body = _body(str(ask), where)
    n = int(order.toPython()) if order is not None else 999
    return Part(
        order=n,
        label=str(label) if label is not None else f"part {n}",
        ask=str(ask),
        explanation=str(expl) if expl is not None else f"{{action}}: precondition {n} does not hold",
        detail=str(detail) if detail is not None else None,
        query="ASK { " + _VALUES + body + " }",
        detail_query=_in_scope(str(detail)) if detail is not None else None,
    )


def _conjunction(parts: tuple[Part, ...], name: str) -> str:
    return "ASK { " + _VALUES + " ".join("{ " + _body(p.ask, name) + " }" for p in parts) + " }"


def policies_of(actions: Mapping[str, ActionSpec], context: str | None = None) -> frozenset[str]:
    """Local names of the policies of ``actions`` (only those of ``context``, e.g. "alfred", when given)."""
    return frozenset(n for spec in actions.values() for n, c in spec.policy_contexts if context is None or c == context)


def load_actions(store: Store) -> dict[str, ActionSpec]:
    """Read every action from the store's TBox and compile its C_a queries (validated by parsing)."""
    _, rows = store.select(_ACTIONS_Q)
    heads: dict[URIRef, dict[str, Any]] = {}
    rank = {SDT.HighLevelAction: 2, SDT.RecoveryAction: 2, SDT.Action: 1}
    for a, name, arity, kind in rows:
        h = heads.setdefault(a, {"name": str(name), "arity": None, "kind": kind})
        if arity is not None:
            h["arity"] = int(arity.toPython())
        if rank.get(kind, 0) > rank.get(h["kind"], 0):
            h["kind"] = kind
    parts: dict[URIRef, list[Part]] = {a: [] for a in heads}
    _, prow = store.select(_PARTS_Q)
    for a, order, label, ask, expl, detail in prow:
        if a not in heads:
            continue
        parts[a].append(_part(f"{heads[a]['name']} precondition {order}", order, label, ask, expl, detail))
    no_ops: dict[URIRef, list[Part]] = {a: [] for a in heads}
    _, nrow = store.select(_NOOPS_Q)
    for a, label, ask, expl in nrow:
        if a in heads:
            no_ops[a].append(_part(f"{heads[a]['name']} no-op condition", None, label, ask, expl, None))
    policy: dict[URIRef, list[tuple[str, Part]]] = {a: [] for a in heads}
    _, polrow = store.select(_POLICY_Q)
    for pol, a, order, label, ask, expl, detail in polrow:
        if a in heads:
            where = f"policy {local_name(pol)} on {heads[a]['name']}, precondition {order}"
            policy[a].append((local_name(pol), _part(where, order, label, ask, expl, detail)))
    contexts: dict[URIRef, set[tuple[str, str]]] = {a: set() for a in heads}
    _, crow = store.select("SELECT ?pol ?a ?ctx WHERE { ?pol a sdt:ActionPolicy ; sdt:policyFor ?a ; sdt:policyContext ?ctx }")
    for pol, a, ctx in crow:
        if a in heads:
            contexts[a].add((local_name(pol), str(ctx)))
    effects: dict[URIRef, list[Effect]] = {a: [] for a in heads}
    _, erow = store.select(_EFFECTS_Q)
    for a, tmpl in erow:
        if a in effects:
            effects[a].extend(e for e in template_effects(str(tmpl)) if e not in effects[a])
    out: dict[str, ActionSpec] = {}
    for a, h in heads.items():
        ps = tuple(sorted(parts[a], key=lambda p: (p.order, p.label)))
        combined = _conjunction(ps, h["name"])
        arity = h["arity"] if h["arity"] is not None else 1
        spec = ActionSpec(
            name=h["name"], iri=URIRef(a), arity=arity, kind=local_name(h["kind"]), parts=ps,
            effects=tuple(sorted(effects[a], key=lambda e: (e.on, str(e.property)))), combined=combined,
            no_ops=tuple(sorted(no_ops[a], key=lambda p: p.label)),
            policy_parts=tuple(sorted(policy[a], key=lambda np: (np[0], np[1].order, np[1].label))),
            policy_contexts=tuple(sorted(contexts[a])),
        )
        extra = list(spec.no_ops) + [p for _, p in spec.policy_parts]
        checks = [spec.combined, spec.combined_with(spec.policies())] + [p.query for p in ps + tuple(extra)]
        for q in checks + [p.detail_query for p in ps + tuple(extra) if p.detail_query]:
            try:  # parse now, so a broken template fails at load with its action named
                store.ask(q) if q.lstrip().upper().startswith("ASK") else store.select(q)
            except SDTQueryError as exc:
                raise SDTError(f"action {spec.name}: a precondition template does not parse: {exc.message}") from exc
        out[spec.name] = spec
    return out


class _Fill(dict):  # type: ignore[type-arg]
    """format_map dict that leaves unknown placeholders visible instead of raising."""

    def __missing__(self, key: str) -> str:
        return "{" + key + "}"


def display(term: Node | None) -> str:
    """Instance IRI → objectId, class IRI → local name, literal → its value."""
    if term is None:
        return "nothing"
    if isinstance(term, URIRef):
        s = str(term)
        if s.startswith(INST_BASE):
            return object_id_of(s)
        return local_name(s)
    if isinstance(term, Literal):
        v = term.toPython()
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        return str(v)
    return str(term)


def explain(store: Store, part: Part, bindings: Mapping[str, Node], context: Mapping[str, str]) -> str:
    """Fill a part's explanation template from the context and its detail query."""
    values: dict[str, str] = dict(context)
    if part.detail:
        # SELECT substitution needs projected variables, so detail queries get the values inline
        vals = " ".join(bindings[v].n3() if v in bindings else "UNDEF" for v in _VARS)
        q = _in_scope(part.detail).replace(_VALUES, f"VALUES (?agent ?object ?target) {{ ({vals}) }} ", 1)
        names, rows = store.select(q)
        for i, n in enumerate(names):
            vals = [display(r[i]) for r in rows if r[i] is not None]
            if vals:  # sorted: stores return rows in no defined order, explanations must not vary
                values[n] = ", ".join(sorted(dict.fromkeys(vals)))
    return string.Formatter().vformat(part.explanation, (), _Fill(values))


def evaluate(
    store: Store,
    spec: ActionSpec,
    bindings: Mapping[str, Node],
    context: Mapping[str, str],
    object_id: str | None,
    target_id: str | None,
    policies: frozenset[str] = frozenset(),
) -> CheckResult:
    """C_a for bound arguments: fast conjunction first, parts one by one only on failure.

    ``policies``: local names of the sdt:ActionPolicy individuals switched on (none: the raw world).
    A valid result is marked ``no_op`` when one of the action's sdt:noOpWhen conditions holds.
    """
    ask = store.ask
    if store.batches_asks:  # a remote store: every ASK of this check in one round trip
        qs = [spec.combined_with(policies), *(n.query for n in spec.no_ops), *(p.query for p in spec.parts_with(policies))]
        known = dict(zip(qs, store.ask_many(qs, bindings)))
        ask = lambda q, b: known[q] if q in known else store.ask(q, b)  # noqa: E731
    if ask(spec.combined_with(policies), bindings):
        for n in spec.no_ops:
            if ask(n.query, bindings):
                return CheckResult(True, "", (), spec.name, object_id, target_id, no_op=True,
                                   note=explain(store, n, bindings, context))
        return CheckResult(True, "", (), spec.name, object_id, target_id)
    failed = [p for p in spec.parts_with(policies) if not ask(p.query, bindings)]
    if not failed:  # cannot happen for a well-formed conjunction; say so rather than guess
        return CheckResult(False, f"{spec.name}: the preconditions do not hold together", (), spec.name, object_id, target_id)
    text = explain(store, failed[0], bindings, context)
    return CheckResult(False, text, tuple(p.label for p in failed), spec.name, object_id, target_id)
