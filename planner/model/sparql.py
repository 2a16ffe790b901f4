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

from planner.model.formula import TRUE, Atom, Formula, atom, conj, disj, neg
from sdt_kg.abox import TERMS as _ABOX_TERMS

SDT_NS = "https://w3id.org/sdt-planner/ontology#"
PREFIXES = {"sdt": SDT_NS, "rdf": str(RDF), "rdfs": str(RDFS), "owl": str(OWL), "xsd": str(XSD), "skos": str(SKOS)}
_PROLOGUE = "".join(f"PREFIX {k}: <{v}>\n" for k, v in PREFIXES.items())


class UnsupportedTemplate(ValueError):
    """A template uses SPARQL the planning compiler cannot turn into a formula."""


_NORMED: dict[int, tuple[Any, Any]] = {}  # id(literal) → (literal, its canonical form); the entry keeps the literal alive


def norm(term: Any) -> Any:
    """One canonical form per RDF term (``"true"^^xsd:boolean`` and ``true`` are the same literal)."""
    if type(term) is URIRef:  # the common case, without isinstance's walk through rdflib's ABCs
        return term
    hit = _NORMED.get(id(term))
    if hit is not None and hit[0] is term:  # the ABox reuses its literal objects: no Python-level Literal hash
        return hit[1]
    if isinstance(term, Literal):
        out = _norm_literal(term)
        if len(_NORMED) > 100_000:
            _NORMED.clear()
        _NORMED[id(term)] = (term, out)
        return out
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
    base: "StaticFacts | None" = None  # a shared lower layer (the TBox), read but never written
    # pattern → its matches: the grounding asks the same static patterns for every action instance
    matches: dict = field(default_factory=dict, compare=False, repr=False)

    def add(self, s: Any, p: Any, o: Any) -> None:
        if self.matches:
            self.matches.clear()
        # the templates' own IRI objects (see _const): a lookup by a template's constant is then an identity hit
        p = _IRIS.setdefault(p, p)
        o = norm(o)
        if type(o) is URIRef:
            o = _IRIS.setdefault(o, o)
        self.by_ps.setdefault((p, s), set()).add(o)
        self.by_po.setdefault((p, o), set()).add(s)
        self.by_p.setdefault(p, set()).add((s, o))

    def extend(self, triples: Iterable[tuple[Any, Any, Any]]) -> None:
        for s, p, o in triples:
            self.add(s, p, o)

    def layer(self) -> "StaticFacts":
        """A new, empty layer over this one (a task's ABox facts over the shared TBox index)."""
        return StaticFacts(base=self)

    def objects(self, p: Any, s: Any) -> set[Any]:
        own = self.by_ps.get((p, s), set())
        return own | self.base.objects(p, s) if self.base is not None else own

    def subjects(self, p: Any, o: Any) -> set[Any]:
        own = self.by_po.get((p, o), set())
        return own | self.base.subjects(p, o) if self.base is not None else own

    def match(self, s: Any, p: Any, o: Any) -> tuple[tuple[Any, Any], ...]:
        """(s, o) pairs matching a pattern whose unbound positions are None (the property is bound)."""
        key = (s, p, o)
        hit = self.matches.get(key)
        if hit is None:
            if len(self.matches) > 20_000:  # bounded: the shared TBox layer sees every episode's instances
                self.matches.clear()
            # sorted: set order follows the string hash seed, and plans must not (ties are broken in this order)
            hit = self.matches[key] = tuple(sorted(self._layered(s, p, o), key=lambda m: (str(m[0]), str(m[1]))))
        return hit

    def _layered(self, s: Any, p: Any, o: Any) -> Iterator[tuple[Any, Any]]:
        if self.base is not None:
            seen = set(self._match(s, p, o))
            yield from seen
            for m in self.base.match(s, p, o):
                if m not in seen:
                    yield m
            return
        yield from self._match(s, p, o)

    def _match(self, s: Any, p: Any, o: Any) -> Iterator[tuple[Any, Any]]:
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
    # results already computed over this domain (a template's value depends on the parameters it names only)
    memo: dict = field(default_factory=dict, compare=False, repr=False)

    def allowed(self, term: Any) -> bool:
        return term not in self.excluded

    def sorted_terms(self, prop: Any) -> list[Any]:
        """What a dynamic pattern's unbound position ranges over, in a fixed order (sorted once per domain)."""
        key = ("terms", prop)
        out = self.memo.get(key)
        if out is None:
            out = self.memo[key] = sorted(self.values.get(prop) or self.instances, key=str)
        return out


