"""The goal language: a conjunction of conditions over existentially quantified, typed objects.

A :class:`Goal` names object variables (each with an SDT class; an instance of any subclass
satisfies it) and conditions on them. Distinct variables denote distinct objects, so "two
pencils in a drawer" is two ``Pencil`` variables in one ``Drawer`` variable.

* :class:`State` — the object is in an SDT state (``Hot``, ``Cold``, ``Clean``, ``Sliced``,
  ``On``, ``Open``, ``Filled``, …); what that means in the ABox is the state's
  ``sdt:stateProperty`` / ``sdt:stateValue`` in the ontology.
* :class:`InReceptacle` — the object is in or on the receptacle (``sdt:inReceptacle``).
* :class:`Held` — the agent holds the object.
* :class:`Near` — the agent is at the object, so it is in view (ALFRED's lamp must be visible).

``Sliced`` on a class that slices into pieces is read the way ALFRED reads it: the
conditions hold for a piece (see :func:`planner.goal.check.pieces_form`).

A goal with no condition is an error, never a success.

>>> g = Goal.build(objects={"o": "Pencil", "o2": "Pencil", "r": "Drawer"},
...                conditions=[InReceptacle("o", "r"), InReceptacle("o2", "r")])
>>> print(g)
∃ o:Pencil, o2:Pencil, r:Drawer . in(o, r) ∧ in(o2, r)
>>> Goal("Apple", ["Cold"], "DiningTable").describe()
'a Cold Apple in a DiningTable'
>>> Goal.build(objects={"o": "Apple"}, conditions=[])
Traceback (most recent call last):
...
planner.goal.language.GoalError: a goal needs at least one condition (a state, a receptacle or holding); got none for Apple
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence, Union


class GoalError(ValueError):
    """A goal that the language cannot state (no condition, an unknown variable, a malformed entry)."""


@dataclass(frozen=True)
class ObjectVar:
    """An existentially quantified object of an SDT class."""

    name: str
    type: str


@dataclass(frozen=True)
class State:
    var: str
    state: str

    def vars(self) -> tuple[str, ...]:
        return (self.var,)

    def __str__(self) -> str:
        return f"{self.state}({self.var})"


@dataclass(frozen=True)
class InReceptacle:
    var: str
    receptacle: str

    def vars(self) -> tuple[str, ...]:
        return (self.var, self.receptacle)

    def __str__(self) -> str:
        return f"in({self.var}, {self.receptacle})"


@dataclass(frozen=True)
class Held:
    var: str

    def vars(self) -> tuple[str, ...]:
        return (self.var,)

    def __str__(self) -> str:
        return f"held({self.var})"


@dataclass(frozen=True)
class Near:
    """The agent is at the object (in view of it), e.g. the lamp a held object is examined under."""

    var: str

    def vars(self) -> tuple[str, ...]:
        return (self.var,)

    def __str__(self) -> str:
        return f"near({self.var})"


Condition = Union[State, InReceptacle, Held, Near]
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class Goal:
    """A typed goal. ``Goal(object_type, states, destination_type)`` is the one-object form.

    The one-object form reads as: an object of ``object_type`` in every state of ``states``
    and, when ``destination_type`` is given, in a receptacle of that type.
    """

    __slots__ = ("variables", "conditions")

    def __init__(self, object_type: str | None = None, states: Sequence[str] = (), destination_type: str | None = None, *,
                 variables: Sequence[ObjectVar] | None = None, conditions: Sequence[Condition] | None = None) -> None:
        if variables is None:
            if not object_type:
                raise GoalError("a goal needs an object type or explicit variables")
            variables = [ObjectVar("o", object_type)]
            conditions = [State("o", s) for s in dict.fromkeys(states)]
            if destination_type:
                variables.append(ObjectVar("r", destination_type))
                conditions.append(InReceptacle("o", "r"))
        self.variables: tuple[ObjectVar, ...] = tuple(variables)
        self.conditions: tuple[Condition, ...] = tuple(conditions or ())
        self._validate()

    @classmethod
    def build(cls, objects: Mapping[str, str], conditions: Iterable[Condition]) -> "Goal":
        """A goal from ``{variable: class}`` and conditions, e.g. the movable-receptacle goal."""
        return cls(variables=[ObjectVar(n, t) for n, t in objects.items()], conditions=list(conditions))

    def _validate(self) -> None:
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise GoalError(f"duplicate goal variables in {names}")
        for v in self.variables:
            if not _NAME.match(v.name) or not isinstance(v.type, str) or not v.type:
                raise GoalError(f"malformed goal variable {v!r}: a name like 'o1' and an SDT class name")
        if not self.conditions:
            raise GoalError("a goal needs at least one condition (a state, a receptacle or holding); got none for "
                            + ", ".join(v.type for v in self.variables))
        for c in self.conditions:
            unknown = [x for x in c.vars() if x not in names]
            if unknown:
                raise GoalError(f"condition {c} uses undeclared variable(s) {unknown}; declared: {names}")

    # -- views ---------------------------------------------------------------------------
    def var(self, name: str) -> ObjectVar:
        return next(v for v in self.variables if v.name == name)

    def states_of(self, name: str) -> list[str]:
        return [c.state for c in self.conditions if isinstance(c, State) and c.var == name]

    def receptacles_of(self, name: str) -> list[str]:
        return [c.receptacle for c in self.conditions if isinstance(c, InReceptacle) and c.var == name]

    @property
    def main(self) -> ObjectVar:
        """The object the task is about: the first variable that is not a receptacle of another."""
        inner = [v for v in self.variables if not any(isinstance(c, InReceptacle) and c.receptacle == v.name
                                                      for c in self.conditions)]
        return (inner or list(self.variables))[0]

    @property
    def object_type(self) -> str:
        return self.main.type

    @property
    def states(self) -> list[str]:
        return self.states_of(self.main.name)

    @property
    def destination_type(self) -> str | None:
        """The type of the last receptacle in the main object's chain (the mug's desk for a pencil in a mug)."""
        cur, seen = self.main.name, set()
        dest = None
        while cur not in seen:
            seen.add(cur)
            rs = self.receptacles_of(cur)
            if not rs:
                break
            cur = rs[0]
            dest = self.var(cur).type
        return dest

    def types(self) -> list[str]:
        return list(dict.fromkeys(v.type for v in self.variables))

    def count(self, type_name: str) -> int:
        return sum(1 for v in self.variables if v.type == type_name)

    def is_simple(self) -> bool:
        """True when the goal is exactly its one-object form."""
        try:
            return Goal(self.object_type, self.states, self.destination_type) == self
        except GoalError:
            return False

    # -- (de)serialisation ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON form; the one-object fields are kept for readers of the older schema."""
        return {"object_type": self.object_type, "states": self.states, "destination_type": self.destination_type,
                "objects": {v.name: v.type for v in self.variables},
                "conditions": [_cond_dict(c) for c in self.conditions]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Goal":
        """Parse :meth:`to_dict`'s form, or the one-object form; raise GoalError saying what is wrong."""
        if not isinstance(d, Mapping):
            raise GoalError(f"a goal must be an object, got {type(d).__name__}")
        if d.get("objects") is not None or d.get("conditions") is not None:
            objs = d.get("objects")
            conds = d.get("conditions")
            if not isinstance(objs, Mapping) or not isinstance(conds, list):
                raise GoalError("a goal's 'objects' must map variable names to classes and 'conditions' must be a list")
            return cls(variables=[ObjectVar(str(k), str(v)) for k, v in objs.items()], conditions=[_cond_from(c) for c in conds])
        obj = d.get("object_type")
        if not isinstance(obj, str) or not obj:
            raise GoalError("a goal needs 'object_type' (an SDT class name) or 'objects' + 'conditions'")
        states = d.get("states") or []
        if not isinstance(states, list) or not all(isinstance(s, str) for s in states):
            raise GoalError("a goal's 'states' must be a list of SDT state names")
        dest = d.get("destination_type") or None
        return cls(obj, states, dest)

    def describe(self) -> str:
        """Words for the goal, e.g. 'a Cold Apple in a DiningTable'."""
        parts = []
        for v in self.variables:
            if any(isinstance(c, InReceptacle) and c.receptacle == v.name for c in self.conditions) and not self.states_of(v.name) \
                    and not self.receptacles_of(v.name):
                continue  # a bare receptacle is named where it is used
            text = " ".join(["a", *self.states_of(v.name), v.type])
            for r in self.receptacles_of(v.name):
                text += f" in a {self.var(r).type}"
            if any(isinstance(c, Held) and c.var == v.name for c in self.conditions):
                text += " held"
            parts.append(text)
        return " and ".join(parts)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Goal) and (self.variables, set(self.conditions)) == (other.variables, set(other.conditions))

    def __hash__(self) -> int:
        return hash((self.variables, frozenset(self.conditions)))

    def __repr__(self) -> str:
        if self.is_simple():
            return f"Goal({self.object_type!r}, {self.states!r}, {self.destination_type!r})"
        return f"Goal.build({ {v.name: v.type for v in self.variables} !r}, {list(self.conditions)!r})"

    def __str__(self) -> str:
        head = ", ".join(f"{v.name}:{v.type}" for v in self.variables)
        return f"∃ {head} . " + " ∧ ".join(str(c) for c in self.conditions)


def _cond_dict(c: Condition) -> dict[str, Any]:
    if isinstance(c, State):
        return {"kind": "state", "object": c.var, "state": c.state}
    if isinstance(c, InReceptacle):
        return {"kind": "in", "object": c.var, "receptacle": c.receptacle}
    if isinstance(c, Near):
        return {"kind": "near", "object": c.var}
    return {"kind": "held", "object": c.var}


def _cond_from(d: Any) -> Condition:
    if not isinstance(d, Mapping):
        raise GoalError(f"malformed goal condition {d!r}: expected an object with 'kind'")
    kind = d.get("kind")
    try:
        if kind == "state":
            return State(str(d["object"]), str(d["state"]))
        if kind == "in":
            return InReceptacle(str(d["object"]), str(d["receptacle"]))
        if kind == "held":
            return Held(str(d["object"]))
        if kind == "near":
            return Near(str(d["object"]))
    except KeyError as exc:
        raise GoalError(f"goal condition {dict(d)!r} lacks {exc.args[0]!r}") from None
    raise GoalError(f"unknown goal condition kind {kind!r}: use 'state', 'in', 'held' or 'near'")
