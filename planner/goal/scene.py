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

from collections import Counter
from typing import Any, Iterable, Mapping


class SceneTypes(frozenset):
    """The scene's object types (a frozenset) with ``placed``: type → the receptacle types holding an instance,
    and ``counts``: type → its number of instances (None where the instances are not known)."""

    placed: Mapping[str, frozenset[str]]
    counts: Mapping[str, int] | None

    def __new__(cls, types: Iterable[str], placed: Mapping[str, Iterable[str]] | None = None,
                counts: Mapping[str, int] | None = None) -> "SceneTypes":
        self = super().__new__(cls, types)
        self.placed = {t: frozenset(rs) for t, rs in (placed or {}).items()}
        self.counts = dict(counts) if counts is not None else None
        return self

    def count(self, object_type: str) -> int | None:
        """How many instances of ``object_type`` the scene has, or None where its instances are not known."""
        return None if self.counts is None else self.counts.get(object_type, 0)

    def held_in(self, object_type: str) -> frozenset[str]:
        """The receptacle types that hold an instance of ``object_type`` (empty when none or unknown)."""
        return self.placed.get(object_type, frozenset())

    @classmethod
    def of_parents(cls, type_of: Mapping[str, str], parents: Mapping[str, Iterable[str]], *, counted: bool = True) -> "SceneTypes":
        """From each instance's type and the instances it stands in; a knife in a bowl on the counter stands on the counter too.

        ``counted``: ``type_of`` holds every instance of the scene, so the types' counts are known."""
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
        return cls(type_of.values(), placed, Counter(type_of.values()) if counted else None)

    @classmethod
    def of_objects(cls, objects: Iterable[Mapping[str, Any]], *, fixed_only: bool = False) -> "SceneTypes":
        """From simulator metadata objects (``objectType``, ``objectId``, ``parentReceptacles``).

        ``fixed_only`` keeps the placements of objects that cannot be picked up, and no counts: a floor plan's
        own metadata says where its lamps stand, but not where, or how many, apples an ALFRED trajectory put.
        """
        objs = list(objects)
        return cls.of_parents({o["objectId"]: o["objectType"] for o in objs},
                              {o["objectId"]: o.get("parentReceptacles") or () for o in objs
                               if not fixed_only or not o.get("pickupable")}, counted=not fixed_only)

    def __reduce__(self) -> Any:  # frozenset's own pickling would drop ``placed`` and ``counts``
        return (SceneTypes, (frozenset(self), dict(self.placed), self.counts))


def placements_of(scene_types: Iterable[str] | None) -> Mapping[str, frozenset[str]] | None:
    """The placements a reader was given, or None for a plain set of types."""
    return scene_types.placed if isinstance(scene_types, SceneTypes) else None
