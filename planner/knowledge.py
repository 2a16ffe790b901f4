"""What the planner reads from the SDT: the TBox (cached) and a snapshot of the scene ABox.

Every planner stage asks the SDT through this module only, with plain SPARQL over the
vocabulary of ``docs/ARCHITECTURE.md``; no stage knows an object type by name.

* :class:`Knowledge` — TBox facts (labels, dispositions, receptacle compatibility,
  interaction and slicing rules, state semantics, actions), read once per SDT.
* :class:`SceneState` — the ABox as plain objects (types, states, containment,
  visibility, the held object), re-read after every sync.

Both work with anything that has ``select(query) -> rows`` (the real ``sdt_kg.SDT``
or a test fake), where a row is a ``{var: value}`` dict or a tuple.
"""
from __future__ import annotations

import functools
import itertools
import json

import math
import operator
import re
import weakref
from dataclasses import dataclass, field
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any, Iterable, Protocol, Sequence

from sdt_kg.namespaces import object_id_of, scene_graph

if TYPE_CHECKING:
    from planner.goal.scene import SceneTypes

SDT_NS = "https://w3id.org/sdt-planner/ontology#"


class SelectsSPARQL(Protocol):
    def select(self, query: str) -> Any: ...


def local(value: Any) -> str:
    """``<https://…ontology#Apple>`` or ``sdt:Apple`` → ``Apple``; other values as strings.

    >>> local("https://w3id.org/sdt-planner/ontology#Apple"), local("Fridge")
    ('Apple', 'Fridge')
    """
    return _local(str(value))


@functools.lru_cache(maxsize=65536)  # the same few hundred IRIs are split on every scene read
def _local(text: str) -> str:
    s = text.strip("<>")
    if s.startswith(SDT_NS):
        return s[len(SDT_NS):]
    if "#" in s:
        return s.rsplit("#", 1)[-1]
    return s


def pyvalue(value: Any) -> Any:
    """An rdflib/oxigraph term or plain value → bool/float/int/str (None stays None)."""
    if value is None:
        return None
    if isinstance(value, (bool, int, float)):
        return value
    to_py = getattr(value, "toPython", None)
    if to_py is not None:
        v = to_py()
        return str(v) if not isinstance(v, (bool, int, float, str)) else v
    s = str(value)
    if s in ("true", "false"):
        return s == "true"
    return s


def rows(sdt: SelectsSPARQL, query: str) -> list[dict[str, Any]]:
    """Run a SELECT and return ``[{var: value}]`` whatever row shape the SDT uses."""
    res = sdt.select(query)
    if isinstance(res, tuple) and len(res) == 2 and isinstance(res[0], list):  # (vars, tuples) store shape
        names, data = res
        return [{n: r[i] for i, n in enumerate(names)} for r in data]
    out = []
    for r in res:
        if isinstance(r, dict):
            out.append({k.lstrip("?"): v for k, v in r.items()})
        else:
            out.append(dict(r.asdict()) if hasattr(r, "asdict") else dict(enumerate(r)))
    return out


def _literal(text: str) -> Any:
    """A literal's lexical form → bool / float / str (the ABox uses xsd:boolean, xsd:double, strings)."""
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def _truthy(v: Any) -> bool:
    v = pyvalue(v)
    return v is True or str(v).lower() in ("true", "1")


# ---------------------------------------------------------------------------------- TBox


@dataclass(frozen=True)
class Rule:
    """One contextual interaction rule (or slicing rule) read from the ontology."""

    name: str
    kind: str  # local name of the rule's class, e.g. "InteractionRule", "SlicingRule"
    produces: tuple[str, ...] = ()
    applies_to: tuple[str, ...] = ()  # disposition classes
    placed_in: tuple[str, ...] = ()  # container classes the object must be in/on
    activated_by: tuple[str, ...] = ()  # classes switched on to make the rule act
    activator_relation: str | None = None  # "self", "controls", "flowsInto"
    requires_closed: bool = False
    tools: tuple[str, ...] = ()  # classes held while acting (sdt:usesTool)
    priority: float = 0.0
    comment: str = ""
    container_placed_in: tuple[str, ...] = ()  # where the container itself must stand (a Pot on a StoveBurner)
    performed_by: str | None = None  # the action through which a tool rule acts (sdt:performedBy)

    def text(self) -> str:
        """A one-line description for a proposer's context."""
        parts = [f"{self.name}: produces {', '.join(self.produces) or '-'}"]
        if self.applies_to:
            parts.append(f"for {', '.join(self.applies_to)} objects")
        if self.placed_in:
            parts.append(f"when placed in {' or '.join(self.placed_in)}")
        if self.activated_by:
            rel = f" ({self.activator_relation})" if self.activator_relation else ""
            parts.append(f"while {' or '.join(self.activated_by)}{rel} is on")
        if self.container_placed_in:
            parts.append(f"with that container on a {' or '.join(self.container_placed_in)}")
        if self.requires_closed:
            parts.append("with the container closed")
        if self.tools:
            parts.append(f"holding {' or '.join(self.tools)}")
        s = ", ".join(parts)
        return f"{s}. {self.comment}".strip() if self.comment else s


