"""The :class:`SDT`: ontology + inferred closure + scene ABoxes in one quad store.

>>> from sdt_kg import SDT
>>> sdt = SDT.load(reasoner="none")            # "hermit" (default) classifies with HermiT, cached
>>> md = {"objects": [
...   {"objectId": "Fridge|-02.10|+00.00|+01.07", "objectType": "Fridge", "openable": True, "isOpen": False,
...    "receptacle": True, "receptacleObjectIds": []},
...   {"objectId": "Apple|-00.47|+01.15|+00.48", "objectType": "Apple", "pickupable": True, "isPickedUp": True}]}
>>> sdt.load_scene(md, graph="demo")
>>> r = sdt.check("PutObject", "Apple", "Fridge")
>>> r.valid, r.explanation
(False, 'Fridge|-02.10|+00.00|+01.07 is closed; PutObject into it requires it open: OpenObject Fridge|-02.10|+00.00|+01.07 first')
>>> md["objects"][0]["isOpen"] = True
>>> _ = sdt.sync(md)
>>> bool(sdt.check("PutObject", "Apple|-00.47|+01.15|+00.48", "Fridge|-02.10|+00.00|+01.07"))
True
>>> sdt.select("SELECT ?d WHERE { sdt:Apple sdt:affords ?d } ORDER BY ?d")[0]["d"]
rdflib.term.URIRef('https://w3id.org/sdt-planner/ontology#Cleanable')
"""
from __future__ import annotations

import dataclasses

import itertools
import logging
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from rdflib import Graph, Literal, URIRef
from rdflib.namespace import RDF, RDFS
from rdflib.term import Node

from .abox import SceneABox, objects_of
from .conditions import ActionSpec, CheckResult, display, evaluate, load_actions
from .errors import SDTError, UnknownNameError
from .namespaces import INFERRED_GRAPH, SDT as SDT_NS, TBOX_GRAPH, local_name, scene_graph
from .reasoning import Closure, cache_dir, cached_closure, compute_closure, effective_reasoner, prune_cache, tbox_hash, touch, write_atomic
from .store import Store, Triple, open_store
from .transaction import settle
from .write_behind import WriteBehindStore

log = logging.getLogger("sdt_kg")

_SLICE_FORM = re.compile(r"^(?P<type>[A-Za-z]+)(?P<x>[+-]?\d+\.\d+)\|(?P<y>[+-]?\d+\.\d+)\|(?P<z>[+-]?\d+\.\d+)\|(?P<piece>[A-Za-z]+)-(?P<n>\d+)$")
_ASK_BODY = re.compile(r"^\s*ASK\s*(?:WHERE\s*)?\{(.*)\}\s*$", re.S | re.I)
MAX_CANDIDATES = 400  # type-name checks try at most this many (object, target) pairs


def default_ontology_dir() -> Path:
    """The ontology shipped with the package."""
    from ontology import ONTOLOGY_DIR

    return Path(ONTOLOGY_DIR)


def tbox_files(directory: Path) -> list[Path]:
    """The TBox Turtle files of an ontology directory (top level only; shapes are separate)."""
    files = sorted(p for p in Path(directory).glob("*.ttl") if p.is_file())
    if not files:
        raise SDTError(f"no Turtle (*.ttl) files in ontology directory {directory}")
    return files


@dataclass(frozen=True)
class SyncStats:
    """What a :meth:`SDT.sync` changed."""

    added: int
    removed: int


# How far a faucet's stream reaches: over the 120 vendored 5.0.0 scenes, a sink's faucet stands at most
# 0.52 m (x/z) from its SinkBasin, and the other faucets (bathtubs) at least 1.21 m from any SinkBasin.
FLOW_REACH_M = 0.85


