"""The scene ABox: ai2thor 5.0.0 metadata → triples, and delta sync.

Plain functions build the triples of one object or of the agent. An object's triples come
in field groups (:data:`OBJECT_FIELDS`: each builds the triples of a few metadata keys);
:class:`SceneABox` remembers what each group last wrote per object and, on
:meth:`SceneABox.delta`, rebuilds only the groups whose metadata keys changed (a navigation
step changes ``distance`` and ``visible``, not the other 30 keys) and returns the triples to
add and to remove. The ABox mirrors metadata: a state field is asserted where the object has the
capability or the value differs from the default.

>>> from rdflib import URIRef
>>> from sdt_kg.namespaces import SDT
>>> md = {"objects": [{"objectId": "Mug|+00.10|+00.90|-01.00", "objectType": "Mug",
...        "isOpen": False, "openable": False, "isPickedUp": False, "pickupable": True,
...        "parentReceptacles": ["CounterTop|+00.00|+00.95|-01.00"], "position": {"x": 0.1, "y": 0.9, "z": -1.0}}]}
>>> box = SceneABox("demo", lambda t: {SDT[t], SDT.ThorObject})
>>> added, removed = box.delta(md)
>>> (box.iri("Mug|+00.10|+00.90|-01.00"), SDT.isPickedUp, Literal(False)) in added
True
>>> md["objects"][0]["isPickedUp"] = True
>>> added, removed = box.delta(md)
>>> sorted(str(t[1]).split("#")[1] for t in added)
['handEmpty', 'holds', 'isPickedUp']
"""
from __future__ import annotations

import functools
import itertools
import logging
import math
import operator
import re
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

from rdflib import Literal, URIRef
from rdflib.namespace import RDF, XSD
from rdflib.term import Node

from .errors import SDTError
from .namespaces import SDT, agent_iri, inst_iri, object_id_of

log = logging.getLogger("sdt_kg.abox")

Triple = tuple[Node, Node, Node]
TypesOf = Callable[[str], Iterable[URIRef]]

# (metadata flag, capability flag or None=always): asserted when capable or non-default
BOOL_FIELDS: tuple[tuple[str, str | None, URIRef], ...] = (
    ("isOpen", "openable", SDT.isOpen),
    ("isToggled", "toggleable", SDT.isToggled),
    ("isDirty", "dirtyable", SDT.isDirty),
    ("isSliced", "sliceable", SDT.isSliced),
    ("isCooked", "cookable", SDT.isCooked),
    ("isFilledWithLiquid", "canFillWithLiquid", SDT.isFilledWithLiquid),
    ("isBroken", "breakable", SDT.isBroken),
    ("isPickedUp", "pickupable", SDT.isPickedUp),
    ("isUsedUp", "canBeUsedUp", SDT.isUsedUp),
    ("visible", None, SDT.isVisible),
    ("isInteractable", None, SDT.isInteractable),
)
#: metadata capability flag → the defined class it licenses. An instance is typed with that class
#: only where its own flag allows, and whenever its flag is set: the world acts on the instance
#: flag (54 of 74 Sinks and 5 of 21 Bathtubs report ``receptacle: false``, fact sheet §1.2).
CAPABILITY_CLASSES: tuple[tuple[str, URIRef], ...] = (
    ("pickupable", SDT.PickupableObject), ("receptacle", SDT.ReceptacleObject), ("openable", SDT.OpenableObject),
    ("toggleable", SDT.ToggleableObject), ("sliceable", SDT.SliceableObject), ("breakable", SDT.BreakableObject),
    ("cookable", SDT.CookableObject), ("dirtyable", SDT.DirtyableObject),
    ("canFillWithLiquid", SDT.CanFillWithLiquidObject), ("canBeUsedUp", SDT.CanBeUsedUpObject),
    ("moveable", SDT.MoveableObject),
)
_PIECE = re.compile(r"^(?P<src>.+)\|(?P<type>[A-Za-z]+)_(?P<n>\d+)$")
_ROUND = 4  # metres/degrees: drop physics jitter below 0.1 mm so sync does not churn