@dataclass(frozen=True)
class Label:
    phrase: str  # lower-case words
    kind: str  # "class" | "state"
    name: str  # local name of the class or state
    preferred: bool  # rdfs:label (True) or skos:altLabel (False)


@dataclass(frozen=True)
class StateSemantics:
    name: str
    prop: str  # ABox property local name, e.g. "temperature"
    value: Any  # literal value, e.g. "Cold" or True


@dataclass(frozen=True)
class ActionInfo:
    name: str
    arity: int
    recovery: bool
    call_arguments: dict[str, Any] = field(default_factory=dict)  # sdt:thorCallArguments


class Knowledge:
    """TBox facts of one SDT, read once with a handful of SELECTs and cached.

    >>> from planner.knowledge import Knowledge
    >>> class Fake:
    ...     def select(self, q):
    ...         return [{"c": "https://w3id.org/sdt-planner/ontology#Fridge", "d": "https://w3id.org/sdt-planner/ontology#Receptacle"}] if "affords" in q else []
    >>> Knowledge(Fake()).affords("Fridge")
    frozenset({'Receptacle'})
    """

    _cache: "weakref.WeakKeyDictionary[Any, Knowledge]" = weakref.WeakKeyDictionary()

    def __init__(self, sdt: SelectsSPARQL) -> None:
        self.sdt = sdt
        self._affords: dict[str, set[str]] | None = None
        self._supers: dict[str, set[str]] | None = None
        self._accepts: dict[str, set[str]] | None = None
        self._rules: list[Rule] | None = None
        self._labels: list[Label] | None = None
        self._states: dict[str, StateSemantics] | None = None
        self._slices: dict[str, str] | None = None
        self._actions: dict[str, ActionInfo] | None = None
        self._classes: dict[str, str] | None = None
        self._recovery: Any = None
        self._navigation: tuple[str | None] | None = None
        self._action_effects: dict[str, frozenset[tuple[str, str, Any]]] = {}

    @classmethod
    def of(cls, sdt: SelectsSPARQL) -> "Knowledge":
        """The cached Knowledge of ``sdt`` (built on first use)."""
        try:
            k = cls._cache.get(sdt)
        except TypeError:  # unhashable/non-weakrefable fake
            return cls(sdt)
        if k is None:
            k = cls(sdt)
            try:
                cls._cache[sdt] = k
            except TypeError:
                pass
        return k

    @classmethod
    def invalidate(cls, sdt: SelectsSPARQL) -> None:
        """Forget the cache of ``sdt`` (after an ontology edit)."""
        try:
            cls._cache.pop(sdt, None)
        except TypeError:
            pass

    # -- object classes ----------------------------------------------------------------
    def classes(self) -> dict[str, str]:
        """Object class local name → its rdfs:comment (every class with an ``sdt:thorType``)."""
        if self._classes is None:
            self._classes = {}
            for r in rows(self.sdt, "SELECT ?c ?comment WHERE { ?c sdt:thorType ?t . OPTIONAL { ?c rdfs:comment ?comment } }"):
                self._classes.setdefault(local(r["c"]), str(pyvalue(r.get("comment")) or ""))
        return self._classes

    def affords(self, cls: str) -> frozenset[str]:
        """Dispositions of a class (``sdt:affords`` shortcuts of the inferred closure)."""
        if self._affords is None:
            self._affords = {}
            for r in rows(self.sdt, "SELECT ?c ?d WHERE { ?c sdt:affords ?d }"):
                self._affords.setdefault(local(r["c"]), set()).add(local(r["d"]))
        return frozenset(self._affords.get(cls, ()))

    def supers(self, cls: str) -> frozenset[str]:
        """Named superclasses of a class (the closure), without the class itself."""
        if self._supers is None:
            self._supers = {}
            q = "SELECT ?c ?s WHERE { ?c sdt:thorType ?t . ?c rdfs:subClassOf ?s . FILTER(isIRI(?s)) }"
            for r in rows(self.sdt, q):
                c, s = local(r["c"]), local(r["s"])
                if c != s:
                    self._supers.setdefault(c, set()).add(s)
        return frozenset(self._supers.get(cls, ()))

    def is_a(self, cls: str, marker: str) -> bool:
        """``cls ⊑ marker`` (e.g. ``is_a("Fridge", "MustBeOpenToPlaceReceptacle")``)."""
        return cls == marker or marker in self.supers(cls)

    def accepts(self, receptacle: str, cls: str) -> bool:
        """Whether the ontology lets ``cls`` be placed in ``receptacle`` (``sdt:accepts``)."""
        if self._accepts is None:
            self._accepts = {}
            for r in rows(self.sdt, "SELECT ?r ?c WHERE { ?r sdt:accepts ?c }"):
                self._accepts.setdefault(local(r["r"]), set()).add(local(r["c"]))
        return cls in self._accepts.get(receptacle, ())

    def slices_into(self, cls: str) -> str | None:
        """The class of the pieces ``cls`` turns into when sliced or broken, if any."""
        if self._slices is None:
            self._slices = {}
            q = "SELECT ?c ?p WHERE { { ?c sdt:slicesInto ?p } UNION { ?c sdt:breaksInto ?p } }"
            for r in rows(self.sdt, q):
                self._slices.setdefault(local(r["c"]), local(r["p"]))
        return self._slices.get(cls)

    def piece_source(self, piece_cls: str) -> str | None:
        """Inverse of :meth:`slices_into`: ``AppleSliced`` → ``Apple``."""
        self.slices_into("")
        assert self._slices is not None
        for src, piece in self._slices.items():
            if piece == piece_cls:
                return src
        return None

    # -- rules ---------------------------------------------------------------------------
    def rules(self) -> list[Rule]:
        """Every individual with ``sdt:producesState``: interaction and slicing rules."""
        if self._rules is None:
            q = """SELECT ?r ?k ?state ?applies ?placed ?act ?rel ?closed ?tool ?prio ?comment ?cpi ?perf WHERE {
                ?r sdt:producesState ?state .
                OPTIONAL { ?r a ?k . FILTER(?k IN (sdt:InteractionRule, sdt:SlicingRule)) }
                OPTIONAL { ?r sdt:appliesTo ?applies }
                OPTIONAL { ?r sdt:placedIn ?placed }
                OPTIONAL { ?r sdt:activatedBy ?act }
                OPTIONAL { ?r sdt:activatorRelation ?rel }
                OPTIONAL { ?r sdt:requiresClosed ?closed }
                OPTIONAL { ?r sdt:usesTool ?tool }
                OPTIONAL { ?r sdt:priority ?prio }
                OPTIONAL { ?r rdfs:comment ?comment }
                OPTIONAL { ?r sdt:containerPlacedIn ?cpi }
                OPTIONAL { ?r sdt:performedBy ?perf }
            }"""
            acc: dict[str, dict[str, Any]] = {}
            for r in rows(self.sdt, q):
                name = local(r["r"])
                a = acc.setdefault(name, {"kind": "", "produces": [], "applies": [], "placed": [], "act": [], "tool": [], "cpi": [],
                                          "rel": None, "closed": False, "prio": 0.0, "comment": "", "perf": None})
                if r.get("k") is not None:
                    a["kind"] = local(r["k"])
                for key in ("produces", "applies", "placed", "act", "tool", "cpi"):
                    var = {"produces": "state"}.get(key, key)
                    if r.get(var) is not None and local(r[var]) not in a[key]:
                        a[key].append(local(r[var]))
                if r.get("rel") is not None:
                    a["rel"] = local(r["rel"])
                if r.get("perf") is not None:
                    a["perf"] = local(r["perf"])
                if r.get("closed") is not None:
                    a["closed"] = a["closed"] or _truthy(r["closed"])
                if r.get("prio") is not None:
                    try:
                        a["prio"] = float(pyvalue(r["prio"]))
                    except (TypeError, ValueError):
                        raise ValueError(f"ontology rule {local(r['r'])}: sdt:priority must be a number, "
                                         f"got {pyvalue(r['prio'])!r}") from None
                if r.get("comment") is not None:
                    a["comment"] = str(pyvalue(r["comment"]))
            self._rules = [
                Rule(name=n, kind=a["kind"] or "InteractionRule", produces=tuple(a["produces"]), applies_to=tuple(sorted(a["applies"])),
                     placed_in=tuple(sorted(a["placed"])), activated_by=tuple(sorted(a["act"])), activator_relation=a["rel"],
                     requires_closed=a["closed"], tools=tuple(sorted(a["tool"])), priority=a["prio"], comment=a["comment"],
                     container_placed_in=tuple(sorted(a["cpi"])), performed_by=a["perf"])
                for n, a in sorted(acc.items())
            ]
        return self._rules

    def rules_producing(self, state: str, cls: str | None = None) -> list[Rule]:
        """Rules producing ``state`` (for objects of ``cls`` when given), best ``sdt:priority`` first."""
        out = [r for r in self.rules() if state in r.produces and (cls is None or self.rule_applies(r, cls))]
        return sorted(out, key=lambda r: (-r.priority, r.name))

    def rule_applies(self, rule: Rule, cls: str) -> bool:
        """A rule applies to a class that affords one of its dispositions (or any class if none given)."""
        if not rule.applies_to:
            return True
        aff = self.affords(cls)
        return any(d in aff or self.is_a(cls, d) for d in rule.applies_to)

    def transforms(self, state: str) -> bool:
        """Whether reaching ``state`` turns objects into pieces of another class (a slicing-like rule)."""
        return any(r.tools and not r.placed_in for r in self.rules_producing(state)) and bool(self._any_slices())

    def _any_slices(self) -> bool:
        self.slices_into("")
        return bool(self._slices)

    # -- words ---------------------------------------------------------------------------
    def labels(self) -> list[Label]:
        """rdfs:label and skos:altLabel of object classes and ObjectState individuals."""
        if self._labels is None:
            q = """SELECT ?x ?kind ?l ?pref WHERE {
                { ?x sdt:thorType ?t . BIND("class" AS ?kind) } UNION { ?x a sdt:ObjectState . BIND("state" AS ?kind) }
                { ?x rdfs:label ?l . BIND(true AS ?pref) } UNION { ?x skos:altLabel ?l . BIND(false AS ?pref) }
            }"""
            seen: set[tuple[str, str, str]] = set()
            out: list[Label] = []
            for r in rows(self.sdt, q):
                phrase = " ".join(str(pyvalue(r["l"])).lower().split())
                key = (phrase, str(pyvalue(r["kind"])), local(r["x"]))
                if key in seen or not phrase:
                    continue
                seen.add(key)
                out.append(Label(phrase, key[1], key[2], _truthy(r["pref"])))
            self._labels = sorted(out, key=lambda lab: (lab.kind, lab.name, not lab.preferred, lab.phrase))
        return self._labels

    def state_semantics(self) -> dict[str, StateSemantics]:
        """ObjectState name → the ABox property and value that mean it."""
        if self._states is None:
            q = "SELECT ?s ?p ?v WHERE { ?s a sdt:ObjectState ; sdt:stateProperty ?p ; sdt:stateValue ?v }"
            self._states = {}
            for r in rows(self.sdt, q):
                v = pyvalue(r["v"])
                if isinstance(v, str) and v.lower() in ("true", "false"):
                    v = v.lower() == "true"
                self._states[local(r["s"])] = StateSemantics(local(r["s"]), local(r["p"]), v)
        return self._states

    def state_named(self, prop: str, value: Any) -> str | None:
        """The ObjectState whose ABox meaning is ``prop = value`` (e.g. isToggled true → On)."""
        return next((n for n, st in sorted(self.state_semantics().items()) if st.prop == prop and st.value == value), None)

    # -- actions ---------------------------------------------------------------------------
    def action_effects(self, action: str) -> frozenset[tuple[str, str, Any]]:
        """(on, property, value) each constant the action's ``sdt:effectTemplate`` sets, e.g. ("object", "isOpen", True)."""
        cache = self._action_effects
        if action not in cache:
            try:
                effects = self.sdt.action(action).effects  # type: ignore[attr-defined]
            except Exception:  # noqa: BLE001 - an action the SDT does not know sets nothing
                effects = ()
            cache[action] = frozenset((e.on, local(e.property), e.value) for e in effects)
        return cache[action]

    def navigation_action(self) -> str | None:
        """The action the executor performs before another whenever it is needed (``sdt:implicitBefore``: GoToObject)."""
        if self._navigation is None:
            names = sorted(local(r["a"]) for r in rows(self.sdt, "SELECT ?a WHERE { ?a sdt:implicitBefore true }"))
            self._navigation = (names[0] if names else None,)
        return self._navigation[0]

    def recovery(self) -> Any:
        """The ontology's failure kinds, repairs and camera facts (:class:`planner.recovery.RecoveryKnowledge`)."""
        if self._recovery is None:
            from planner.recovery import read_recovery

            self._recovery = read_recovery(self.sdt.select)
        return self._recovery

    def actions(self) -> dict[str, ActionInfo]:
        """Thor action name → arity and whether it is a recovery action."""
        if self._actions is None:
            q = """SELECT ?name ?arity ?k ?args WHERE { ?a sdt:thorAction ?name . OPTIONAL { ?a sdt:arity ?arity }
                   OPTIONAL { ?a sdt:thorCallArguments ?args }
                   OPTIONAL { ?a a ?k . FILTER(?k IN (sdt:HighLevelAction, sdt:RecoveryAction)) } }"""
            acc: dict[str, ActionInfo] = {}
            for r in rows(self.sdt, q):
                name = str(pyvalue(r["name"]))
                arity = int(pyvalue(r["arity"])) if r.get("arity") is not None else 1
                rec = r.get("k") is not None and local(r["k"]) == "RecoveryAction"
                args = json.loads(str(pyvalue(r["args"]))) if r.get("args") is not None else {}
                prev = acc.get(name)
                acc[name] = ActionInfo(name, arity, rec or (prev.recovery if prev else False), args or (prev.call_arguments if prev else {}))
            self._actions = acc
        return self._actions

    def high_level_actions(self) -> list[str]:
        return sorted(n for n, a in self.actions().items() if not a.recovery)

    def recovery_actions(self) -> list[str]:
        return sorted(n for n, a in self.actions().items() if a.recovery)