class SDT:
    """A Semantic Digital Twin: one store holding the TBox, its closure and scene ABoxes."""

    def __init__(self, store: Store, tbox: Graph | None, closure: Closure, ontology_dir: Path | None, reasoner: str,
                 *, snapshot: bytes | None = None) -> None:
        """``tbox`` may be None when ``snapshot`` (N-Quads of the TBox and closure graphs) is given."""
        if tbox is None and snapshot is None:
            raise SDTError("SDT needs the TBox graph or a TBox snapshot")
        # an embedded in-memory store writes a sync's changes when a query can see them (see write_behind)
        self.store: Store = WriteBehindStore(store) if store.private and store.in_memory else store
        self._tbox = tbox
        self.closure = closure
        self.ontology_dir = ontology_dir
        self.reasoner = reasoner
        self._scenes: dict[str, SceneABox] = {}
        self.default_graph: str | None = None
        self._warned_types: set[str] = set()
        #: sdt:ActionPolicy individuals (local names) included in C_a; none = the raw ai2thor 5.x world
        self.policies: frozenset[str] = frozenset()
        #: hash of the ontology files and reasoner (set by load, reload_tbox): what TBox-level caches are keyed by
        self.tbox_key: str | None = None
        self._install_tbox(snapshot)

    @property
    def tbox(self) -> Graph:
        """The asserted TBox as an rdflib ``Graph`` (read back from the store on first use after a cached load)."""
        if self._tbox is None:
            self._tbox = self.store.graph(TBOX_GRAPH)
        return self._tbox

    @tbox.setter
    def tbox(self, graph: Graph) -> None:
        self._tbox = graph

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        backend: str | Store | None = None,
        reasoner: str = "hermit",
        ontology_dir: str | Path | None = None,
        *,
        extra_turtle: Iterable[str | Path] = (),
        use_cache: bool = True,
    ) -> "SDT":
        """Load the ontology (``ontology_dir``, default: the packaged one) into a backend and reason.

        ``backend``: ``"oxigraph"`` (default), ``"rdflib"``, ``"oxigraph:/dir"`` or a :class:`Store`.
        ``reasoner``: ``"hermit"`` (falls back to ``"owlrl"`` without Java), ``"owlrl"`` or ``"none"``.
        ``extra_turtle``: further Turtle files or texts added to the TBox (e.g. a test fixture).
        """
        directory = Path(ontology_dir) if ontology_dir is not None else default_ontology_dir()
        settle(directory)  # an interrupted ontology edit is rolled forward or back before reading
        files = tbox_files(directory)
        extra = [_extra_text(e) for e in extra_turtle]
        content = _tbox_content(files, extra)
        store = open_store(backend)
        if use_cache:  # warm start: the closure and a native N-Quads snapshot, no Turtle parsing
            closure = cached_closure(content, reasoner)
            snapshot = _read_snapshot(content, reasoner) if closure is not None else None
            if closure is not None and snapshot is not None:
                try:
                    sdt = cls(store, None, closure, directory, reasoner, snapshot=snapshot)
                except (SDTError, SyntaxError, ValueError, OSError) as exc:  # a damaged snapshot: rebuild it
                    log.warning("TBox snapshot unusable (%s); re-reading the Turtle files", exc)
                else:
                    log.info("SDT loaded from the TBox snapshot (closure by %s, cached)", closure.reasoner)
                    sdt.tbox_key = tbox_hash(content, closure.reasoner)
                    return sdt
        tbox = _parse_tbox(files, extra)
        closure = compute_closure(tbox, reasoner, use_cache=use_cache, content=content)
        log.info("SDT loaded: %d TBox triples from %s, closure by %s%s", len(tbox), directory,
                 closure.reasoner, " (cached)" if closure.from_cache else "")
        sdt = cls(store, tbox, closure, directory, reasoner)
        sdt.tbox_key = tbox_hash(content, closure.reasoner)
        if use_cache:
            _write_snapshot(content, reasoner, tbox, closure)
        return sdt

    def _install_tbox(self, snapshot: bytes | None = None) -> None:
        self._box_templates: dict[str, tuple[str | None, SceneABox]] = {}  # graph → (tbox_key, its last load): built with the old types
        self.store.clear(TBOX_GRAPH)
        self.store.clear(INFERRED_GRAPH)
        if snapshot is not None:
            self.store.load_nquads(snapshot)
        else:
            self.store.add(TBOX_GRAPH, self.tbox)
            self.store.add(INFERRED_GRAPH, self.closure.triples())
        self.actions: dict[str, ActionSpec] = load_actions(self.store)
        _, rows = self.store.select(f"SELECT ?c ?t WHERE {{ GRAPH <{TBOX_GRAPH}> {{ ?c sdt:thorType ?t }} }}")
        self._class_by_type = {str(t): URIRef(c) for c, t in rows}
        subs = self.closure.subclasses()
        self._object_classes = frozenset(subs.get(SDT_NS.ThorObject, set())
                                         | (subs.get(SDT_NS.ObjectCategory, set()) - {SDT_NS.ObjectCategory}))
        self._types: dict[str, frozenset[URIRef]] = {}
        self._labels: dict[str, URIRef] | None = None

    def reload_tbox(self, use_cache: bool = True) -> None:
        """Re-read the ontology directory (after an edit), re-reason, and re-type every scene."""
        if self.ontology_dir is None:
            raise SDTError("this SDT was not loaded from an ontology directory")
        settle(self.ontology_dir)  # an interrupted ontology edit is rolled forward or back before reading
        files = tbox_files(self.ontology_dir)
        content = _tbox_content(files, [])
        self.tbox = _parse_tbox(files, [])
        self.closure = compute_closure(self.tbox, self.reasoner, use_cache=use_cache, content=content)
        self.tbox_key = tbox_hash(content, self.closure.reasoner)
        self._install_tbox()
        for name, box in self._scenes.items():
            added, removed = box.retype()
            self.store.remove(scene_graph(name), removed)
            self.store.add(scene_graph(name), added)

    def types_of(self, object_type: str) -> frozenset[URIRef]:
        """``rdf:type`` values of an instance of ``object_type``: its class and every named superclass."""
        hit = self._types.get(object_type)
        if hit is not None:
            return hit
        c = self._class_by_type.get(object_type) or SDT_NS[object_type]
        sups = self.closure.superclasses.get(c)
        if sups is None:
            if object_type not in self._warned_types:  # the world has a type the SDT does not know
                self._warned_types.add(object_type)
                log.warning("object type %r is not in the ontology; its instances are typed sdt:ThorObject only",
                            object_type)
            return frozenset({c, SDT_NS.ThorObject})
        # object classes only: the ThorObject hierarchy and the categories the C_a templates test
        # (`?target a sdt:MustBeOpenToPlaceReceptacle`), never the grouping class sdt:ObjectCategory itself
        out = self._types[object_type] = frozenset(x for x in sups if x in self._object_classes)
        return out

    # ------------------------------------------------------------------ scenes
    def load_scene(self, metadata: Mapping[str, Any], graph: str | None = None) -> None:
        """Build a scene ABox from ai2thor metadata into the named graph ``graph`` (replacing it).

        ``graph`` defaults to ``metadata["sceneName"]`` (``FloorPlan1_physics`` → ``FloorPlan1``).
        The scene becomes the default for :meth:`check`, :meth:`sync` and friends.
        """
        name = graph or _scene_name(metadata)
        box = self._loaded_box(name, metadata)
        box.derived = self._flow_relations(box, metadata)
        now = box.all_triples()
        old = self._scenes.get(name)
        # what the store's graph holds, where nobody else writes to it (sync keeps the two equal)
        before = old.all_triples() if old is not None and self.store.private else None
        g = scene_graph(name)
        if before is not None and len(before ^ now) < len(now) // 2:
            # mostly the same scene (the next annotation of a trajectory): write the difference, not every triple
            if isinstance(self.store, WriteBehindStore):  # the kept triples are other objects of equal value:
                self.store.flush(graph=g)  # what waits for the old ones is written before they are forgotten
            self._write_scene(g, now - before, before - now)
        else:
            self.store.clear(g)
            self._write_scene(g, now, ())
        self._scenes[name] = box
        self.default_graph = name

    def _loaded_box(self, name: str, metadata: Mapping[str, Any]) -> SceneABox:
        """The ABox of ``metadata`` as a fresh build would make it, built as a delta from the last one loaded
        into ``name`` when that listed the same objects in the same order (the next episode of a trajectory):
        then only the objects that differ are rebuilt. The last load is kept as it was, apart from the syncs."""
        ids = [o.get("objectId") for o in objects_of(metadata)]
        last = self._box_templates.get(name)
        if last is None or last[0] != self.tbox_key or last[1].object_ids() != ids:
            last = self._box_templates[name] = (self.tbox_key, SceneABox(name, self.types_of))
        try:
            last[1].delta(metadata)  # the kept load becomes this one; the scene gets its own copy to sync
        except Exception:
            del self._box_templates[name]  # a refused load (a duplicate objectId) leaves no half-built template
            raise
        return last[1].copy()

    def _flow_relations(self, box: SceneABox, metadata: Mapping[str, Any]) -> set[tuple[Node, Node, Node]]:
        """``faucet sdt:flowsInto basin`` for the rules whose activator flows into their place.

        The metadata has no such link, so each activator instance (a Faucet, a ShowerHead) is linked
        to the nearest instance of the rule's place (x/z distance), as ALFRED picks the basin
        closest to the faucet; fixtures do not move, so this is computed once per scene.
        """
        pairs = self.select("SELECT DISTINCT ?act ?place WHERE { ?r sdt:activatorRelation sdt:flowsInto ; "
                            "sdt:activatedBy ?act ; sdt:placedIn ?place }")
        objs = [o for o in metadata.get("objects", []) if isinstance(o.get("position"), Mapping)]
        out: set[tuple[Node, Node, Node]] = set()
        for row in pairs:
            act, place = str(row["act"]).rsplit("#", 1)[-1], str(row["place"]).rsplit("#", 1)[-1]
            places = [o for o in objs if o["objectType"] == place]
            for a in (o for o in objs if o["objectType"] == act):
                if not places:
                    break
                pa = a["position"]
                dist = lambda o: math.hypot(o["position"]["x"] - pa["x"], o["position"]["z"] - pa["z"])  # noqa: E731
                near = min(places, key=lambda o: (dist(o), o["objectId"]))
                if dist(near) <= FLOW_REACH_M:  # a bathtub's faucet does not pour into the sink across the room
                    out.add((box.iri(a["objectId"]), SDT_NS.flowsInto, box.iri(near["objectId"])))
        return out

    def sync(self, metadata: Mapping[str, Any], graph: str | None = None) -> SyncStats:
        """Delta-update a scene to new metadata: only triples of changed fields are added/removed."""
        name = self._graph(graph, allow_new=True)
        box = self._scenes.get(name)
        if box is None:
            self.load_scene(metadata, name)
            return SyncStats(len(self._scenes[name].all_triples()), 0)
        added, removed = box.delta(metadata)
        self._write_scene(scene_graph(name), added, removed)
        return SyncStats(len(added), len(removed))

    def _write_scene(self, g: URIRef, added: set[Triple], removed: set[Triple]) -> None:
        """A scene graph's change: deferred until a query can see it where the store writes behind, else now."""
        if isinstance(self.store, WriteBehindStore):
            self.store.defer(g, added, removed)
            return
        if removed:
            self.store.remove(g, removed)
        if added:
            self.store.add(g, added)

    def write_immediately(self) -> Store:
        """Write every scene change to the store as it happens from now on, and return the store that holds them
        (for a caller, such as the SPARQL service, that queries the backend directly)."""
        if isinstance(self.store, WriteBehindStore):
            self.store = self.store.settled()
        return self.store

    def drop_scene(self, graph: str) -> None:
        """Remove a scene graph."""
        self.store.clear(scene_graph(graph))
        self._scenes.pop(graph, None)
        self._box_templates.pop(graph, None)  # a request's private graph leaves nothing behind
        if self.default_graph == graph:
            self.default_graph = next(iter(self._scenes), None)

    def scenes(self) -> list[str]:
        """Names of the loaded scene graphs."""
        return list(self._scenes)

    def scene(self, graph: str | None = None) -> SceneABox:
        """The :class:`SceneABox` of a loaded scene."""
        return self._scenes[self._graph(graph)]

    def _graph(self, graph: str | None, allow_new: bool = False) -> str:
        if graph is None:
            if self.default_graph is None:
                raise SDTError("no scene loaded: call SDT.load_scene(metadata) first")
            return self.default_graph
        if graph not in self._scenes and not allow_new:
            raise UnknownNameError("scene graph", graph, self._scenes)
        return graph

    def objects(self, graph: str | None = None) -> list[str]:
        """objectIds of a scene."""
        return sorted(self.scene(graph).types)

    def object_type(self, object_id: str, graph: str | None = None) -> str:
        """objectType of an objectId."""
        box = self.scene(graph)
        if object_id not in box.types:
            raise UnknownNameError("object", object_id, box.types, f" in scene {box.graph_name}")
        return box.types[object_id]

    # ------------------------------------------------------------------ SPARQL
    def select(self, query: str, bindings: Mapping[str, Node] | None = None) -> list[dict[str, Any]]:
        """SELECT over all graphs; rows are dicts of Python values (IRIs stay ``URIRef``, unbound is ``None``)."""
        names, rows = self.store.select(query, bindings)
        return [{n: _py(v) for n, v in zip(names, r)} for r in rows]

    def select_terms(self, query: str, bindings: Mapping[str, Node] | None = None) -> tuple[list[str], list[tuple[Node | None, ...]]]:
        """SELECT returning (variables, rows of rdflib terms), e.g. for SPARQL result serializers."""
        return self.store.select(query, bindings)

    def ask(self, query: str, bindings: Mapping[str, Node] | None = None) -> bool:
        """ASK over all graphs."""
        return self.store.ask(query, bindings)

    def construct(self, query: str, bindings: Mapping[str, Node] | None = None) -> Graph:
        """CONSTRUCT/DESCRIBE over all graphs, as an rdflib ``Graph``."""
        return self.store.construct(query, bindings)

    # ------------------------------------------------------------------ C_a
    def action(self, name: str) -> ActionSpec:
        """The ontology's definition of an action; unknown names raise with close matches."""
        spec = self.actions.get(name)
        if spec is None:
            raise UnknownNameError("action", name, self.actions, f"; valid actions: {', '.join(sorted(self.actions))}")
        return spec

    def resolve(self, name: str, graph: str | None = None) -> list[str]:
        """objectIds meant by ``name``: an objectId, the paper's slice form, or a type name/label/synonym.

        Instances of a type are ordered by distance when metadata has it, then by id.
        """
        box = self.scene(graph)
        if name in box.types:
            return [name]
        m = _SLICE_FORM.match(name)
        if m:
            oid = f"{m['type']}|{m['x']}|{m['y']}|{m['z']}|{m['piece']}_{m['n']}"
            if oid in box.types:
                return [oid]
        t = self._type_name(name)
        if t is not None:
            ids = [i for i, ty in box.types.items() if ty == t]
            if ids:
                return sorted(ids, key=lambda i: (_distance(box, i), i))
            raise UnknownNameError("object", name, sorted(set(box.types.values())),
                                   f": the ontology knows the type {t} but scene {box.graph_name} has no instance of it")
        raise UnknownNameError("object", name, sorted(set(box.types.values())) + list(box.types),
                               f" in scene {box.graph_name} (neither an objectId nor an object type)")

    def _type_name(self, name: str) -> str | None:
        if name in self._class_by_type:
            return name
        low = name.strip().lower()
        for t in self._class_by_type:
            if t.lower() == low:
                return t
        c = self.label_index().get(low)
        if c is not None:
            for t, cc in self._class_by_type.items():
                if cc == c:
                    return t
        return None

    def check(
        self,
        action: str,
        object: str | None = None,
        target: str | None = None,
        graph: str | None = None,
    ) -> CheckResult:
        """C_a: whether ``action`` may run on ``object`` (and ``target``) in the scene's current state.

        ``object``/``target`` may be objectIds or type names; with a type, every instance
        is tried and the first valid grounding is returned (else the first one's
        explanation). Unknown names raise :class:`~sdt_kg.errors.UnknownNameError`.
        """
        spec = self.action(action)
        name = self._graph(graph)
        box = self._scenes[name]
        if spec.arity >= 1 and object is None:
            raise SDTError(f"{action} takes {spec.arity} object argument(s); none given")
        if spec.arity >= 2 and target is None:
            raise SDTError(f"{action} needs a target (e.g. PutObject <held object> <receptacle>); none given")
        if spec.arity < 2 and target not in (None, 0, "0", ""):
            raise SDTError(f"{action} takes {spec.arity} object argument(s); got a target {target!r}")
        # fast path: exact objectIds, no resolution
        objs = [object] if object in box.types else (self.resolve(object, name) if spec.arity >= 1 and object else [None])
        tgts = [target] if target in box.types else (self.resolve(target, name) if spec.arity >= 2 else [None])
        if len(objs) > 1 and spec.arity >= 1:  # prefer the held instance (PutObject) and loose ones
            held = set(box.held())
            objs.sort(key=lambda i: i not in held)
        first: CheckResult | None = None
        tried = 0
        for o, t in itertools.islice(itertools.product(objs, tgts), MAX_CANDIDATES):
            if o is not None and o == t:
                continue
            tried += 1
            r = self._check_ids(spec, box, o, t)
            if r.valid:
                return r if tried == 1 else _with_tried(r, tried)
            first = first or r
        if first is None:
            raise SDTError(f"{action}: object and target resolve to the same instance {object!r}")
        if tried > 1:
            first = _with_tried(first, tried, f" (and none of the other {tried - 1} groundings of "
                                              f"{_args(object, target)} is valid)")
        return first

    def _check_ids(self, spec: ActionSpec, box: SceneABox, o: str | None, t: str | None) -> CheckResult:
        bindings: dict[str, Node] = {"agent": box.agent_uri}
        if o is not None:
            bindings["object"] = box.iri(o)
        if t is not None:
            bindings["target"] = box.iri(t)
        held = box.held()
        context = {
            "action": spec.name,
            "object": o or "",
            "target": t or "",
            "agent": "the agent",
            "held": ", ".join(held) if held else "nothing",
            "object_type": box.types.get(o, "") if o else "",
            "target_type": box.types.get(t, "") if t else "",
        }
        return evaluate(self.store, spec, bindings, context, o, t, self.policies)

    def holds(self, action: str, object_id: str | None = None, target_id: str | None = None,
              graph: str | None = None) -> bool:
        """C_a's verdict alone: the action's single compiled ASK on exact objectIds, no explanation.

        For searches that drop refused steps (the ActionSearch Graph's pair steps); :meth:`check`
        gives the explanation and the failing parts.
        """
        spec = self.action(action)
        box = self._scenes[self._graph(graph)]
        bindings: dict[str, Node] = {"agent": box.agent_uri}
        if object_id is not None:
            bindings["object"] = box.iri(object_id)
        if target_id is not None:
            bindings["target"] = box.iri(target_id)
        return self.store.ask(spec.combined_with(self.policies), bindings)

    def holds_pairs(self, action: str, pairs: Iterable[tuple[str, str | None]],
                    graph: str | None = None) -> set[tuple[str, str | None]]:
        """The (object, target) pairs for which C_a holds: :meth:`holds` for many pairs, in few queries.

        The parts of the conjunction that are plain patterns (no EXISTS) are asked once for all
        pairs, joined with a VALUES table (for a plain pattern that is the same as substituting the
        values); only the pairs that pass them get the exact per-pair :meth:`holds`. A target of
        None (a one-argument action) is UNDEF in the table, as it is unbound in :meth:`holds`.
        """
        spec = self.action(action)
        box = self._scenes[self._graph(graph)]
        pairs = list(dict.fromkeys(pairs))
        plain = [p.ask for p in spec.parts_with(self.policies) if "EXISTS" not in p.ask.upper()]
        bodies = [_ASK_BODY.match(a) for a in plain]
        if len(pairs) > 1 and bodies and all(bodies):
            by_iri = {(box.iri(o), box.iri(t) if t is not None else None): (o, t) for o, t in pairs}
            agent = box.agent_uri.n3()
            rows = " ".join(f"({agent} {oi.n3()} {ti.n3() if ti is not None else 'UNDEF'})" for oi, ti in by_iri)
            q = ("SELECT DISTINCT ?object ?target WHERE { VALUES (?agent ?object ?target) { " + rows + " } "
                 + " ".join("{ " + b.group(1) + " }" for b in bodies if b) + " }")
            _, res = self.store.select(q)
            pairs = [by_iri[(r[0], r[1])] for r in res if (r[0], r[1]) in by_iri]
        return {(o, t) for o, t in pairs if self.holds(action, o, t, graph)}

    def action_search_graph(self, objects: Sequence[str], actions: Sequence[str] | None = None,
                            graph: str | None = None, **options: Any):  # type: ignore[no-untyped-def]
        """The ActionSearch Graph over ``objects`` (see :mod:`sdt_kg.action_graph` for ``options``)."""
        from .action_graph import action_search_graph

        return action_search_graph(self, objects, actions, graph=graph, **options)

    # ------------------------------------------------------------------ TBox helpers
    def class_iri(self, type_name: str) -> URIRef:
        """IRI of an object type (type name, label or synonym); unknown → error with close matches."""
        t = self._type_name(type_name)
        if t is None:
            raise UnknownNameError("object type", type_name, self._class_by_type)
        return self._class_by_type[t]

    def affordances(self, type_name: str) -> list[str]:
        """Dispositions of a type (inferred), as local names: ``affordances("Mug")`` → ``["Breakable", ...]``."""
        c = self.class_iri(type_name)
        return sorted(local_name(d) for d in self.closure.affords.get(c, ()))

    def receptacles_for(self, type_name: str) -> list[str]:
        """Receptacle types that accept a type (inferred ``sdt:accepts``)."""
        c = self.class_iri(type_name)
        return sorted(local_name(r) for r, ts in self.closure.accepts.items() if c in ts and r in self._class_by_type.values())

    def rules_producing(self, state: str) -> list[dict[str, Any]]:
        """Rules whose ``sdt:producesState`` is ``state`` (local name, label or synonym), with their annotations."""
        s = SDT_NS[state]
        if (s, RDF.type, SDT_NS.ObjectState) not in self.tbox:
            s = self.label_index().get(state.lower(), s)
            if (s, RDF.type, SDT_NS.ObjectState) not in self.tbox:
                states = [local_name(x) for x in self.tbox.subjects(RDF.type, SDT_NS.ObjectState)]
                raise UnknownNameError("state", state, states)
        out = []
        for rule in sorted(self.tbox.subjects(SDT_NS.producesState, s)):
            d: dict[str, Any] = {"rule": local_name(rule)}
            for p, o in self.tbox.predicate_objects(rule):
                if str(p).startswith(str(SDT_NS)):
                    key = local_name(p)
                    val = local_name(o) if isinstance(o, URIRef) else o.toPython()
                    d.setdefault(key, [])
                    d[key].append(val)
                elif p == RDFS.comment:
                    d["comment"] = str(o)
            for k, v in list(d.items()):
                if isinstance(v, list):
                    d[k] = sorted(v, key=str) if len(v) > 1 else v[0]
            out.append(d)
        return out

    def label_index(self) -> dict[str, URIRef]:
        """Lower-case word → class or state IRI, from ``rdfs:label`` and ``skos:altLabel``."""
        if self._labels is None:
            idx: dict[str, URIRef] = {}
            _, rows = self.store.select(
                f"SELECT DISTINCT ?s ?p ?o ?k WHERE {{ GRAPH <{TBOX_GRAPH}> {{ ?s ?p ?o VALUES ?p {{ rdfs:label skos:altLabel }} "
                "FILTER(isIRI(?s) && isLiteral(?o)) OPTIONAL { ?s a ?k FILTER(?k IN (owl:Class, sdt:ObjectState)) } } }")
            # later wins: labels over synonyms, then classes and states over other labelled things (a property)
            rows = sorted(rows, key=lambda r: (r[1] == RDFS.label, r[3] is not None, str(r[0]), str(r[2])))
            for s, _p, o, _k in rows:
                idx[str(o).lower()] = URIRef(s)
            for t, c in self._class_by_type.items():
                idx.setdefault(t.lower(), c)
            self._labels = idx
        return self._labels

    @property
    def edits(self):  # type: ignore[no-untyped-def]
        """Validated, atomic ontology edits on this SDT's ontology directory (reloads the SDT after each)."""
        from .edits import OntologyEditor

        if self.ontology_dir is None:
            raise SDTError("this SDT was not loaded from an ontology directory")
        return OntologyEditor(self.ontology_dir, sdt=self)