def _double_built(v: float) -> Literal:
    """``Literal(v, datatype=XSD.double)`` for a finite float, set up as rdflib's constructor sets it up: its
    lexical form is ``str(v)`` and its value ``v``. The constructor's generic path took ten times as long,
    and a walk makes a new distance for every object at every step."""
    inst = str.__new__(Literal, str(v))
    inst._language, inst._datatype, inst._value, inst._ill_typed = None, _DOUBLE, v, None
    return inst


def _double_rdflib(v: float) -> Literal:
    return Literal(v, datatype=_DOUBLE)


def _same_literal(a: Literal, b: Literal) -> bool:
    return (str(a), a.language, a.datatype, type(a.value), a.value, getattr(a, "ill_typed", None)) == \
        (str(b), b.language, b.datatype, type(b.value), b.value, getattr(b, "ill_typed", None))


def _pick_double() -> Callable[[float], Literal]:
    """The direct build where it makes what this rdflib's constructor makes (checked once, here), else the constructor."""
    try:
        if all(_same_literal(_double_built(v), _double_rdflib(v)) for v in (0.0, -0.0, 1.0, -2.5, 0.1234, 1e-05, 123456.7891)):
            return _double_built
    except (AttributeError, TypeError):  # another rdflib's Literal without these slots
        pass
    return _double_rdflib


@functools.lru_cache(maxsize=65536)
def _num_cached(v: float) -> Literal:
    return _double(v) if math.isfinite(v) else _double_rdflib(v)


def _num(v: Any) -> Literal:
    # rounded values repeat (positions, 0/1 openness), and building rdflib Literals dominates sync time
    return _num_cached(round(float(v), _ROUND))


_TRUE, _FALSE = Literal(True), Literal(False)
# rdflib Namespace attribute access builds a new URIRef each time: the hot path uses these constants
_DOUBLE = XSD.double
_double = _pick_double()
_P_ID, _P_TYPE, _P_OBJTYPE, _P_SLICE = SDT.objectId, RDF.type, SDT.objectType, SDT.sliceOf
_P_OPENNESS, _P_DISTANCE, _P_HOLDS = SDT.openness, SDT.distance, SDT.holds
_P_POS = (("x", SDT.posX), ("y", SDT.posY), ("z", SDT.posZ))
_P_TEMPERATURE, _P_FILL, _P_IN, _P_CONTAINS, _P_CONTROLS = SDT.temperature, SDT.fillLiquid, SDT.inReceptacle, SDT.contains, SDT.controls
_P_HAND_EMPTY, _P_STANDING, _P_HORIZON, _P_ROTATION_Y, _AGENT = SDT.handEmpty, SDT.isStanding, SDT.cameraHorizon, SDT.rotationY, SDT.Agent


@functools.lru_cache(maxsize=65536)
def _str_lit(v: str) -> Literal:
    return Literal(v)


