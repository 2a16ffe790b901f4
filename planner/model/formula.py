"""Ground formulas over dynamic ABox atoms, and their evaluation on a state.

An :data:`Atom` is one dynamic triple ``(subject, property, value)`` of the scene ABox (rdflib
terms). A state is the frozenset of the dynamic atoms that hold; an atom that is absent is
false, exactly as the ABox reads (closed world over the scene).

Formulas are plain tuples so that they hash and compare cheaply: ``TRUE``, ``FALSE``,
``("atom", a)``, ``("not", f)``, ``("and", (f, …))``, ``("or", (f, …))``. The constructors
simplify as they build.

>>> a, b = ("x", "p", 1), ("y", "p", 2)
>>> f = conj([atom(a), neg(atom(b))])
>>> holds(f, frozenset({a})), holds(f, frozenset({a, b}))
(True, False)
>>> disj([FALSE, atom(a)]) == atom(a), conj([TRUE, FALSE])
(True, False)
"""
from __future__ import annotations

from typing import Any, Callable, Iterable, Iterator, Mapping

Atom = tuple[Any, Any, Any]
Formula = Any  # bool | ("atom", Atom) | ("not", F) | ("and", tuple[F]) | ("or", tuple[F])
TRUE: Formula = True
FALSE: Formula = False


def atom(a: Atom) -> Formula:
    return ("atom", a)


def neg(f: Formula) -> Formula:
    if f is True:
        return False
    if f is False:
        return True
    if f[0] == "not":
        return f[1]
    return ("not", f)


def conj(fs: Iterable[Formula]) -> Formula:
    out: list[Formula] = []
    for f in fs:
        if f is True:
            continue
        if f is False:
            return False
        if f[0] == "and":
            out.extend(x for x in f[1] if x not in out)
        elif f not in out:
            out.append(f)
    if not out:
        return True
    return out[0] if len(out) == 1 else ("and", tuple(out))


def disj(fs: Iterable[Formula]) -> Formula:
    out: list[Formula] = []
    for f in fs:
        if f is False:
            continue
        if f is True:
            return True
        if f[0] == "or":
            out.extend(x for x in f[1] if x not in out)
        elif f not in out:
            out.append(f)
    if not out:
        return False
    return out[0] if len(out) == 1 else ("or", tuple(out))


def holds(f: Formula, state: frozenset | set) -> bool:
    """Evaluate ``f`` on a state (the set of atoms that hold)."""
    if f is True or f is False:
        return f
    k = f[0]
    if k == "atom":
        return f[1] in state
    if k == "not":
        return not holds(f[1], state)
    if k == "and":
        return all(holds(x, state) for x in f[1])
    return any(holds(x, state) for x in f[1])


Test = Callable[[Any], bool]


def compiled(f: Formula) -> Test:
    """``holds(f, ·)`` as a closure: the search tests the same preconditions and effect conditions on
    thousands of states, and a conjunction of literals becomes two set operations.

    >>> a, b = ("x", "p", 1), ("y", "p", 2)
    >>> t = compiled(conj([atom(a), neg(atom(b))]))
    >>> t(frozenset({a})), t(frozenset({a, b}))
    (True, False)
    """
    return _build(f)


class Tests:
    """The closures of one task's formulas, built once per formula object (the task holds its formulas,
    so an id stays its formula's while the task lives; the cache goes with the task)."""

    def __init__(self) -> None:
        self._by_id: dict[int, tuple[Formula, Test]] = {}

    def __call__(self, f: Formula) -> Test:
        hit = self._by_id.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        test = _build(f)
        self._by_id[id(f)] = (f, test)
        return test


def _true(state: Any) -> bool:
    return True


def _false(state: Any) -> bool:
    return False