Binding = dict


def _bind(term: Any, b: Mapping[Variable, Any]) -> Any:
    # constants are normalised once, when a template is lowered (:func:`_const`); every variable of a
    # lowered template is a plain Variable (:func:`_var`), so an exact type test is enough (and cheap)
    return b.get(term) if type(term) is Variable else term


_VARS: dict[str, Variable] = {}  # one object per variable name: bindings are dicts keyed by variables


def _var(name: str) -> Variable:
    v = _VARS.get(name)
    if v is None:
        v = _VARS[name] = Variable(name)
    return v


_IRIS: dict[URIRef, URIRef] = {}  # one object per IRI the templates name (equal atoms of two templates are then identical)
for _t in _ABOX_TERMS:  # the ABox's own property and class objects: a scene's atoms then hold the templates' objects
    _IRIS.setdefault(_t, _t)


def _const(term: Any) -> Any:
    # rdflib's Identifier.__eq__ runs in Python: with one object per variable name and per IRI, binding
    # lookups and the comparison of atoms built from two templates are identity hits
    if isinstance(term, Variable):
        return _var(str(term))
    if isinstance(term, URIRef):
        return _IRIS.setdefault(term, term)
    return norm(term)


def _rank(t: tuple[Any, Any, Any], b: Binding, dom: Domain) -> tuple[int, int]:
    """Static patterns first, the most bound first; a dynamic pattern only when nothing static is left."""
    p = _bind(t[1], b)
    if p is None:
        raise UnsupportedTemplate(f"a variable in property position ({t[1]}) is not supported")
    bound = (_bind(t[0], b) is not None) + (_bind(t[2], b) is not None)
    return (1 if p in dom.dynamic else 0, -bound)


def _bgp(triples: Sequence[tuple[Any, Any, Any]], b: Binding, f: Formula, dom: Domain) -> Iterator[tuple[Binding, Formula]]:
    # bindings are never changed once yielded (each solution gets its own dict), so callers may share them
    if f is False:
        return
    if not triples:
        yield b, f
        return
    if len(triples) == 1:
        i = 0
        _rank(triples[0], b, dom)  # the same checks as a choice among several
    else:
        i = min(range(len(triples)), key=lambda k: _rank(triples[k], b, dom))
    s, p, o = triples[i]
    rest = triples[:i] + triples[i + 1:]
    ps = b.get(s) if type(s) is Variable else s
    pp = b.get(p) if type(p) is Variable else p
    po = b.get(o) if type(o) is Variable else o
    if pp not in dom.dynamic:
        excluded = dom.excluded
        for ms, mo in dom.static.match(ps, pp, po):
            if ms in excluded or mo in excluded:
                continue
            nb = dict(b)
            if ps is None:
                nb[s] = ms
            if po is None:
                if type(o) is Variable and o == s and nb.get(s) != mo:
                    continue
                nb[o] = mo
            if rest:
                yield from _bgp(rest, nb, f, dom)
            else:  # the last pattern: the solution itself (one generator fewer per solution)
                yield nb, f
        return
    subjects = [ps] if ps is not None else dom.sorted_terms(None)
    for sv in subjects:
        objects = [po] if po is not None else dom.sorted_terms(pp)
        for ov in objects:
            nb = dict(b)
            if ps is None:
                nb[s] = sv
            if po is None:
                nb[o] = ov
            g = atom((sv, pp, ov)) if f is True else conj([f, atom((sv, pp, ov))])  # conj([TRUE, a]) is a
            if rest:
                yield from _bgp(rest, nb, g, dom)
            elif g is not False:
                yield nb, g


