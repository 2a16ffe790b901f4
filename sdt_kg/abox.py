"""The scene ABox: ai2thor 5.0.0 metadata → triples, and delta sync.

Plain functions build the triples of one object or of the agent; :class:`SceneABox`
remembers what it last wrote per object and, on :meth:`SceneABox.delta`, recomputes
only the objects whose metadata fields changed and returns the triples to add and to
remove. The ABox mirrors metadata: a state field is asserted where the object has the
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

import logging
import re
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
#: the metadata keys that feed an object's triples (a change elsewhere is ignored by sync)
OBJECT_KEYS: tuple[str, ...] = tuple(
    sorted(
        {k for k, c, _ in BOOL_FIELDS} | {c for _, c, _ in BOOL_FIELDS if c}
        | {"objectId", "objectType", "temperature", "fillLiquid", "openness", "distance", "position",
           "parentReceptacles", "receptacleObjectIds", "controlledObjects"}
    )
)
_PIECE = re.compile(r"^(?P<src>.+)\|(?P<type>[A-Za-z]+)_(?P<n>\d+)$")
_ROUND = 4  # metres/degrees: drop physics jitter below 0.1 mm so sync does not churn


@functools.lru_cache(maxsize=65536)
def _num_cached(v: float) -> Literal:
    return Literal(v, datatype=XSD.double)


def _num(v: Any) -> Literal:
    # rounded values repeat (positions, 0/1 openness), and building rdflib Literals dominates sync time
    return _num_cached(round(float(v), _ROUND))


_TRUE, _FALSE = Literal(True), Literal(False)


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


def object_triples(obj: Mapping[str, Any], graph_name: str, types_of: TypesOf) -> set[Triple]:
    """The triples describing one metadata object (its subject is always its instance IRI)."""
    oid = obj["objectId"]
    s = inst_iri(oid, graph_name)
    out: set[Triple] = {(s, SDT.objectId, _str_lit(oid)), (s, SDT.objectType, _str_lit(obj["objectType"]))}
    for c in types_of(obj["objectType"]):
        out.add((s, RDF.type, c))
    for key, cap, prop in BOOL_FIELDS:
        if key not in obj:
            continue
        val = bool(obj[key])
        if cap is None or obj.get(cap) or val:
            out.add((s, prop, _TRUE if val else _FALSE))
    if obj.get("temperature") is not None:
        out.add((s, SDT.temperature, _str_lit(str(obj["temperature"]))))
    if obj.get("fillLiquid") is not None:
        out.add((s, SDT.fillLiquid, _str_lit(str(obj["fillLiquid"]))))
    if obj.get("openable") and obj.get("openness") is not None:
        out.add((s, SDT.openness, _num(obj["openness"])))
    if obj.get("distance") is not None:
        out.add((s, SDT.distance, _num(obj["distance"])))
    pos = obj.get("position")
    if type(pos) is dict or isinstance(pos, Mapping):
        for axis, prop in (("x", SDT.posX), ("y", SDT.posY), ("z", SDT.posZ)):
            if pos.get(axis) is not None:
                out.add((s, prop, _num(pos[axis])))
    for rid in obj.get("parentReceptacles") or ():
        out.add((s, SDT.inReceptacle, inst_iri(rid, graph_name)))
    for cid in obj.get("receptacleObjectIds") or ():
        out.add((s, SDT.contains, inst_iri(cid, graph_name)))
    for cid in obj.get("controlledObjects") or ():
        out.add((s, SDT.controls, inst_iri(cid, graph_name)))
    m = _PIECE.match(oid)
    if m and m.group("type") == obj["objectType"]:  # `<src>|AppleSliced_0` is a piece of <src>
        out.add((s, SDT.sliceOf, inst_iri(m.group("src"), graph_name)))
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
    out: set[Triple] = {(a, RDF.type, SDT.Agent), (a, SDT.handEmpty, Literal(not held))}
    for h in held:
        out.add((a, SDT.holds, inst_iri(h, graph_name)))
    agent = metadata.get("agent")
    if isinstance(agent, Mapping):
        if agent.get("isStanding") is not None:
            out.add((a, SDT.isStanding, Literal(bool(agent["isStanding"]))))
        if agent.get("cameraHorizon") is not None:
            out.add((a, SDT.cameraHorizon, _num(agent["cameraHorizon"])))
        pos = agent.get("position") or {}
        for axis, prop in (("x", SDT.posX), ("y", SDT.posY), ("z", SDT.posZ)):
            if pos.get(axis) is not None:
                out.add((a, prop, _num(pos[axis])))
        rot = agent.get("rotation") or {}
        if rot.get("y") is not None:
            out.add((a, SDT.rotationY, _num(rot["y"])))
    return out


_PLAIN = frozenset({str, bool, int, float, list, type(None)})


def _snapshot(obj: Mapping[str, Any]) -> tuple[Any, ...]:
    """The fields an object's triples depend on, in a comparable form."""
    out = []
    for k in OBJECT_KEYS:
        v = obj.get(k)
        t = type(v)  # exact type checks: typing.Mapping isinstance calls dominated sync time
        if t is dict or (t not in _PLAIN and isinstance(v, Mapping)):
            v = tuple(sorted((kk, round(vv, _ROUND) if type(vv) is float else vv) for kk, vv in v.items()))
        elif t is list:
            v = tuple(sorted(v))  # receptacleObjectIds order is not stable in ai2thor
        elif t is float:
            v = round(v, _ROUND)
        out.append(v)
    return tuple(out)