# ---------------------------------------------------------------------- helpers


#: bump when the snapshot's content changes (invalidates cached snapshots)
SNAPSHOT_VERSION = "1"


def _extra_text(e: str | Path) -> str:
    """An extra TBox given as a ``.ttl`` path or as Turtle text."""
    if isinstance(e, Path) or (isinstance(e, str) and e.endswith(".ttl") and "\n" not in e):
        return Path(e).read_text(encoding="utf-8")
    return str(e)


def _tbox_content(files: Sequence[Path], extra: Sequence[str]) -> bytes:
    """The bytes the caches are keyed by: every file's name and content, then the extra texts."""
    content = bytearray()
    for f in files:
        content += f.name.encode() + b"\0" + f.read_bytes() + b"\0"
    for text in extra:
        content += b"extra\0" + text.encode() + b"\0"
    return bytes(content)


def _parse_tbox(files: Sequence[Path], extra: Sequence[str]) -> Graph:
    g = Graph()
    for f in files:
        try:
            g.parse(data=f.read_bytes().decode("utf-8"), format="turtle")
        except Exception as exc:
            raise SDTError(f"cannot parse ontology file {f.name}: {exc}") from exc
    for text in extra:
        try:
            g.parse(data=text, format="turtle")
        except Exception as exc:
            raise SDTError(f"cannot parse extra Turtle: {exc}") from exc
    return g