# ---------------------------------------------------------------------------------- ABox


@dataclass
class ObjState:
    """One object instance as the SDT currently sees it."""

    object_id: str
    object_type: str
    props: dict[str, Any] = field(default_factory=dict)  # isOpen, isDirty, temperature, …
    parents: list[str] = field(default_factory=list)  # sdt:inReceptacle
    contains: list[str] = field(default_factory=list)  # sdt:contains
    controls: list[str] = field(default_factory=list)  # sdt:controls
    slice_of: str | None = None
    pos: tuple[float, float, float] | None = None

    def get(self, prop: str, default: Any = None) -> Any:
        return self.props.get(prop, default)

    @property
    def visible(self) -> bool:
        return bool(self.props.get("isVisible", False))

    @property
    def distance(self) -> float:
        d = self.props.get("distance")
        return float(d) if isinstance(d, (int, float)) else math.inf


@dataclass
class AgentState:
    holds: str | None = None
    standing: bool = True
    horizon: float = 0.0
    pos: tuple[float, float, float] | None = None


_REL_PROPS = {"inReceptacle": "parents", "contains": "contains", "controls": "controls"}
_PIECE_ID = re.compile(r"\|[A-Za-z]+_\d+$")  # a piece's id ends in |AppleSliced_0 (a SinkBasin's does not)