def _build(f: Formula) -> Test:
    if f is True:
        return _true
    if f is False:
        return _false
    k = f[0]
    if k == "atom":
        a = f[1]
        return lambda s: a in s
    if k == "not":
        inner = f[1]
        if inner is not True and inner is not False and inner[0] == "atom":
            b = inner[1]
            return lambda s: b not in s
        g = _build(inner)
        return lambda s: not g(s)
    parts = f[1]
    lits = [x for x in parts if x is not True and x is not False and x[0] == "atom"]
    nots = [x for x in parts if x is not True and x is not False and x[0] == "not"
            and x[1] is not True and x[1] is not False and x[1][0] == "atom"]
    taken = {id(x) for x in lits} | {id(x) for x in nots}
    rest = tuple(_build(x) for x in parts if id(x) not in taken)
    pos = frozenset(x[1] for x in lits)
    negs = frozenset(x[1][1] for x in nots)
    if k == "and":  # all literals hold, and every other part
        if not rest:
            return lambda s: pos <= s and negs.isdisjoint(s)
        return lambda s: pos <= s and negs.isdisjoint(s) and all(g(s) for g in rest)
    # or: some positive atom holds, some negated one is absent, or another part holds
    if not negs and not rest:
        return lambda s: not pos.isdisjoint(s)
    others = [x for x in parts if id(x) not in taken]
    if len(others) >= _INDEXED_OR:
        return _indexed_or(pos, negs, others)
    return lambda s: (not pos.isdisjoint(s)) or any(x not in s for x in negs) or any(g(s) for g in rest)


_INDEXED_OR = 16  # a disjunction of this many conjunctions (a goal over object assignments) is indexed


def _literals(f: Formula) -> tuple[frozenset, frozenset] | None:
    """(positive atoms, negated atoms) of a conjunction of literals; None for anything else."""
    if f is True or f is False or f[0] != "and":
        return None
    pos, negs = [], []
    for x in f[1]:
        if x is not True and x is not False and x[0] == "atom":
            pos.append(x[1])
        elif x is not True and x is not False and x[0] == "not" and x[1] is not True and x[1] is not False and x[1][0] == "atom":
            negs.append(x[1][1])
        else:
            return None
    return frozenset(pos), frozenset(negs)


def _indexed_or(pos: frozenset, negs: frozenset, parts: list) -> Test:
    """A disjunction whose many conjunctions of literals are filed under one of their atoms: only those
    whose atom holds are tested (the goal is tested on every state the search generates)."""
    count: dict[Any, int] = {}
    conjs, rest = [], []
    for x in parts:
        lit = _literals(x)
        if lit is None or not lit[0]:
            rest.append(_build(x))
        else:
            conjs.append(lit)
            for a in lit[0]:
                count[a] = count.get(a, 0) + 1
    index: dict[Any, list[tuple[frozenset, frozenset]]] = {}
    for p, n in conjs:
        key = min(p, key=lambda a: (count[a], str(a)))  # the rarest: the fewest conjunctions to test
        index.setdefault(key, []).append((p, n))
    keys = frozenset(index)
    rest_t = tuple(rest)

    def test(s: Any) -> bool:
        if not pos.isdisjoint(s) or any(x not in s for x in negs):
            return True
        for k in keys.intersection(s):
            for p, n in index[k]:
                if p <= s and n.isdisjoint(s):
                    return True
        return any(g(s) for g in rest_t)

    return test


def required_atoms(f: Formula) -> frozenset:
    """Atoms that hold in every state where ``f`` holds (a cheap subset test before the full one).

    >>> a, b, c = ("x", "p", 1), ("y", "p", 2), ("z", "p", 3)
    >>> sorted(required_atoms(conj([atom(a), disj([conj([atom(b), atom(c)]), atom(b)]), neg(atom(c))])))
    [('x', 'p', 1), ('y', 'p', 2)]
    """
    if f is True or f is False:
        return frozenset()
    k = f[0]
    if k == "atom":
        return frozenset({f[1]})
    if k == "not":
        return frozenset()
    parts = [required_atoms(x) for x in f[1]]
    if k == "and":
        return frozenset().union(*parts)
    return frozenset.intersection(*parts) if parts else frozenset()