def objects_of(metadata: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The object list of a per-agent event metadata dict or of ``{"objects": [...]}``."""
    if not isinstance(metadata, Mapping) or "objects" not in metadata:
        raise SDTError("metadata must be an ai2thor event metadata dict or {'objects': [...]}: no 'objects' key")
    objs = metadata["objects"]
    if not isinstance(objs, list):
        raise SDTError(f"metadata['objects'] must be a list, got {type(objs).__name__}")
    for i, o in enumerate(objs):
        if not (type(o) is dict or isinstance(o, Mapping)) or "objectId" not in o or "objectType" not in o:
            raise SDTError(f"metadata['objects'][{i}] lacks 'objectId'/'objectType'")
    return objs


@functools.lru_cache(maxsize=4096)
def _instance_types(types: frozenset[URIRef], flags: tuple[tuple[URIRef, bool], ...]) -> frozenset[URIRef]:
    out = set(types)
    for c, has in flags:
        (out.add if has else out.discard)(c)
    return frozenset(out)


def instance_types(obj: Mapping[str, Any], types_of: TypesOf) -> frozenset[URIRef]:
    """``rdf:type`` values of one instance: its class's types, corrected by the instance's capability flags."""
    types = frozenset(types_of(obj["objectType"]))
    flags = tuple((c, bool(obj[f])) for f, c in CAPABILITY_CLASSES if obj.get(f) is not None)
    return _instance_types(types, flags) if flags else types


# -- an object's triples, group by group ---------------------------------------------------
# A new kind of object triple is one more FieldGroup in OBJECT_FIELDS; sync then rebuilds it
# exactly when one of its keys changes. Groups must not produce the same triple.

IriOf = Callable[[str], URIRef]
Build = Callable[[Mapping[str, Any], URIRef, IriOf, TypesOf], Iterable[Triple]]


@dataclass(frozen=True)
class FieldGroup:
    """Some of an object's triples and the metadata keys they are computed from."""

    name: str
    keys: tuple[str, ...]
    build: Build  # (object metadata, its IRI, objectId → IRI, types_of) → triples


def _identity(obj: Mapping[str, Any], s: URIRef, iri: IriOf, types_of: TypesOf) -> list[Triple]:
    oid = obj["objectId"]
    out = [(s, _P_ID, _str_lit(oid)), (s, _P_OBJTYPE, _str_lit(obj["objectType"]))]
    out += [(s, _P_TYPE, c) for c in instance_types(obj, types_of)]
    m = _PIECE.match(oid)
    if m and m.group("type") == obj["objectType"]:  # `<src>|AppleSliced_0` is a piece of <src>
        out.append((s, _P_SLICE, iri(m.group("src"))))
    return out


def _bool_group(key: str, cap: str | None, prop: URIRef) -> FieldGroup:
    def build(obj: Mapping[str, Any], s: URIRef, iri: IriOf, types_of: TypesOf) -> tuple[Triple, ...]:
        if key not in obj:
            return ()
        val = bool(obj[key])
        return ((s, prop, _TRUE if val else _FALSE),) if cap is None or obj.get(cap) or val else ()

    return FieldGroup(key, (key,) if cap is None else (key, cap), build)


def _str_group(key: str, prop: URIRef) -> FieldGroup:
    def build(obj: Mapping[str, Any], s: URIRef, iri: IriOf, types_of: TypesOf) -> tuple[Triple, ...]:
        v = obj.get(key)
        return () if v is None else ((s, prop, _str_lit(str(v))),)

    return FieldGroup(key, (key,), build)


def _link_group(key: str, prop: URIRef) -> FieldGroup:
    def build(obj: Mapping[str, Any], s: URIRef, iri: IriOf, types_of: TypesOf) -> list[Triple]:
        return [(s, prop, iri(x)) for x in obj.get(key) or ()]

    return FieldGroup(key, (key,), build)


def _openness(obj: Mapping[str, Any], s: URIRef, iri: IriOf, types_of: TypesOf) -> tuple[Triple, ...]:
    return ((s, _P_OPENNESS, _num(obj["openness"])),) if obj.get("openable") and obj.get("openness") is not None else ()


def _distance(obj: Mapping[str, Any], s: URIRef, iri: IriOf, types_of: TypesOf) -> tuple[Triple, ...]:
    return ((s, _P_DISTANCE, _num(obj["distance"])),) if obj.get("distance") is not None else ()


def _position(obj: Mapping[str, Any], s: URIRef, iri: IriOf, types_of: TypesOf) -> list[Triple]:
    pos = obj.get("position")
    if not (type(pos) is dict or isinstance(pos, Mapping)):
        return []
    return [(s, prop, _num(pos[axis])) for axis, prop in _P_POS
            if pos.get(axis) is not None]


OBJECT_FIELDS: tuple[FieldGroup, ...] = (
    FieldGroup("identity", ("objectId", "objectType", *(f for f, _ in CAPABILITY_CLASSES)), _identity),
    *(_bool_group(k, c, p) for k, c, p in BOOL_FIELDS),
    _str_group("temperature", _P_TEMPERATURE),
    _str_group("fillLiquid", _P_FILL),
    FieldGroup("openness", ("openable", "openness"), _openness),
    FieldGroup("distance", ("distance",), _distance),
    FieldGroup("position", ("position",), _position),
    _link_group("parentReceptacles", _P_IN),
    _link_group("receptacleObjectIds", _P_CONTAINS),
    _link_group("controlledObjects", _P_CONTROLS),
)
#: the IRI objects the ABox writes as properties and capability classes (readers adopting them get identity hits)
TERMS: tuple[URIRef, ...] = (
    *(p for _, _, p in BOOL_FIELDS), *(c for _, c in CAPABILITY_CLASSES), _P_ID, _P_TYPE, _P_OBJTYPE, _P_SLICE,
    _P_OPENNESS, _P_DISTANCE, _P_HOLDS, *(p for _, p in _P_POS), _P_TEMPERATURE, _P_FILL, _P_IN, _P_CONTAINS,
    _P_CONTROLS, _P_HAND_EMPTY, _P_STANDING, _P_HORIZON, _P_ROTATION_Y, _AGENT,
)
#: the metadata keys that feed an object's triples (a change elsewhere is ignored by sync)
OBJECT_KEYS: tuple[str, ...] = tuple(sorted({k for f in OBJECT_FIELDS for k in f.keys}))
#: key index → indexes of the groups built from that key
_GROUPS_OF_KEY: tuple[tuple[int, ...], ...] = tuple(
    tuple(g for g, f in enumerate(OBJECT_FIELDS) if k in f.keys) for k in OBJECT_KEYS)
_ABSENT = object()  # a key missing from metadata (distinct from a None value)


@functools.lru_cache(maxsize=1024)
def _groups_of_keys(keys: tuple[int, ...]) -> tuple[int, ...]:
    """The indexes of the groups built from any of the key indexes ``keys`` (few combinations recur: a walk
    changes distance and visibility)."""
    return tuple(sorted({g for i in keys for g in _GROUPS_OF_KEY[i]}))


def object_triples(obj: Mapping[str, Any], graph_name: str, types_of: TypesOf) -> set[Triple]:
    """The triples describing one metadata object (its subject is always its instance IRI)."""
    s = inst_iri(obj["objectId"], graph_name)

    def iri(oid: str) -> URIRef:
        return inst_iri(oid, graph_name)

    out: set[Triple] = set()
    for f in OBJECT_FIELDS:
        out.update(f.build(obj, s, iri, types_of))
    return out


def held_ids(metadata: Mapping[str, Any]) -> list[str]:
    """Ids of held objects: ``inventoryObjects`` when present, else objects with ``isPickedUp``."""
    inv = metadata.get("inventoryObjects")
    if inv is not None:
        return [i["objectId"] for i in inv]
    return [o["objectId"] for o in metadata["objects"] if o.get("isPickedUp")]


def agent_triples(metadata: Mapping[str, Any], graph_name: str) -> set[Triple]:
    """The agent's triples: what it holds, hand state, posture, camera and position."""
    a = agent_iri(graph_name)
    held = held_ids(metadata)
    out: set[Triple] = {(a, _P_TYPE, _AGENT), (a, _P_HAND_EMPTY, _FALSE if held else _TRUE)}
    for h in held:
        out.add((a, _P_HOLDS, inst_iri(h, graph_name)))
    agent = metadata.get("agent")
    if isinstance(agent, Mapping):
        if agent.get("isStanding") is not None:
            out.add((a, _P_STANDING, _TRUE if agent["isStanding"] else _FALSE))
        if agent.get("cameraHorizon") is not None:
            out.add((a, _P_HORIZON, _num(agent["cameraHorizon"])))
        pos = agent.get("position") or {}
        for axis, prop in _P_POS:
            if pos.get(axis) is not None:
                out.add((a, prop, _num(pos[axis])))
        rot = agent.get("rotation") or {}
        if rot.get("y") is not None:
            out.add((a, _P_ROTATION_Y, _num(rot["y"])))
    return out


#: indexes of the keys whose values are lists or dicts in ai2thor metadata (copied into snapshots)
_CONTAINERS = tuple(i for i, k in enumerate(OBJECT_KEYS)
                    if k in ("position", "parentReceptacles", "receptacleObjectIds", "controlledObjects"))
_INDEXES = range(len(OBJECT_KEYS))
#: indexes of the keys that depend on where the agent stands (ai2thor recomputes them after every move)
_AGENT_RELATIVE = tuple(OBJECT_KEYS.index(k) for k in ("distance", "visible", "isInteractable") if k in OBJECT_KEYS)
_MISSING = itertools.repeat(_ABSENT)


_KEY_VALUES = operator.itemgetter(*OBJECT_KEYS)
#: the values of every key but the agent-relative ones (a walk's objects differ from their snapshot in those only)
_PLACE_VALUES = operator.itemgetter(*(i for i in _INDEXES if i not in _AGENT_RELATIVE))


def _values(obj: Mapping[str, Any]) -> tuple[Any, ...]:
    """The values of :data:`OBJECT_KEYS`, as the caller's objects (compared with a snapshot before anything is copied)."""
    try:  # C-level, and runs for every object at every step: ai2thor metadata has every key
        return _KEY_VALUES(obj)
    except KeyError:
        return tuple(map(obj.get, OBJECT_KEYS, _MISSING))


def _snapshot(values: tuple[Any, ...], prev: tuple[Any, ...] | None = None) -> tuple[Any, ...]:
    """``values`` with their containers copied (a caller may edit lists in place). A copy keeps its type, so
    the caller's next values compare equal to it, in C, without a copy of their own; a container equal to the
    one in ``prev`` (the last snapshot) reuses that copy (a walk moves no object)."""
    out = list(values)
    for i in _CONTAINERS:
        v = out[i]
        if prev is not None and v == prev[i]:
            out[i] = prev[i]
        elif type(v) is list or type(v) is dict:
            out[i] = v.copy()
        elif v is not _ABSENT and v is not None and isinstance(v, Mapping):
            out[i] = dict(v.items())
        elif isinstance(v, list):
            out[i] = list(v)
    return tuple(out)


class SceneABox:
    """What one scene graph holds, per object, so that a step can be synced as a delta.

    A triple :meth:`delta` or :meth:`retype` reports removed is the very object an earlier call reported added
    (the ABox keeps those objects for the triples that stay): the store reuses a written triple's quad by it,
    and the write-behind store cancels a removal against the addition still waiting.
    """

    def __init__(self, graph_name: str, types_of: TypesOf) -> None:
        self.graph_name = graph_name
        self.types_of = types_of
        self.object_triples: dict[str, set[Triple]] = {}
        self.snapshots: dict[str, tuple[Any, ...]] = {}  # objectId → its OBJECT_KEYS values when last synced
        self._parts: dict[str, list[frozenset[Triple]]] = {}  # objectId → triples per OBJECT_FIELDS group
        self.types: dict[str, str] = {}  # objectId → objectType
        self.agent: set[Triple] = set()
        self.agent_uri = agent_iri(graph_name)
        self.metadata: dict[str, Any] = {}
        self.derived: set[Triple] = set()  # relations the SDT infers from the scene once (e.g. flowsInto)
        self._iris: dict[str, URIRef] = {}

    def copy(self) -> "SceneABox":
        """An independent ABox in the same state (what :meth:`delta` and :meth:`retype` change is copied;
        the field groups' frozensets, the snapshots and the IRIs are replaced, never edited, so shared)."""
        new = SceneABox.__new__(SceneABox)
        new.graph_name, new.types_of, new.agent_uri = self.graph_name, self.types_of, self.agent_uri
        new.object_triples = {k: set(v) for k, v in self.object_triples.items()}
        new.snapshots = dict(self.snapshots)
        new._parts = {k: list(v) for k, v in self._parts.items()}
        new.types = dict(self.types)
        new.agent = set(self.agent)
        new.metadata = dict(self.metadata)
        new.derived = set(self.derived)
        new._iris = self._iris
        return new

    def object_ids(self) -> list[str]:
        """The objectIds in the order the metadata listed them when each was first seen."""
        return list(self.snapshots)

    def iri(self, object_id: str) -> URIRef:
        """Instance IRI of an objectId in this scene (cached: it is on C_a's hot path)."""
        u = self._iris.get(object_id)
        if u is None:
            u = self._iris[object_id] = inst_iri(object_id, self.graph_name)
        return u

    def parts(self, object_id: str) -> tuple[frozenset[Triple], ...] | None:
        """An object's triples per :data:`OBJECT_FIELDS` group (None for an object built otherwise).

        A group's frozenset is replaced, never changed, so a reader may remember what it derived from one.
        """
        parts = self._parts.get(object_id)
        return tuple(parts) if parts is not None else None

    def delta(self, metadata: Mapping[str, Any]) -> tuple[set[Triple], set[Triple]]:
        """Update the remembered state to ``metadata``; return (triples to add, triples to remove).

        Work is proportional to the changed fields: an unchanged object costs one comparison of
        its snapshot, a changed one rebuilds only the field groups of its changed keys.
        """
        objs = objects_of(metadata)
        added: set[Triple] = set()
        removed: set[Triple] = set()
        seen: set[str] = set()
        groups = OBJECT_FIELDS
        iri, types_of = self.iri, self.types_of
        for o in objs:
            oid = o["objectId"]
            if oid in seen:
                raise SDTError(f"duplicate objectId {oid!r} in metadata")
            seen.add(oid)
            values = _values(o)
            prev = self.snapshots.get(oid)
            if prev == values:
                continue  # unchanged object: nothing to touch (and nothing copied)
            snap = _snapshot(values, prev)
            s = iri(oid)
            parts = self._parts.get(oid)
            if prev is None or parts is None:  # a new object: every group
                parts = self._parts[oid] = [frozenset(f.build(o, s, iri, types_of)) for f in groups]
                new = set().union(*parts)
                old = self.object_triples.get(oid, set())
                if old:  # keep the objects reported added before for the triples that stay
                    same = {t: t for t in old if t in new}
                    parts = self._parts[oid] = [frozenset(same.get(t, t) for t in part) for part in parts]
                    new = set().union(*parts)
                added |= new - old
                removed |= old - new
                self.object_triples[oid] = new
            else:
                ts = self.object_triples[oid]
                if _PLACE_VALUES(snap) == _PLACE_VALUES(prev):  # a walk changes the agent-relative keys alone
                    changed = tuple(i for i in _AGENT_RELATIVE if snap[i] != prev[i])
                else:
                    changed = tuple(itertools.compress(_INDEXES, map(operator.ne, snap, prev)))
                for g in _groups_of_keys(changed):
                    new_part = frozenset(groups[g].build(o, s, iri, types_of))
                    old_part = parts[g]
                    if new_part != old_part:
                        if new_part.isdisjoint(old_part):  # the usual case (a distance, a flag): all replaced
                            added |= new_part
                            removed |= old_part
                            ts -= old_part
                            ts |= new_part
                            parts[g] = new_part
                            continue
                        plus, minus = new_part - old_part, old_part - new_part
                        added |= plus
                        removed |= minus
                        ts -= minus
                        ts |= plus
                        parts[g] = (old_part - minus) | plus  # the kept triples stay the objects reported added
            self.snapshots[oid] = snap
            self.types[oid] = o["objectType"]
        for gone in set(self.object_triples) - seen:  # e.g. a sliced source replaced by pieces
            removed |= self.object_triples.pop(gone)
            self.snapshots.pop(gone, None)
            self._parts.pop(gone, None)
            self.types.pop(gone, None)
        new_agent = agent_triples(metadata, self.graph_name)
        plus, minus = new_agent - self.agent, self.agent - new_agent
        added |= plus
        removed |= minus
        self.agent = (self.agent - minus) | plus
        self.metadata = {k: v for k, v in metadata.items() if k in ("agent", "inventoryObjects", "sceneName")}
        return added, removed

    def retype(self) -> tuple[set[Triple], set[Triple]]:
        """Rebuild every object's identity group (after the closure changed, e.g. an ontology edit)."""
        added: set[Triple] = set()
        removed: set[Triple] = set()
        for oid, parts in self._parts.items():
            fields = {k: v for k, v in zip(OBJECT_KEYS, self.snapshots[oid]) if v is not _ABSENT}
            new = frozenset(OBJECT_FIELDS[0].build(fields, self.iri(oid), self.iri, self.types_of))
            old = parts[0]
            plus, minus = new - old, old - new
            added |= plus
            removed |= minus
            self.object_triples[oid] -= minus
            self.object_triples[oid] |= plus
            parts[0] = (old - minus) | plus
        return added, removed

    def all_triples(self) -> set[Triple]:
        """Everything this ABox holds."""
        out = set(self.agent) | self.derived
        for ts in self.object_triples.values():
            out |= ts
        return out

    def held(self) -> list[str]:
        """objectIds the agent holds."""
        return sorted(object_id_of(o) for _, p, o in self.agent if p == _P_HOLDS)