def _scene_abox(sdt: Any) -> Any:
    """The SDT's in-memory ABox of its current scene, or None for other SPARQL sources."""
    scene = getattr(sdt, "scene", None)
    if not callable(scene) or getattr(sdt, "default_graph", None) is None:
        return None
    try:
        box = scene()
    except Exception:  # no scene loaded: fall back to SPARQL, which reports it
        return None
    return box if hasattr(box, "object_triples") and hasattr(box, "agent") else None


@dataclass
class SceneState:
    """A plain snapshot of the scene ABox (one SELECT per call of :meth:`read`).

    Read it, never edit it: from an SDT's in-memory ABox, :meth:`read` hands out the same :class:`ObjState`
    for an object in every snapshot until one of its triples changes.
    """

    objects: dict[str, ObjState] = field(default_factory=dict)
    agent: AgentState = field(default_factory=AgentState)

    @classmethod
    def read(cls, sdt: SelectsSPARQL) -> "SceneState":
        """Read every instance (``sdt:objectId``) and the agent of the current scene graph from the SDT.

        An SDT keeps each scene's ABox as per-object triple sets (what it writes to its store), so the
        snapshot is built from those; anything else that answers SPARQL is read with one SELECT,
        restricted to the scene's named graph.
        """
        box = _scene_abox(sdt)
        if box is not None:
            return cls._from_abox(box)
        graph = getattr(sdt, "default_graph", None)
        scope = f"GRAPH <{scene_graph(graph)}>" if graph else ""
        q = rf"""SELECT ?id (GROUP_CONCAT(CONCAT(STR(?p), "\t", COALESCE(?oid, STR(?o))); SEPARATOR="\n") AS ?facts)
               WHERE {{ {scope} {{ ?s sdt:objectId ?id . ?s ?p ?o . FILTER(?p != rdf:type && ?p != sdt:objectId)
                       OPTIONAL {{ ?o sdt:objectId ?oid }} }} }} GROUP BY ?id"""
        objs: dict[str, ObjState] = {}
        for r in rows(sdt, q):
            oid = str(pyvalue(r["id"]))
            o = objs[oid] = ObjState(oid, oid.split("|", 1)[0])
            for line in str(pyvalue(r.get("facts")) or "").split("\n"):
                if "\t" not in line:
                    continue
                piri, val = line.split("\t", 1)
                p = local(piri)
                if p in _REL_PROPS:
                    getattr(o, _REL_PROPS[p]).append(val)
                elif p == "sliceOf":
                    o.slice_of = val
                elif p == "objectType":
                    o.object_type = val
                else:
                    o.props[p] = _literal(val)
        for o in objs.values():
            if all(k in o.props for k in ("posX", "posY", "posZ")):
                o.pos = (float(o.props["posX"]), float(o.props["posY"]), float(o.props["posZ"]))
            if o.slice_of is None and _PIECE_ID.search(o.object_id):  # `<src>|AppleSliced_0` id form
                src = o.object_id.rsplit("|", 1)[0]
                o.slice_of = src if src in objs else None
        agent = AgentState()
        qa = f"SELECT ?p ?o ?oid WHERE {{ {scope} {{ ?a a sdt:Agent ; ?p ?o . OPTIONAL {{ ?o sdt:objectId ?oid }} }} }}"
        pos: dict[str, float] = {}
        for r in rows(sdt, qa):
            p = local(r["p"])
            if p == "holds" and r.get("oid") is not None:
                agent.holds = str(pyvalue(r["oid"]))
            elif p == "isStanding":
                agent.standing = _truthy(r["o"])
            elif p == "cameraHorizon":
                agent.horizon = float(pyvalue(r["o"]))
            elif p in ("posX", "posY", "posZ"):
                pos[p] = float(pyvalue(r["o"]))
        if len(pos) == 3:
            agent.pos = (pos["posX"], pos["posY"], pos["posZ"])
        return cls(objs, agent)

    @classmethod
    def _from_abox(cls, box: Any) -> "SceneState":
        parts_of = getattr(box, "parts", None)
        objs: Mapping[str, ObjState]
        if parts_of is not None and hasattr(box, "types"):
            objs = _Snapshot(box)  # each object's view is built when first asked for (a step asks for a few)
        else:
            objs = {oid: _obj_state(oid, box.types.get(oid, oid.split("|", 1)[0]) if hasattr(box, "types") else oid.split("|", 1)[0],
                                    triples) for oid, triples in box.object_triples.items()}
        agent = AgentState()
        pos: dict[str, float] = {}
        for _, p, v in box.agent:
            name = local(p)
            if name == "holds":
                agent.holds = object_id_of(v)
            elif name == "isStanding":
                agent.standing = bool(v.toPython())
            elif name == "cameraHorizon":
                agent.horizon = float(v.toPython())
            elif name in ("posX", "posY", "posZ"):
                pos[name] = float(v.toPython())
        if len(pos) == 3:
            agent.pos = (pos["posX"], pos["posY"], pos["posZ"])
        return cls(objs, agent)

    def of_type(self, cls: str) -> list[ObjState]:
        """Instances whose asserted type is ``cls``, in objectId order."""
        objs = self.objects
        if isinstance(objs, _Snapshot):  # by the types it was read with, building only those views
            return [objs[oid] for oid in sorted(oid for oid, t in objs.types.items() if t == cls)]
        return sorted((o for o in objs.values() if o.object_type == cls), key=lambda o: o.object_id)

    def types(self) -> set[str]:
        objs = self.objects
        if isinstance(objs, _Snapshot):
            return set(objs.types.values())
        return {o.object_type for o in objs.values()}

    def goal_scene(self) -> "SceneTypes":
        """The scene as a goal reader may know it: its types, the receptacle types each stands in, and where."""
        from planner.goal.scene import SceneTypes

        return SceneTypes.of_parents({i: o.object_type for i, o in self.objects.items()},
                                     {i: o.parents for i, o in self.objects.items()},
                                     positions={i: o.pos for i, o in self.objects.items()})

    def pieces_of(self, object_id: str) -> list[ObjState]:
        """Pieces produced by slicing ``object_id``."""
        return sorted((o for o in self.objects.values() if o.slice_of == object_id), key=lambda o: o.object_id)

    def parents_of(self, object_id: str, exclude_types: Iterable[str] = ()) -> list[str]:
        o = self.objects.get(object_id)
        if o is None:
            return []
        ex = set(exclude_types)
        return [p for p in o.parents if p in self.objects and self.objects[p].object_type not in ex]

    def distance_between(self, a: str, b: str) -> float:
        pa, pb = self.objects.get(a), self.objects.get(b)
        if pa is None or pb is None or pa.pos is None or pb.pos is None:
            return math.inf
        return math.dist(pa.pos, pb.pos)


