"""Partial evaluation of the ontology's SPARQL templates into ground planning formulas.

C_a is a SPARQL ASK template per precondition part (``sdt:askTemplate``); an action's effect
is a SPARQL Update template (``sdt:effectTemplate``). The planning model is generated from the
same text: every triple pattern over a *static* property (types, the TBox, ``sdt:controls``)
is evaluated now, against :class:`StaticFacts`; every pattern over a *dynamic* property (one
that some effect writes: ``sdt:isOpen``, ``sdt:holds``, …) becomes a ground atom of the
planning state. What remains is a formula over those atoms, so the planner's precondition
and the reasoner's gate are one statement.

The supported SPARQL subset is what the templates use: basic graph patterns, joins,
``FILTER NOT EXISTS { … }``, ``FILTER (?a = ?b)`` / ``!=``, ``&&`` / ``||`` / ``!``, and for
updates ``DELETE { … } INSERT { … } WHERE { … }`` operations separated by ``;`` (each is
evaluated against the state before the action, as PDDL effects are). Anything else raises
:class:`UnsupportedTemplate` naming the construct.
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Mapping, Sequence

from rdflib import Literal, URIRef, Variable
from rdflib.namespace import OWL, RDF, RDFS, SKOS, XSD
from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.algebra import translateGroupGraphPattern, translateUpdate
from rdflib.plugins.sparql.parser import parseUpdate
from rdflib.plugins.sparql.parserutils import CompValue

from planner.model.formula import FALSE, TRUE, Atom, Formula, atom, conj, disj, neg

SDT_NS = "https://w3id.org/sdt-planner/ontology#"
PREFIXES = {"sdt": SDT_NS, "rdf": str(RDF), "rdfs": str(RDFS), "owl": str(OWL), "xsd": str(XSD), "skos": str(SKOS)}
_PROLOGUE = "".join(f"PREFIX {k}: <{v}>\n" for k, v in PREFIXES.items())


class UnsupportedTemplate(ValueError):
    """A template uses SPARQL the planning compiler cannot turn into a formula."""


def norm(term: Any) -> Any:
    """One canonical form per RDF term (``"true"^^xsd:boolean`` and ``true`` are the same literal)."""
    if isinstance(term, Literal):
        return _norm_literal(term)
    return term


@functools.lru_cache(maxsize=65536)
def _norm_literal(term: Literal) -> Literal:
    v = term.toPython()
    return Literal(v) if isinstance(v, (bool, int, float, str)) else term


@dataclass
class StaticFacts:
    """An index of the triples that no action changes (TBox, closure, static ABox facts)."""

    by_ps: dict[tuple[Any, Any], set[Any]] = field(default_factory=dict)
    by_po: dict[tuple[Any, Any], set[Any]] = field(default_factory=dict)
    by_p: dict[Any, set[tuple[Any, Any]]] = field(default_factory=dict)

    def add(self, s: Any, p: Any, o: Any) -> None:
        o = norm(o)
        self.by_ps.setdefault((p, s), set()).add(o)
        self.by_po.setdefault((p, o), set()).add(s)
        self.by_p.setdefault(p, set()).add((s, o))

    def extend(self, triples: Iterable[tuple[Any, Any, Any]]) -> None:
        for s, p, o in triples:
            self.add(s, p, o)

    def copy(self) -> "StaticFacts":
        out = StaticFacts()
        out.by_ps = {k: set(v) for k, v in self.by_ps.items()}
        out.by_po = {k: set(v) for k, v in self.by_po.items()}
        out.by_p = {k: set(v) for k, v in self.by_p.items()}
        return out

    def match(self, s: Any, p: Any, o: Any) -> Iterator[tuple[Any, Any]]:
        """(s, o) pairs matching a pattern whose unbound positions are None (the property is bound)."""
        if s is not None and o is not None:
            if o in self.by_ps.get((p, s), ()):
                yield s, o
        elif s is not None:
            for v in self.by_ps.get((p, s), ()):
                yield s, v
        elif o is not None:
            for v in self.by_po.get((p, o), ()):
                yield v, o
        else:
            yield from self.by_p.get(p, ())


@dataclass
class Domain:
    """What the compiler may bind: the task's instances, and the values a dynamic property takes."""

    static: StaticFacts
    dynamic: frozenset  # properties some effect writes
    instances: frozenset  # IRIs of the task's objects and the agent
    excluded: frozenset  # IRIs of scene instances outside the task (bindings to them are dropped)
    values: Mapping[Any, frozenset] = field(default_factory=dict)  # dynamic property → literal values it takes

    def allowed(self, term: Any) -> bool:
        return term not in self.excluded


