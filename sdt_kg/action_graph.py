"""The ActionSearch Graph: A' = {a ∈ A | C_a(O, a)} over a set of objects, as a networkx graph.

Nodes:

* ``("object", objectId)`` with ``type`` (objectType) and ``kind="object"``;
* ``("step", action, objectId, targetId|None)`` for every *valid* grounded action,
  with ``kind="step"``, ``action``, ``object``, ``target``, ``check`` (the
  :class:`~sdt_kg.conditions.CheckResult`) and ``recovery`` (True for recovery actions);
* ``("agent",)`` for the arity-0 recovery steps (Crouch, LookDown, ...).

Edges (``key`` = relation name, also in the ``relation`` attribute):

* object → step, ``relation="action"`` (and target → step, ``relation="target"``);
* the relations the failure resolver walks, between object nodes:
  ``inReceptacle`` (object → container), ``controls`` (knob → burner),
  ``sliceOf`` (piece → source), ``sameType`` (alternatives of one type, both ways);
  containers, controllers, sources and alternatives of the given objects are added
  as object nodes, so their own steps (OpenObject on the container, ToggleObjectOn on
  the knob, PutObject into another Drawer) are in the graph.

>>> from sdt_kg import SDT
>>> sdt = SDT.load(reasoner="none")
>>> sdt.load_scene({"objects": [
...   {"objectId": "Drawer|+00.95|+00.83|-02.20", "objectType": "Drawer", "openable": True, "isOpen": False,
...    "receptacle": True, "receptacleObjectIds": ["Knife|-01.70|+00.79|-00.22"]},
...   {"objectId": "Knife|-01.70|+00.79|-00.22", "objectType": "Knife", "pickupable": True, "isPickedUp": False,
...    "parentReceptacles": ["Drawer|+00.95|+00.83|-02.20"]}]}, graph="demo")
>>> g = action_search_graph(sdt, ["Knife|-01.70|+00.79|-00.22"])
>>> sorted(d["action"] for _, d in g.nodes(data=True) if d["kind"] == "step" and d["object"] == "Drawer|+00.95|+00.83|-02.20")
['GoToObject', 'OpenObject']
>>> ("step", "PickupObject", "Knife|-01.70|+00.79|-00.22", None) in g   # the closed drawer blocks it
False
>>> g.has_edge(("object", "Knife|-01.70|+00.79|-00.22"), ("object", "Drawer|+00.95|+00.83|-02.20"), key="inReceptacle")
True
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Iterable, Sequence

import networkx as nx

from .namespaces import SDT, object_id_of

if TYPE_CHECKING:  # pragma: no cover
    from .sdt import SDT as SDTType

#: the relations between objects that are added as edges (ABox property → edge key)
RELATIONS = {"inReceptacle": SDT.inReceptacle, "controls": SDT.controls, "sliceOf": SDT.sliceOf}
_OUT_LINKS = frozenset(RELATIONS.values())  # rdflib Namespace attribute lookups are slow in loops
_IN_LINKS = frozenset({SDT.controls, SDT.sliceOf})


def action_search_graph(
    sdt: "SDTType",
    objects: Sequence[str],
    actions: Iterable[str] | None = None,
    *,
    graph: str | None = None,
    include_related: bool = True,
    include_invalid: bool = False,
    explain: str = "all",
    invalid_pairs: bool = True,
) -> nx.MultiDiGraph:
    """Build the ActionSearch Graph for ``objects`` (objectIds or type names) in a scene.

    ``actions`` defaults to every action of the ontology. Two-argument actions are
    grounded with every object of the graph as target. ``include_invalid`` also adds
    the failing steps (``valid=False``, with their explanation) for inspection; with
    ``invalid_pairs=False`` only the failing steps of one object (a pair's refusals are most of a
    graph: 811 of 991 steps around a held knife and a drawer, and the failure resolver reads none).

    ``explain="lazy"`` decides every step by the action's single compiled ASK first
    (:meth:`SDT.holds`; steps with arguments in bulk by :meth:`SDT.holds_pairs`) and runs C_a's
    part-by-part explanation of a refused step only when something reads it: such a node has
    ``explanation=None``, ``explained=False`` and a :class:`LazyCheck` as ``check``, which runs
    :meth:`SDT.check` on first use (on the scene as it is then: read it before the next sync).
    A search that reads few refusals (the failure resolver) saves most of its queries this way.
    """
    if explain not in ("all", "lazy"):
        raise ValueError(f"explain must be 'all' or 'lazy', not {explain!r}")
    box = sdt.scene(graph)
    names = list(actions) if actions is not None else sorted(sdt.actions)
    specs = [sdt.action(a) for a in names]
    seeds: list[str] = []
    for o in objects:
        for oid in sdt.resolve(o, box.graph_name):
            if oid not in seeds:
                seeds.append(oid)
    g = nx.MultiDiGraph(scene=box.graph_name)
    nodes = list(seeds)
    if include_related:
        nodes = _related(box, seeds)
    for oid in nodes:
        g.add_node(("object", oid), kind="object", type=box.types[oid], seed=oid in seeds)
    _relation_edges(box, g, nodes)
    lazy = explain == "lazy"
    name = box.graph_name
    for spec in specs:
        if spec.arity == 0:
            grounded: list[tuple[str | None, str | None]] = [(None, None)]
        elif spec.arity == 1:
            grounded = [(oid, None) for oid in nodes]
        else:
            grounded = [(oid, tid) for oid in nodes for tid in nodes if tid != oid]
        if lazy and spec.arity >= 1:  # one query filters the objects by the plain parts, then one ASK per survivor
            ok = sdt.holds_pairs(spec.name, grounded, graph=name)  # type: ignore[arg-type]
        for oid, tid in grounded:
            if lazy:
                holds = (oid, tid) in ok if spec.arity >= 1 else sdt.holds(spec.name, oid, tid, graph=name)
                if not holds:
                    if include_invalid and (invalid_pairs or tid is None):
                        _add_unexplained(g, spec, LazyCheck(sdt, spec.name, oid, tid, name), oid, tid)
                    continue
            r = sdt.check(spec.name, oid, tid, graph=name) if spec.arity else sdt.check(spec.name, graph=name)
            _add_step(g, spec, r, oid, tid, include_invalid and (invalid_pairs or tid is None))
    return g


class LazyCheck:
    """The :class:`~sdt_kg.conditions.CheckResult` of a step whose single ASK failed, computed on first use."""

    __slots__ = ("_sdt", "_args", "_result")
    valid = False

    def __init__(self, sdt: "SDTType", action: str, object_id: str | None, target_id: str | None, graph: str) -> None:
        self._sdt = sdt
        self._args = (action, object_id, target_id, graph)
        self._result = None

    def result(self):  # type: ignore[no-untyped-def]
        """The full check (part by part, with the explanation); computed once."""
        if self._result is None:
            action, o, t, graph = self._args
            self._result = self._sdt.check(action, o, t, graph=graph) if o is not None else self._sdt.check(action, graph=graph)
        return self._result

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self.result(), name)

    def __bool__(self) -> bool:
        return False

    def __eq__(self, other: object) -> bool:
        return self.result() == (other.result() if isinstance(other, LazyCheck) else other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"LazyCheck{self._args[:3]}" if self._result is None else repr(self._result)


def valid_steps(g: nx.MultiDiGraph) -> list[tuple[str, str | None, str | None]]:
    """A' as (action, object, target) triples, in a stable order."""
    out = [(d["action"], d["object"], d["target"]) for _, d in g.nodes(data=True) if d.get("kind") == "step" and d["valid"]]
    return sorted(out, key=lambda t: (t[0], t[1] or "", t[2] or ""))