class _Snapshot(Mapping[str, ObjState]):
    """The objects of a scene ABox as they stood when read, each :class:`ObjState` built on first access.

    A step asks for a handful of objects (the ones it acts on, the goal's, their receptacles), while a walk
    changes every object's distance: building all ninety views after every step was a tenth of an episode.
    What each object's field groups were at the read is kept (the ABox replaces a group, never edits it), so
    a view built later still shows the scene as it was read.
    """

    __slots__ = ("_box", "types", "_parts", "_built")

    def __init__(self, box: Any) -> None:
        self._box = box
        self.types: dict[str, str] = {oid: box.types.get(oid, oid.split("|", 1)[0]) for oid in box.object_triples}
        parts_of = box.parts
        self._parts: dict[str, tuple[frozenset, ...] | None] = {oid: parts_of(oid) for oid in self.types}
        self._built: dict[str, ObjState] = {}

    def __getitem__(self, oid: str) -> ObjState:
        o = self._built.get(oid)
        if o is None:
            parts = self._parts[oid]  # KeyError for an object the scene did not have
            otype = self.types[oid]
            if parts is None:  # an object built without field groups: its triples now are its triples then
                o = _obj_state(oid, otype, self._box.object_triples.get(oid, ()))
            else:
                o = _obj_state_view(self._box, oid, otype, parts, None)
            self._built[oid] = o
        return o

    def __contains__(self, oid: object) -> bool:
        return oid in self._parts

    def __iter__(self) -> Iterator[str]:
        return iter(self._parts)

    def __len__(self) -> int:
        return len(self._parts)