def lower(node: Any) -> tuple:
    """The algebra (rdflib CompValues) as plain tuples, once per template: attribute access on
    CompValue is slow, and the evaluator walks each template many times."""
    if isinstance(node, Variable):
        raise UnsupportedTemplate(f"a bare variable {node} as a FILTER is not supported")
    if not isinstance(node, CompValue):
        raise UnsupportedTemplate(f"SPARQL term {node!r} is not supported here")
    name = node.name
    if name in ("AskQuery", "SelectQuery", "Project", "Distinct", "Reduced", "ToMultiSet"):
        return lower(node.p)
    if name == "BGP":
        return ("bgp", tuple(tuple(_const(x) for x in t) for t in node.triples))
    if name == "Join":
        return ("join", lower(node.p1), lower(node.p2))
    if name == "Filter":
        return ("filter", lower(node.expr), lower(node.p))
    if name in ("Builtin_NOTEXISTS", "Builtin_EXISTS"):
        g = node.graph
        if isinstance(g, CompValue) and g.name == "GroupGraphPatternSub":
            g = translateGroupGraphPattern(g)
        return ("notexists" if name == "Builtin_NOTEXISTS" else "exists", lower(g))
    if name == "RelationalExpression":
        if node.op not in ("=", "!="):
            raise UnsupportedTemplate(f"comparison {node.op} is not supported (only = and !=)")
        return ("cmp", node.op, _const(node.expr), _const(node.other))
    if name == "ConditionalAndExpression":
        return ("and", tuple(lower(x) for x in [node.expr, *(node.other or [])]))
    if name == "ConditionalOrExpression":
        return ("or", tuple(lower(x) for x in [node.expr, *(node.other or [])]))
    if name == "UnaryNot":
        return ("not", lower(node.expr))
    raise UnsupportedTemplate(f"SPARQL {name} is not supported by the planning compiler")


def _expr(e: tuple, b: Binding, dom: Domain) -> Formula:
    """A FILTER expression as a formula (NOT EXISTS over dynamic atoms stays symbolic)."""
    k = e[0]
    if k in ("notexists", "exists"):
        inner = disj(f for _, f in pattern(e[1], b, dom))
        return neg(inner) if k == "notexists" else inner
    if k == "cmp":
        left, right = _bind(e[2], b), _bind(e[3], b)
        if left is None or right is None:
            raise UnsupportedTemplate(f"comparison {e[2]} {e[1]} {e[3]} on an unbound variable")
        if left is right:  # rdflib's == runs in Python, even on one object
            same = True
        elif type(left) is URIRef and type(right) is URIRef:  # two IRIs are equal when their strings are
            same = str.__eq__(left, right)
        else:
            same = norm(left) == norm(right)
        return same if e[1] == "=" else not same
    if k == "and":
        return conj([_expr(x, b, dom) for x in e[1]])
    if k == "or":
        return disj([_expr(x, b, dom) for x in e[1]])
    if k == "not":
        return neg(_expr(e[1], b, dom))
    raise UnsupportedTemplate(f"FILTER {k} is not supported by the planning compiler")


def pattern(node: tuple, b: Binding, dom: Domain) -> Iterator[tuple[Binding, Formula]]:
    """The solutions of a lowered algebra node: (binding, formula over dynamic atoms under which it holds)."""
    k = node[0]
    if k == "bgp":
        yield from _bgp(node[1], b, TRUE, dom)  # _bgp copies before it binds
    elif k == "join":
        for b1, f1 in pattern(node[1], b, dom):
            for b2, f2 in pattern(node[2], b1, dom):
                f = conj([f1, f2])
                if f is not False:
                    yield b2, f
    elif k == "filter":
        for b1, f1 in pattern(node[2], b, dom):
            f = conj([f1, _expr(node[1], b1, dom)])
            if f is not False:
                yield b1, f
    else:
        raise UnsupportedTemplate(f"SPARQL {k} is not supported by the planning compiler")


def compile_ask(template: str, params: Mapping[str, Any], dom: Domain) -> Formula:
    """An ASK template with ``?agent ?object ?target`` bound → a formula over dynamic atoms."""
    q, names = _parsed_ask_vars(template)
    key = ("ask", template, tuple((k, v) for k, v in params.items() if v is not None and k in names))
    hit = dom.memo.get(key)
    if hit is not None:
        return hit
    b = {_var(k): v for k, v in params.items() if v is not None}
    out = dom.memo[key] = disj(f for _, f in pattern(q, b, dom))
    return out