Binding = dict


def _bind(term: Any, b: Mapping[Variable, Any]) -> Any:
    return b.get(term) if isinstance(term, Variable) else norm(term)


def _bgp(triples: Sequence[tuple[Any, Any, Any]], b: Binding, f: Formula, dom: Domain) -> Iterator[tuple[Binding, Formula]]:
    if f is False:
        return
    if not triples:
        yield b, f
        return
    # static patterns first, the most bound first; a dynamic pattern only when nothing static is left
    def rank(t: tuple[Any, Any, Any]) -> tuple[int, int]:
        p = _bind(t[1], b)
        if p is None:
            raise UnsupportedTemplate(f"a variable in property position ({t[1]}) is not supported")
        bound = sum(_bind(x, b) is not None for x in (t[0], t[2]))
        return (1 if p in dom.dynamic else 0, -bound)

    i = min(range(len(triples)), key=lambda k: rank(triples[k]))
    s, p, o = triples[i]
    rest = list(triples[:i]) + list(triples[i + 1:])
    ps, pp, po = _bind(s, b), _bind(p, b), _bind(o, b)
    if pp not in dom.dynamic:
        for ms, mo in dom.static.match(ps, pp, po):
            if not (dom.allowed(ms) and dom.allowed(mo)):
                continue
            nb = dict(b)
            if ps is None:
                nb[s] = ms
            if po is None:
                if isinstance(o, Variable) and o == s and nb.get(s) != mo:
                    continue
                nb[o] = mo
            yield from _bgp(rest, nb, f, dom)
        return
    subjects = [ps] if ps is not None else sorted(dom.instances, key=str)
    for sv in subjects:
        objects = [po] if po is not None else sorted(dom.values.get(pp) or dom.instances, key=str)
        for ov in objects:
            nb = dict(b)
            if ps is None:
                nb[s] = sv
            if po is None:
                nb[o] = ov
            yield from _bgp(rest, nb, conj([f, atom((sv, pp, ov))]), dom)


def _expr(e: Any, b: Binding, dom: Domain) -> Formula:
    """A FILTER expression as a formula (NOT EXISTS over dynamic atoms stays symbolic)."""
    if isinstance(e, Variable):
        raise UnsupportedTemplate(f"a bare variable {e} as a FILTER is not supported")
    if not isinstance(e, CompValue):
        raise UnsupportedTemplate(f"FILTER term {e!r} is not supported")
    name = e.name
    if name in ("Builtin_NOTEXISTS", "Builtin_EXISTS"):
        g = e.graph
        if isinstance(g, CompValue) and g.name == "GroupGraphPatternSub":
            g = translateGroupGraphPattern(g)
        inner = disj(f for _, f in pattern(g, b, dom))
        return neg(inner) if name == "Builtin_NOTEXISTS" else inner
    if name == "RelationalExpression":
        if e.op not in ("=", "!="):
            raise UnsupportedTemplate(f"comparison {e.op} is not supported (only = and !=)")
        left, right = _bind(e.expr, b), _bind(e.other, b)
        if left is None or right is None:
            raise UnsupportedTemplate(f"comparison {e.expr} {e.op} {e.other} on an unbound variable")
        same = norm(left) == norm(right)
        return same if e.op == "=" else not same
    if name == "ConditionalAndExpression":
        return conj([_expr(e.expr, b, dom)] + [_expr(x, b, dom) for x in e.other or []])
    if name == "ConditionalOrExpression":
        return disj([_expr(e.expr, b, dom)] + [_expr(x, b, dom) for x in e.other or []])
    if name == "UnaryNot":
        return neg(_expr(e.expr, b, dom))
    raise UnsupportedTemplate(f"FILTER {name} is not supported by the planning compiler")