def _obj_state(oid: str, otype: str, triples: Iterable[Any]) -> ObjState:
    """One object's snapshot from its ABox triples."""
    o = ObjState(oid, otype)
    for _, p, v in triples:
        name = local(p)
        if name in _REL_PROPS:
            getattr(o, _REL_PROPS[name]).append(object_id_of(v))
        elif name == "sliceOf":
            o.slice_of = object_id_of(v)
        elif name in ("type", "objectId", "objectType"):
            continue
        else:
            o.props[name] = v.toPython() if hasattr(v, "toPython") else v
    for rel in ("parents", "contains", "controls"):
        getattr(o, rel).sort()  # deterministic order, as the SELECT gave
    if all(k in o.props for k in ("posX", "posY", "posZ")):
        o.pos = (float(o.props["posX"]), float(o.props["posY"]), float(o.props["posZ"]))
    return o


# id(part) → (part, its facts), for the scene of _VIEWS_OF; the part is held, so its id stays its own
_PART_FACTS: dict[int, tuple[frozenset, tuple[tuple[int, str, Any], ...]]] = {}


def _part_facts(part: frozenset) -> tuple[tuple[int, str, Any], ...]:
    """What one field group's triples say, read once per group frozenset (a step replaces only the groups it changes)."""
    hit = _PART_FACTS.get(id(part))
    if hit is not None and hit[0] is part:
        return hit[1]
    out = []
    for _, p, v in part:
        name = local(p)
        if name in _REL_PROPS:
            out.append((1, _REL_PROPS[name], object_id_of(v)))
        elif name == "sliceOf":
            out.append((2, name, object_id_of(v)))
        elif name not in ("type", "objectId", "objectType"):
            out.append((0, name, v.toPython() if hasattr(v, "toPython") else v))
    facts = tuple(out)
    _PART_FACTS[id(part)] = (part, facts)
    return facts