@dataclass(frozen=True)
class CondEffect:
    """When ``cond`` holds before the action: delete ``delete``, then add ``add``."""

    cond: Formula
    add: frozenset
    delete: frozenset


def compile_update(template: str, params: Mapping[str, Any], dom: Domain) -> list[CondEffect]:
    """An effect template (SPARQL Update) → conditional effects over dynamic atoms."""
    ops = _parsed_update(template)
    names = _UPDATE_NAMES.get(template)
    if names is None:
        names = _UPDATE_NAMES[template] = frozenset().union(*(op.variables for op in ops))
    whole = ("update*", template, tuple((k, v) for k, v in params.items() if v is not None and k in names))
    done = dom.memo.get(whole)
    if done is not None:  # the merged effects of the parameters the template names (callers extend their copy)
        return list(done)
    b0 = {_var(k): v for k, v in params.items() if v is not None}
    out: list[CondEffect] = []
    for i, op in enumerate(ops):
        # an operation's effects depend on the parameters it names only: PutObject's first operation
        # is the same for every target of one object
        key = ("update", template, i, tuple((k, v) for k, v in params.items() if v is not None and k in op.variables))
        hit = dom.memo.get(key)
        if hit is None:
            hit = dom.memo[key] = _compile_op(op, b0, dom, template)
        out.extend(hit)
    merged = dom.memo[whole] = merge_effects(out)
    return list(merged)


def _compile_op(op: "_Op", b0: Binding, dom: Domain, template: str) -> list[CondEffect]:
    if op.name in ("InsertData", "DeleteData"):
        ts = frozenset(_ground(t, b0, template) for t in op.triples or [])
        return [CondEffect(TRUE, ts if op.name == "InsertData" else frozenset(), ts if op.name == "DeleteData" else frozenset())]
    out = []
    if not op.adds:
        # "delete X when X holds" is "delete X" (merge_effects, which every caller applies): one effect, not one per instance
        always: set = set()
        for b, f in pattern(op.where, b0, dom):
            dels = frozenset(_ground(t, b, template) for t in op.dels)
            if not dels:
                continue
            if f is True or _atoms_only(f) <= dels:
                always |= dels
            else:
                out.append(CondEffect(f, frozenset(), dels))
        return [CondEffect(TRUE, frozenset(), frozenset(always)), *out] if always else out
    for b, f in pattern(op.where, b0, dom):
        ce = CondEffect(f, frozenset(_ground(t, b, template) for t in op.adds), frozenset(_ground(t, b, template) for t in op.dels))
        if ce.add or ce.delete:
            out.append(ce)
    return out


def merge_effects(effects: Sequence[CondEffect]) -> list[CondEffect]:
    """Fewer, equivalent effects: "delete X when X holds" is "delete X" (deleting what is absent changes
    nothing), and all unconditional effects become one."""
    always_add: set = set()
    always_del: set = set()
    rest: list[CondEffect] = []
    for ce in effects:
        cond = ce.cond
        if cond is not True and not ce.add and _atoms_only(cond) <= ce.delete:
            cond = True
        if cond is True:
            always_add |= ce.add
            always_del |= ce.delete
        else:
            rest.append(ce)
    head = [CondEffect(True, frozenset(always_add), frozenset(always_del))] if always_add or always_del else []
    return head + rest


def _atoms_only(f: Formula) -> frozenset:
    """The atoms of a conjunction of positive atoms (a marker set that matches nothing otherwise)."""
    if f is True:
        return frozenset()
    if f is not False and f[0] == "atom":
        return frozenset({f[1]})
    if f is not False and f[0] == "and" and all(x is not True and x is not False and x[0] == "atom" for x in f[1]):
        return frozenset(x[1] for x in f[1])
    return frozenset({("__not_a_conjunction__",)})