def _snapshot_path(content: bytes, reasoner: str) -> Path:
    key = tbox_hash(b"snapshot-v" + SNAPSHOT_VERSION.encode() + b"\0" + content, effective_reasoner(reasoner))
    return cache_dir() / f"tbox-{key}.nq"


def _read_snapshot(content: bytes, reasoner: str) -> bytes | None:
    path = _snapshot_path(content, reasoner)
    try:
        data = path.read_bytes()
    except OSError:
        return None
    touch(path)
    return data


def _write_snapshot(content: bytes, reasoner: str, tbox: Graph, closure: Closure) -> None:
    """The TBox and inferred graphs as N-Quads, which pyoxigraph loads natively (no rdflib parse)."""
    from .store import OxigraphStore

    path = _snapshot_path(content, reasoner)
    try:
        tmp = OxigraphStore()
        tmp.add(TBOX_GRAPH, tbox)
        tmp.add(INFERRED_GRAPH, closure.triples())
        write_atomic(path, tmp.store.dump(format=tmp._ox.RdfFormat.N_QUADS))
        prune_cache(path.parent, "tbox-*.nq")
    except OSError as exc:  # a read-only cache must not break loading
        log.warning("cannot write the TBox snapshot %s: %s", path, exc)


def _scene_name(metadata: Mapping[str, Any]) -> str:
    objects_of(metadata)  # validates the shape before anything is written
    name = metadata.get("sceneName") if isinstance(metadata, Mapping) else None
    if not name:
        return "scene"
    return re.sub(r"_physics$", "", str(name))


def _distance(box: SceneABox, oid: str) -> float:
    for _, p, o in box.object_triples.get(oid, ()):
        if p == SDT_NS.distance:
            return float(o.toPython())
    return float("inf")


def _py(v: Node | None) -> Any:
    if v is None:
        return None
    if isinstance(v, Literal):
        return v.toPython()
    return v


def _args(o: str | None, t: str | None) -> str:
    return f"{o} {t}" if t else str(o)


def _with_tried(r: CheckResult, tried: int, suffix: str = "") -> CheckResult:
    return dataclasses.replace(r, explanation=r.explanation + suffix, candidates_tried=tried)


__all__ = ["SDT", "SyncStats", "CheckResult", "display"]