_VIEWS: dict[str, tuple[tuple[frozenset, ...], ObjState]] = {}  # objectId → (its field groups, its snapshot)
_VIEWS_OF: list[Any] = [None]  # the box _VIEWS describes (one scene at a time: another box starts afresh)


def _obj_state_view(box: Any, oid: str, otype: str, parts: tuple[frozenset, ...], triples: Iterable[Any] | None) -> ObjState:
    """:func:`_obj_state`, rebuilt only in the field groups a step replaced (each property comes from one group);
    ``triples`` None: the union of ``parts``."""
    if _VIEWS_OF[0] is not box:  # a new scene: what was remembered of the last one goes
        _VIEWS.clear()
        _PART_FACTS.clear()
        _VIEWS_OF[0] = box
    hit = _VIEWS.get(oid)
    if hit is None or len(hit[0]) != len(parts) or hit[1].object_type != otype:
        o = _obj_state(oid, otype, triples if triples is not None else itertools.chain.from_iterable(parts))
        _VIEWS[oid] = (parts, o)
    elif all(map(operator.is_, hit[0], parts)):  # most objects at most steps: every group the same object
        o = hit[1]
    else:
        old_parts, o = hit
        changed = [i for i, (a, b) in enumerate(zip(old_parts, parts)) if a is not b]
        o = _patched(o, [old_parts[i] for i in changed], [parts[i] for i in changed])
        _VIEWS[oid] = (parts, o)
    return o  # shared with the next snapshots while its groups stay the same: snapshots are read, never edited