def pattern(node: Any, b: Binding, dom: Domain) -> Iterator[tuple[Binding, Formula]]:
    """The solutions of an algebra node: (binding, formula over dynamic atoms under which it holds)."""
    name = node.name
    if name in ("AskQuery", "SelectQuery", "Project", "Distinct", "Reduced"):
        yield from pattern(node.p, b, dom)
    elif name == "BGP":
        yield from _bgp(node.triples, dict(b), TRUE, dom)
    elif name == "Join":
        for b1, f1 in pattern(node.p1, b, dom):
            for b2, f2 in pattern(node.p2, b1, dom):
                f = conj([f1, f2])
                if f is not False:
                    yield b2, f
    elif name == "Filter":
        for b1, f1 in pattern(node.p, b, dom):
            f = conj([f1, _expr(node.expr, b1, dom)])
            if f is not False:
                yield b1, f
    elif name == "ToMultiSet":
        yield from pattern(node.p, b, dom)
    else:
        raise UnsupportedTemplate(f"SPARQL {name} is not supported by the planning compiler")


def compile_ask(template: str, params: Mapping[str, Any], dom: Domain) -> Formula:
    """An ASK template with ``?agent ?object ?target`` bound → a formula over dynamic atoms."""
    q = _parsed_ask(template)
    b = {Variable(k): v for k, v in params.items() if v is not None}
    return disj(f for _, f in pattern(q.algebra, b, dom))


@dataclass(frozen=True)
class CondEffect:
    """When ``cond`` holds before the action: delete ``delete``, then add ``add``."""

    cond: Formula
    add: frozenset
    delete: frozenset


def compile_update(template: str, params: Mapping[str, Any], dom: Domain) -> list[CondEffect]:
    """An effect template (SPARQL Update) → conditional effects over dynamic atoms."""
    ops = _parsed_update(template)
    b0 = {Variable(k): v for k, v in params.items() if v is not None}
    out: list[CondEffect] = []
    for op in ops:
        if op.name in ("InsertData", "DeleteData"):
            ts = frozenset(_ground(t, b0, template) for t in op.triples or [])
            out.append(CondEffect(TRUE, ts if op.name == "InsertData" else frozenset(), ts if op.name == "DeleteData" else frozenset()))
            continue
        if op.name != "Modify":
            raise UnsupportedTemplate(f"SPARQL Update {op.name} is not supported in an effect template")
        if op.withClause or op.using:
            raise UnsupportedTemplate("WITH / USING are not supported in an effect template")
        dels = list(op.delete.triples or []) if op.delete else []
        adds = list(op.insert.triples or []) if op.insert else []
        for b, f in pattern(op.where, b0, dom):
            ce = CondEffect(f, frozenset(_ground(t, b, template) for t in adds), frozenset(_ground(t, b, template) for t in dels))
            if ce.add or ce.delete:
                out.append(ce)
    return out


def _ground(t: tuple[Any, Any, Any], b: Mapping[Variable, Any], template: str) -> Atom:
    g = tuple(_bind(x, b) for x in t)
    if any(x is None for x in g):
        raise UnsupportedTemplate(f"effect triple {t} has a variable its WHERE clause does not bind: {template.strip()[:120]}")
    return g  # type: ignore[return-value]


_PNAME = re.compile(r"\b(" + "|".join(PREFIXES) + r"):([A-Za-z_][\w-]*)")
_IRI = re.compile(r"<([^<>\s]+)>")


def template_properties(template: str, update: bool = False) -> set[Any]:
    """Every IRI a template names (a superset of its properties: what the static index must hold)."""
    out: set[Any] = {RDF.type}
    out.update(URIRef(PREFIXES[m.group(1)] + m.group(2)) for m in _PNAME.finditer(template))
    out.update(URIRef(m.group(1)) for m in _IRI.finditer(template))
    return out


def written_properties(template: str) -> set[Any]:
    """The properties an effect template inserts or deletes (the dynamic ones)."""
    out: set[Any] = set()
    if not template.strip():
        return out
    for op in _parsed_update(template):
        for clause in (getattr(op, "delete", None), getattr(op, "insert", None)):
            for t in (clause.triples or []) if clause else []:
                out.add(t[1])
        for t in getattr(op, "triples", None) or []:
            out.add(t[1])
    return out


_ASK_CACHE: dict[str, Any] = {}
_UPDATE_CACHE: dict[str, Any] = {}


def _parsed_ask(template: str) -> Any:
    q = _ASK_CACHE.get(template)
    if q is None:
        q = _ASK_CACHE[template] = prepareQuery(template, initNs=PREFIXES)
    return q


def _parsed_update(template: str) -> list[Any]:
    u = _UPDATE_CACHE.get(template)
    if u is None:
        u = _UPDATE_CACHE[template] = list(translateUpdate(parseUpdate(_PROLOGUE + template)).algebra)
    return u