class SceneABox:
    """What one scene graph holds, per object, so that a step can be synced as a delta."""

    def __init__(self, graph_name: str, types_of: TypesOf) -> None:
        self.graph_name = graph_name
        self.types_of = types_of
        self.object_triples: dict[str, set[Triple]] = {}
        self.snapshots: dict[str, tuple[Any, ...]] = {}
        self.types: dict[str, str] = {}  # objectId → objectType
        self.agent: set[Triple] = set()
        self.agent_uri = agent_iri(graph_name)
        self.metadata: dict[str, Any] = {}
        self.derived: set[Triple] = set()  # relations the SDT infers from the scene once (e.g. flowsInto)
        self._iris: dict[str, URIRef] = {}

    def iri(self, object_id: str) -> URIRef:
        """Instance IRI of an objectId in this scene (cached: it is on C_a's hot path)."""
        u = self._iris.get(object_id)
        if u is None:
            u = self._iris[object_id] = inst_iri(object_id, self.graph_name)
        return u

    def delta(self, metadata: Mapping[str, Any]) -> tuple[set[Triple], set[Triple]]:
        """Update the remembered state to ``metadata``; return (triples to add, triples to remove)."""
        objs = objects_of(metadata)
        added: set[Triple] = set()
        removed: set[Triple] = set()
        seen: set[str] = set()
        for o in objs:
            oid = o["objectId"]
            if oid in seen:
                raise SDTError(f"duplicate objectId {oid!r} in metadata")
            seen.add(oid)
            snap = _snapshot(o)
            if self.snapshots.get(oid) == snap:
                continue  # unchanged object: nothing to touch
            new = object_triples(o, self.graph_name, self.types_of)
            old = self.object_triples.get(oid, set())
            added |= new - old
            removed |= old - new
            self.object_triples[oid] = new
            self.snapshots[oid] = snap
            self.types[oid] = o["objectType"]
        for gone in set(self.object_triples) - seen:  # e.g. a sliced source replaced by pieces
            removed |= self.object_triples.pop(gone)
            self.snapshots.pop(gone, None)
            self.types.pop(gone, None)
        new_agent = agent_triples(metadata, self.graph_name)
        added |= new_agent - self.agent
        removed |= self.agent - new_agent
        self.agent = new_agent
        self.metadata = {k: v for k, v in metadata.items() if k in ("agent", "inventoryObjects", "sceneName")}
        return added, removed

    def retype(self) -> tuple[set[Triple], set[Triple]]:
        """Recompute every object's triples (after the closure changed, e.g. an ontology edit)."""
        added: set[Triple] = set()
        removed: set[Triple] = set()
        for oid, old in self.object_triples.items():
            new = {t for t in old if t[1] != RDF.type}
            s = self.iri(oid)
            new |= {(s, RDF.type, c) for c in self.types_of(self.types[oid])}
            added |= new - old
            removed |= old - new
            self.object_triples[oid] = new
        return added, removed

    def all_triples(self) -> set[Triple]:
        """Everything this ABox holds."""
        out = set(self.agent) | self.derived
        for ts in self.object_triples.values():
            out |= ts
        return out

    def held(self) -> list[str]:
        """objectIds the agent holds."""
        return sorted(object_id_of(o) for _, p, o in self.agent if p == SDT.holds)