_POS_KEYS = ("posX", "posY", "posZ")


def _patched(old: ObjState, gone: Iterable[frozenset], new: Iterable[frozenset]) -> ObjState:
    gone_facts = [f for part in gone for f in _part_facts(part)]
    new_facts = [f for part in new for f in _part_facts(part)]
    if all(kind == 0 and name not in _POS_KEYS for kind, name, _ in itertools.chain(gone_facts, new_facts)):
        # plain properties only (a walk's distance, visibility): snapshots are never edited, so the lists are shared
        props = dict(old.props)
        for _, name, _ in gone_facts:
            props.pop(name, None)
        for _, name, value in new_facts:
            props[name] = value
        return ObjState(old.object_id, old.object_type, props, old.parents, old.contains, old.controls, old.slice_of,
                        old.pos)
    o = ObjState(old.object_id, old.object_type, dict(old.props), list(old.parents), list(old.contains),
                 list(old.controls), old.slice_of, None)
    for kind, name, value in gone_facts:
        if kind == 0:
            o.props.pop(name, None)
        elif kind == 1:
            getattr(o, name).remove(value)
        else:
            o.slice_of = None
    for kind, name, value in new_facts:
        if kind == 0:
            o.props[name] = value
        elif kind == 1:
            getattr(o, name).append(value)
        else:
            o.slice_of = value
    for rel in ("parents", "contains", "controls"):
        getattr(o, rel).sort()  # deterministic order, as the SELECT gave
    if all(k in o.props for k in _POS_KEYS):
        o.pos = (float(o.props["posX"]), float(o.props["posY"]), float(o.props["posZ"]))
    return o


def innermost_parent(scene: SceneState, object_id: str, knowledge: Knowledge) -> str | None:
    """The most specific receptacle holding an object (the one that is not itself holding the others)."""
    parents = [p for p in scene.parents_of(object_id)]
    if not parents:
        return None
    # a parent that contains another parent is the outer one (e.g. Floor ⊃ Drawer)
    inner = [p for p in parents if not any(q != p and q in scene.objects[p].contains for q in parents)]
    cands = inner or parents
    return min(cands, key=lambda p: (len(scene.objects[p].contains) if scene.objects[p].contains else 0, p))


def sequence_str(items: Sequence[Any]) -> str:
    return ", ".join(str(i) for i in items)


def scene_from_metadata(metadata: dict[str, Any]) -> SceneState:
    """A SceneState straight from ai2thor metadata (the world's truth, for sim-side goal checks)."""
    objs: dict[str, ObjState] = {}
    keys = {"isOpen": "isOpen", "isToggled": "isToggled", "isDirty": "isDirty", "isSliced": "isSliced", "isCooked": "isCooked",
            "isFilledWithLiquid": "isFilledWithLiquid", "isBroken": "isBroken", "isPickedUp": "isPickedUp",
            "temperature": "temperature", "visible": "isVisible", "distance": "distance"}
    for o in metadata.get("objects", []):
        st = ObjState(o["objectId"], o["objectType"])
        st.props = {k2: o[k] for k, k2 in keys.items() if k in o}
        st.parents = list(o.get("parentReceptacles") or [])
        st.contains = list(o.get("receptacleObjectIds") or [])
        st.controls = list(o.get("controlledObjects") or [])
        p = o.get("position")
        if isinstance(p, dict):
            st.pos = (float(p["x"]), float(p["y"]), float(p["z"]))
        objs[st.object_id] = st
    for st in objs.values():
        if st.object_id.count("|") >= 4:
            src = st.object_id.rsplit("|", 1)[0]
            st.slice_of = src if src in objs else None
    inv = metadata.get("inventoryObjects") or []
    agent = metadata.get("agent") or {}
    pos = agent.get("position")
    return SceneState(objs, AgentState(inv[0]["objectId"] if inv else None, bool(agent.get("isStanding", True)),
                                       float(agent.get("cameraHorizon", 0.0) or 0.0),
                                       (pos["x"], pos["y"], pos["z"]) if isinstance(pos, dict) else None))
