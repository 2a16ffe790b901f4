"""What a goal reader may know of the scene: its object types and where their instances stand.

A reader's ``scene_types`` argument is any iterable of SDT class names. A :class:`SceneTypes` is
that set and, beside it, the receptacle types each type's instances stand in, so that "pick up
the knife from the counter" can tell the Knife on the counter from the ButterKnife in the drawer,
and, where the scene's instances are known, how many of each type there are, so that "two knives"
need not name a class the scene has one of. Readers that only need the types treat it as a plain set.

>>> s = SceneTypes({"Knife", "ButterKnife", "CounterTop", "Drawer"}, {"Knife": {"CounterTop"}, "ButterKnife": {"Drawer"}})
>>> sorted(s)
['ButterKnife', 'CounterTop', 'Drawer', 'Knife']
>>> s.held_in("Knife"), s.held_in("Apple")
(frozenset({'CounterTop'}), frozenset())
>>> placements_of(["Apple"]) is None
True
>>> SceneTypes.of_parents({"k": "Knife", "b": "Bowl", "c": "CounterTop"}, {"k": ["b"], "b": ["c"]}).held_in("Knife") == {"Bowl", "CounterTop"}
True
>>> SceneTypes.of_parents({"k1": "Knife", "k2": "Knife", "b": "ButterKnife"}, {}).count("Knife"), s.count("Knife")
(2, None)
"""
from __future__ import annotations

import math
from collections import Counter
from typing import Any, Iterable, Mapping


class SceneTypes(frozenset):
    """The scene's object types (a frozenset) with ``placed``: type → the receptacle types holding an instance,
    ``counts``: type → its number of instances (None where the instances are not known), and ``positions``:
    type → where its instances stand (x, y, z), for the types whose positions are known."""

    placed: Mapping[str, frozenset[str]]
    counts: Mapping[str, int] | None
    positions: Mapping[str, tuple[tuple[float, float, float], ...]]

    def __new__(cls, types: Iterable[str], placed: Mapping[str, Iterable[str]] | None = None,
                counts: Mapping[str, int] | None = None,
                positions: Mapping[str, Iterable[tuple[float, float, float]]] | None = None) -> "SceneTypes":
        self = super().__new__(cls, types)
        self.placed = {t: frozenset(rs) for t, rs in (placed or {}).items()}
        self.counts = dict(counts) if counts is not None else None
        self.positions = {t: tuple(ps) for t, ps in (positions or {}).items()}
        return self

    def distance(self, a: str, b: str) -> float | None:
        """The least distance between an instance of type ``a`` and one of type ``b`` (None where either's positions
        are not known): "the knife next to the toaster" is the knife class with an instance near a toaster."""
        pa, pb = self.positions.get(a), self.positions.get(b)
        if not pa or not pb:
            return None
        return min(math.dist(x, y) for x in pa for y in pb)

    def count(self, object_type: str) -> int | None:
        """How many instances of ``object_type`` the scene has, or None where its instances are not known."""
        return None if self.counts is None else self.counts.get(object_type, 0)

    def held_in(self, object_type: str) -> frozenset[str]:
        """The receptacle types that hold an instance of ``object_type`` (empty when none or unknown)."""
        return self.placed.get(object_type, frozenset())

    @classmethod
    def of_parents(cls, type_of: Mapping[str, str], parents: Mapping[str, Iterable[str]], *, counted: bool = True,
                   positions: Mapping[str, tuple[float, float, float] | None] | None = None) -> "SceneTypes":
        """From each instance's type and the instances it stands in; a knife in a bowl on the counter stands on the counter too.

        ``counted``: ``type_of`` holds every instance of the scene, so the types' counts are known; ``positions``:
        instance → where it stands."""
        placed: dict[str, set[str]] = {}
        for oid, t in type_of.items():
            seen: set[str] = set()
            todo = [p for p in parents.get(oid, ()) if p in type_of]
            while todo:
                p = todo.pop()
                if p not in seen and p != oid:
                    seen.add(p)
                    todo.extend(q for q in parents.get(p, ()) if q in type_of)
            if seen:
                placed.setdefault(t, set()).update(type_of[p] for p in seen)
        where: dict[str, list[tuple[float, float, float]]] = {}
        for oid, pos in (positions or {}).items():
            if pos is not None and oid in type_of:
                where.setdefault(type_of[oid], []).append(tuple(pos))  # type: ignore[arg-type]
        return cls(type_of.values(), placed, Counter(type_of.values()) if counted else None, where)

    @classmethod
    def of_objects(cls, objects: Iterable[Mapping[str, Any]], *, fixed_only: bool = False) -> "SceneTypes":
        """From simulator metadata objects (``objectType``, ``objectId``, ``parentReceptacles``).

        ``fixed_only`` keeps the placements and positions of objects that cannot be picked up, and no counts: a
        floor plan's own metadata says where its lamps stand, but not where, or how many, apples an ALFRED trajectory put.
        """
        objs = list(objects)
        kept = [o for o in objs if not fixed_only or not o.get("pickupable")]
        return cls.of_parents({o["objectId"]: o["objectType"] for o in objs},
                              {o["objectId"]: o.get("parentReceptacles") or () for o in kept}, counted=not fixed_only,
                              positions={o["objectId"]: _xyz(o.get("position")) for o in kept})

    def __reduce__(self) -> Any:  # frozenset's own pickling would drop ``placed``, ``counts`` and ``positions``
        return (SceneTypes, (frozenset(self), dict(self.placed), self.counts, dict(self.positions)))


def _xyz(position: Any) -> tuple[float, float, float] | None:
    if isinstance(position, Mapping) and all(k in position for k in "xyz"):
        return float(position["x"]), float(position["y"]), float(position["z"])
    return None


def placements_of(scene_types: Iterable[str] | None) -> Mapping[str, frozenset[str]] | None:
    """The placements a reader was given, or None for a plain set of types."""
    return scene_types.placed if isinstance(scene_types, SceneTypes) else None