def _related(box, seeds: list[str]) -> list[str]:  # type: ignore[no-untyped-def]
    """Seeds plus their containers, controllers/controlled, slice sources/pieces and same-type alternatives."""
    out = list(seeds)

    def add(oid: str) -> None:
        if oid in box.types and oid not in out:
            out.append(oid)

    for oid in seeds:
        for s, p, o in box.object_triples.get(oid, ()):
            if p in _OUT_LINKS:
                add(object_id_of(o))
        me = box.iri(oid)
        for other, ts in box.object_triples.items():  # inbound: who controls me, my pieces
            if other == oid:
                continue
            for s, p, o in ts:
                if o == me and p in _IN_LINKS:
                    add(other)
        t = box.types[oid]
        for other, ot in sorted(box.types.items()):
            if ot == t:
                add(other)
    return out


def _relation_edges(box, g: nx.MultiDiGraph, nodes: list[str]) -> None:  # type: ignore[no-untyped-def]
    present = set(nodes)
    for oid in nodes:
        for s, p, o in box.object_triples.get(oid, ()):
            for key, prop in RELATIONS.items():
                if p == prop:
                    other = object_id_of(o)
                    if other in present:
                        g.add_edge(("object", oid), ("object", other), key=key, relation=key)
    by_type: dict[str, list[str]] = {}
    for oid in nodes:
        by_type.setdefault(box.types[oid], []).append(oid)
    for ids in by_type.values():
        for a in ids:
            for b in ids:
                if a != b:
                    g.add_edge(("object", a), ("object", b), key="sameType", relation="sameType")


def _add_unexplained(g: nx.MultiDiGraph, spec, check: LazyCheck, oid, tid) -> None:  # type: ignore[no-untyped-def]
    node = ("step", spec.name, oid, tid)
    g.add_node(node, kind="step", action=spec.name, object=oid, target=tid, valid=False, check=check,
               explanation=None, explained=False, recovery=spec.kind == "RecoveryAction")
    if oid is None:
        g.add_node(("agent",), kind="agent")
        g.add_edge(("agent",), node, key="action", relation="action")
    else:
        g.add_edge(("object", oid), node, key="action", relation="action")
    if tid is not None:
        g.add_edge(("object", tid), node, key="target", relation="target")


def _add_step(g: nx.MultiDiGraph, spec, r, oid, tid, include_invalid: bool) -> None:  # type: ignore[no-untyped-def]
    if getattr(r, "no_op", False):  # valid but changes nothing (sdt:noOpWhen): never a recovery step
        return
    if not r.valid and not include_invalid:
        return
    node = ("step", spec.name, oid, tid)
    g.add_node(node, kind="step", action=spec.name, object=oid, target=tid, valid=r.valid, check=r,
               explanation=r.explanation, explained=True, recovery=spec.kind == "RecoveryAction")
    if oid is None:
        g.add_node(("agent",), kind="agent")
        g.add_edge(("agent",), node, key="action", relation="action")
    else:
        g.add_edge(("object", oid), node, key="action", relation="action")
    if tid is not None:
        g.add_edge(("object", tid), node, key="target", relation="target")