def _ground(t: tuple[Any, Any, Any], b: Mapping[Variable, Any], template: str) -> Atom:
    s, p, o = t
    g = (b.get(s) if type(s) is Variable else s, b.get(p) if type(p) is Variable else p, b.get(o) if type(o) is Variable else o)
    if g[0] is None or g[1] is None or g[2] is None:
        raise UnsupportedTemplate(f"effect triple {t} has a variable its WHERE clause does not bind: {template.strip()[:120]}")
    return g  # type: ignore[return-value]


_PNAME = re.compile(r"\b(" + "|".join(PREFIXES) + r"):([A-Za-z_][\w-]*)")
_IRI = re.compile(r"<([^<>\s]+)>")


@functools.lru_cache(maxsize=1024)
def template_properties(template: str, update: bool = False) -> frozenset[Any]:
    """Every IRI a template names (a superset of its properties: what the static index must hold); read once per text."""
    out: set[Any] = {RDF.type}
    out.update(URIRef(PREFIXES[m.group(1)] + m.group(2)) for m in _PNAME.finditer(template))
    out.update(URIRef(m.group(1)) for m in _IRI.finditer(template))
    return frozenset(out)


def written_properties(template: str) -> set[Any]:
    """The properties an effect template inserts or deletes (the dynamic ones)."""
    out: set[Any] = set()
    if not template.strip():
        return out
    for op in _parsed_update(template):
        for t in op.adds + op.dels + op.triples:
            out.add(t[1])
    return out


_ASK_CACHE: dict[str, Any] = {}
_UPDATE_CACHE: dict[str, Any] = {}
_UPDATE_NAMES: dict[str, frozenset] = {}  # effect template → the variable names its operations mention


@dataclass(frozen=True)
class _Op:
    name: str
    where: tuple | None
    adds: tuple
    dels: tuple
    triples: tuple  # INSERT DATA / DELETE DATA
    variables: frozenset = frozenset()  # the names it mentions (its effects depend on those parameters only)


def _variables(node: Any) -> frozenset[str]:
    """The names of the SPARQL variables a lowered template (nested tuples, lists, dicts of terms) mentions."""
    out: set[str] = set()
    stack = [node]
    while stack:
        x = stack.pop()
        if isinstance(x, Variable):
            out.add(str(x))
        elif isinstance(x, (tuple, list)):
            stack.extend(x)
        elif isinstance(x, dict):  # an rdflib CompValue left inside an expression
            stack.extend(x.values())
    return frozenset(out)


def template_variables(template: str) -> frozenset[str]:
    """The names of the variables an ASK template mentions (its value depends on those parameters only)."""
    return _parsed_ask_vars(template)[1]


def _parsed_ask(template: str) -> tuple:
    return _parsed_ask_vars(template)[0]


def _parsed_ask_vars(template: str) -> tuple[tuple, frozenset]:
    q = _ASK_CACHE.get(template)
    if q is None:
        node = lower(prepareQuery(template, initNs=PREFIXES).algebra)
        q = _ASK_CACHE[template] = (node, _variables(node))
    return q


def _parsed_update(template: str) -> list[_Op]:
    u = _UPDATE_CACHE.get(template)
    if u is None:
        ops = []
        for op in translateUpdate(parseUpdate(_PROLOGUE + template)).algebra:
            if op.name in ("InsertData", "DeleteData"):
                triples = tuple(tuple(_const(x) for x in t) for t in op.triples or [])
                ops.append(_Op(op.name, None, (), (), triples, _variables(triples)))
                continue
            if op.name != "Modify":
                raise UnsupportedTemplate(f"SPARQL Update {op.name} is not supported in an effect template")
            if op.withClause or op.using:
                raise UnsupportedTemplate("WITH / USING are not supported in an effect template")
            where = lower(op.where)
            adds = tuple(tuple(_const(x) for x in t) for t in (op.insert.triples or []) if op.insert) if op.insert else ()
            dels = tuple(tuple(_const(x) for x in t) for t in (op.delete.triples or []) if op.delete) if op.delete else ()
            ops.append(_Op("Modify", where, adds, dels, (), _variables((where, adds, dels))))
        u = _UPDATE_CACHE[template] = ops
    return u
