"""The check every goal reader's output goes through: the classes exist in the SDT and each state is
one the class can take.

A state is *affordable* by a class when some rule producing it applies to the class (or to the
pieces it slices into), or when an action's effect sets the state's ABox property to the state's
value on objects that the action's ``?object a sdt:<X>`` precondition admits and the class is an X.

>>> from planner.knowledge import Knowledge
>>> from planner.solver import default_sdt
>>> k = Knowledge.of(default_sdt())
>>> validate_goal(Goal("Book", ["Hot"], "Desk"), k)
Traceback (most recent call last):
...
planner.goal.validate.GoalRefused: Book cannot be Hot: no rule or action effect of the SDT produces Hot for a Book (a Book can be Closed, Open)
"""
from __future__ import annotations

import difflib
import enum
import re
from typing import Any

from planner.goal.language import Goal, GoalError, InReceptacle, State

_DISPOSITION_TEST = re.compile(r"^\s*ASK\s*\{\s*\?object\s+a\s+sdt:(\w+)\s*\.?\s*\}\s*$")  # a plain type test, never a negated one


class RefusalKind(enum.Enum):
    UNKNOWN_CLASS = "unknown class"
    UNKNOWN_STATE = "unknown state"
    UNAFFORDABLE_STATE = "state not affordable"
    NOT_A_RECEPTACLE = "not a receptacle"


class GoalRefused(GoalError):
    """A goal naming something the SDT does not know or cannot do; ``kind`` says which check failed."""

    def __init__(self, kind: RefusalKind, message: str, subject: str = "") -> None:
        super().__init__(message)
        self.kind = kind
        self.subject = subject


def _effect_tests(knowledge: Any) -> list[tuple[str, Any, list[str]]]:
    """(property, value, classes the action's preconditions require of ?object) for each object effect."""
    cached = getattr(knowledge, "_effect_tests", None)
    if cached is not None:
        return cached
    from planner.knowledge import local, pyvalue, rows
    from sdt_kg.conditions import template_effects

    q = """SELECT ?a ?eff ?tmpl WHERE { ?a sdt:effectTemplate ?eff .
           OPTIONAL { ?a sdt:hasPrecondition ?pre . ?pre sdt:askTemplate ?tmpl } }"""
    acc: dict[tuple[str, str, Any], list[str]] = {}
    for r in rows(knowledge.sdt, q):
        for e in template_effects(str(pyvalue(r["eff"]))):
            if e.on != "object":
                continue
            key = (local(r["a"]), local(e.property), e.value)
            reqs = acc.setdefault(key, [])
            tmpl = str(pyvalue(r.get("tmpl")) or "")
            reqs += [m for m in _DISPOSITION_TEST.findall(tmpl) if m not in reqs]
    out = [(p, v, reqs) for (_, p, v), reqs in sorted(acc.items(), key=lambda kv: str(kv[0]))]
    knowledge._effect_tests = out  # type: ignore[attr-defined]
    return out


def affordable_states(cls: str, knowledge: Any) -> list[str]:
    """The SDT states an object of ``cls`` can be brought into, by a rule or an action's effect."""
    piece = knowledge.slices_into(cls)
    out = []
    for name, sem in sorted(knowledge.state_semantics().items()):
        if any(knowledge.rule_applies(r, cls) or (piece and knowledge.rule_applies(r, piece)) for r in knowledge.rules_producing(name)):
            out.append(name)
            continue
        for prop, value, reqs in _effect_tests(knowledge):
            if prop == sem.prop and value == sem.value and reqs and all(knowledge.is_a(cls, x) for x in reqs):
                out.append(name)
                break
    return out


def validate_goal(goal: Goal, knowledge: Any) -> Goal:
    """``goal`` unchanged if the SDT can state and reach it, else :class:`GoalRefused` with the reason."""
    classes = knowledge.classes()
    states = knowledge.state_semantics()
    for v in goal.variables:
        if v.type not in classes:
            close = difflib.get_close_matches(v.type, list(classes), n=3)
            raise GoalRefused(RefusalKind.UNKNOWN_CLASS, f"{v.type!r} is not an SDT class"
                              + (f"; did you mean {', '.join(close)}?" if close else ""), v.type)
    for c in goal.conditions:
        if isinstance(c, State):
            t = goal.var(c.var).type
            if c.state not in states:
                close = difflib.get_close_matches(c.state, list(states), n=3)
                raise GoalRefused(RefusalKind.UNKNOWN_STATE, f"{c.state!r} is not an SDT state; states: "
                                  + ", ".join(sorted(states)) + (f" (did you mean {', '.join(close)}?)" if close else ""), c.state)
            ok = affordable_states(t, knowledge)
            if c.state not in ok:
                raise GoalRefused(RefusalKind.UNAFFORDABLE_STATE,
                                  f"{t} cannot be {c.state}: no rule or action effect of the SDT produces {c.state} for a {t}"
                                  + (f" (a {t} can be {', '.join(ok[:3])}{'...' if len(ok) > 3 else ''})" if ok else ""), t)
        elif isinstance(c, InReceptacle):
            r = goal.var(c.receptacle).type
            if "Receptacle" not in knowledge.affords(r):
                raise GoalRefused(RefusalKind.NOT_A_RECEPTACLE, f"{r} is not a receptacle: nothing can be placed in or on it", r)
    return goal