def atoms_of(f: Formula) -> Iterator[tuple[Atom, bool]]:
    """Every atom of ``f`` with its polarity (True where it occurs un-negated)."""
    stack = [(f, True)]
    while stack:
        g, pol = stack.pop()
        if g is True or g is False:
            continue
        if g[0] == "atom":
            yield g[1], pol
        elif g[0] == "not":
            stack.append((g[1], not pol))
        else:
            stack.extend((x, pol) for x in g[1])


def substitute(f: Formula, values: Mapping[Atom, Formula]) -> Formula:
    """``f`` with the atoms of ``values`` replaced by constants or formulas (and simplified)."""
    if f is True or f is False:
        return f
    k = f[0]
    if k == "atom":
        return values.get(f[1], f)
    if k == "not":
        return neg(substitute(f[1], values))
    parts = [substitute(x, values) for x in f[1]]
    return conj(parts) if k == "and" else disj(parts)


def to_text(f: Formula, name: Any = str) -> str:
    """A readable rendering, e.g. ``holds(agent, Apple_1) ∧ ¬isOpen(Fridge_1, false)``."""
    if f is True:
        return "⊤"
    if f is False:
        return "⊥"
    k = f[0]
    if k == "atom":
        s, p, o = f[1]
        return f"{name(p)}({name(s)}, {name(o)})"
    if k == "not":
        return "¬" + to_text(f[1], name)
    sep = " ∧ " if k == "and" else " ∨ "
    return "(" + sep.join(to_text(x, name) for x in f[1]) + ")"


_MAX_DNF = 64


def positive_dnf(f: Formula, complement: Mapping[Any, Any] | None = None) -> list[frozenset]:
    """The delete-free relaxation of ``f`` as a DNF over positive atoms.

    A negated boolean atom reads as its complement where the ABox keeps both (``isOpen false`` for
    "not open"), so the relaxation still sees that a Microwave must be closed before it is switched
    on; other negations are dropped.
    """
    comp = complement or {}

    def negated(g: Formula) -> Any:
        return comp.get(g[1]) if g is not True and g is not False and g[0] == "atom" else None

    return relaxed_dnf(f, negated)


def relaxed_dnf(f: Formula, negated: Callable[[Formula], Any]) -> list[frozenset]:
    """The delete relaxation of ``f`` as a DNF over atoms, where each negated part is one atom: ``negated(g)``
    names "``g`` does not hold" (None drops the condition, as :func:`positive_dnf` does).

    The caller gives the negation its meaning (see ``planner.model.search``: a boolean complement, an atom
    that deleting adds, or a derived atom with rules of its own): "not inside a closed receptacle" over twenty
    drawers stays one condition instead of a product of twenty choices.

    >>> f = conj([atom("held"), neg(disj([atom("closed"), atom("broken")]))])
    >>> [sorted(d) for d in relaxed_dnf(f, lambda g: "not-" + g[0])]  # one atom for the negated disjunction
    [['held', 'not-or']]
    """
    if f is True:
        return [frozenset()]
    if f is False:
        return []
    k = f[0]
    if k == "atom":
        return [frozenset({f[1]})]
    if k == "not":
        x = negated(f[1])
        return [frozenset()] if x is None else [frozenset({x})]
    if k == "or":
        out: list[frozenset] = []
        for x in f[1]:
            for d in relaxed_dnf(x, negated):
                if d not in out:
                    out.append(d)
        return out[:_MAX_DNF]
    acc = [frozenset()]
    for x in f[1]:
        ds = relaxed_dnf(x, negated)
        acc = list(dict.fromkeys(a | d for a in acc for d in ds))[:_MAX_DNF]
        if not acc:
            return []
    return acc
