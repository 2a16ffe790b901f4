"""What the ontology says about execution failures: their kinds, their repairs, and the agent's view.

The failure resolver acts on this table, read from the SDT (``sdt:FailureKind`` individuals in
``ontology/sdt-actions.ttl``), so a new failure kind, error string or repair is a Turtle edit:

- a kind is recognised by substrings of ai2thor's ``errorMessage`` (``sdt:errorPattern``);
- ``sdt:persistentFailure`` marks a refusal a retry meets again (the planner drops the step);
- ``sdt:retryElsewhere`` ranks retries into other receptacles;
- ``sdt:repairedBy`` names recovery steps by action and role, with a weight;
- ``sdt:repairedByViewpoint`` lets the resolver try viewpoint changes, predicted from the
  actions' ``sdt:cameraHeightChange`` / ``sdt:horizonChange`` and the agent's camera.

>>> rk = default_recovery()
>>> rk.classify("Target object not found within the specified visibility.")
'not_visible'
>>> rk.classify("something new")
'other'
>>> "no_valid_position" in rk.persistent
True
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Iterable

from ontology import ONTOLOGY_DIR

OTHER = "other"  # the kind of an error message no pattern matches

# roles a repair's object can play relative to the failed step (sdt:repairRole)
ROLES = ("focus", "enclosing", "controller", "held", "occupant", "any")


@dataclass(frozen=True)
class Repair:
    """A recovery step of a failure kind: ``action`` on the object in ``role``, preferred by ``weight``."""

    action: str
    role: str
    weight: float


@dataclass(frozen=True)
class FailureKindSpec:
    key: str
    order: int
    patterns: tuple[str, ...]
    persistent: bool = False
    retry_elsewhere: bool = False
    viewpoint: bool = False
    repairs: tuple[Repair, ...] = ()


@dataclass(frozen=True)
class ViewChange:
    """What an action does to the camera: metres up, degrees down (cameraHorizon's sign)."""

    height: float = 0.0
    horizon: float = 0.0


@dataclass
class RecoveryKnowledge:
    kinds: tuple[FailureKindSpec, ...] = ()
    view: dict[str, ViewChange] = field(default_factory=dict)
    camera_offset: float = 0.0  # camera above the agent's position while standing
    fov: float = 90.0

    def classify(self, message: str) -> str:
        """The key of the first kind (by ``sdt:order``) whose pattern occurs in ``message``; ``'other'`` if none."""
        low = (message or "").lower()
        for k in self.kinds:
            if any(p.lower() in low for p in k.patterns):
                return k.key
        return OTHER

    def spec(self, key: str) -> FailureKindSpec | None:
        return next((k for k in self.kinds if k.key == key), None)

    @functools.cached_property
    def persistent(self) -> frozenset[str]:
        return frozenset(k.key for k in self.kinds if k.persistent)

    def is_view_action(self, action: str) -> bool:
        """A viewpoint step (posture, camera tilt): navigating afterwards would undo it."""
        return action in self.view

    def camera(self, agent_y: float, standing: bool) -> float:
        """The camera's height for an agent at ``agent_y``."""
        return agent_y + (self.camera_offset if standing else 0.0)

    def in_view(self, camera_y: float, horizon: float, target: tuple[float, float, float],
                agent_xz: tuple[float, float], margin: float = 5.0) -> bool:
        """Does ``target`` lie within the camera's vertical field of view (``margin`` degrees inside)?

        >>> rk = RecoveryKnowledge(fov=90.0)
        >>> rk.in_view(1.5, 30.0, (1.0, 1.0, 0.0), (0.0, 0.0))  # 26.6 degrees down, camera tilted 30 down
        True
        >>> rk.in_view(0.9, 30.0, (1.0, 1.5, 0.0), (0.0, 0.0))  # 31 degrees up: 61 from the view's centre
        False
        """
        dist = max(math.hypot(target[0] - agent_xz[0], target[2] - agent_xz[1]), 1e-3)
        down = math.degrees(math.atan2(camera_y - target[1], dist))
        return abs(down - horizon) <= self.fov / 2 - margin


def _local(iri: Any) -> str:
    return str(iri).rsplit("#", 1)[-1]


_KINDS = """SELECT ?kind ?key ?order ?pattern ?persistent ?elsewhere ?viewpoint WHERE {
  ?kind a sdt:FailureKind ; sdt:failureKey ?key .
  OPTIONAL { ?kind sdt:order ?order }
  OPTIONAL { ?kind sdt:errorPattern ?pattern }
  OPTIONAL { ?kind sdt:persistentFailure ?persistent }
  OPTIONAL { ?kind sdt:retryElsewhere ?elsewhere }
  OPTIONAL { ?kind sdt:repairedByViewpoint ?viewpoint }
}"""
_REPAIRS = """SELECT ?key ?action ?role ?weight WHERE {
  ?kind a sdt:FailureKind ; sdt:failureKey ?key ; sdt:repairedBy ?r .
  ?r sdt:repairAction ?action ; sdt:repairRole ?role .
  OPTIONAL { ?r sdt:repairWeight ?weight }
}"""
_VIEW = """SELECT ?action ?height ?horizon WHERE {
  { ?action sdt:cameraHeightChange ?height } UNION { ?action sdt:horizonChange ?horizon }
}"""
_CAMERA = """SELECT ?offset ?fov WHERE {
  OPTIONAL { sdt:Agent sdt:cameraStandingOffset ?offset }
  OPTIONAL { sdt:Agent sdt:verticalFieldOfView ?fov }
}"""
_PREFIX = "PREFIX sdt: <https://w3id.org/sdt-planner/ontology#>\n"


def _true(v: Any) -> bool:
    return v is True or str(v).lower() == "true"


def read_recovery(select: Any) -> RecoveryKnowledge:
    """Build the table from any object with ``select(query) -> list[dict]`` over the SDT (an SDT, a Knowledge source)."""
    acc: dict[str, dict[str, Any]] = {}
    for row in select(_PREFIX + _KINDS):
        k = acc.setdefault(str(row["key"]), {"order": 10**6, "patterns": [], "persistent": False,
                                              "elsewhere": False, "viewpoint": False, "repairs": []})
        if row.get("order") is not None:
            k["order"] = min(k["order"], int(row["order"]))
        if row.get("pattern") and str(row["pattern"]) not in k["patterns"]:
            k["patterns"].append(str(row["pattern"]))
        k["persistent"] |= _true(row.get("persistent"))
        k["elsewhere"] |= _true(row.get("elsewhere"))
        k["viewpoint"] |= _true(row.get("viewpoint"))
    for row in select(_PREFIX + _REPAIRS):
        if str(row["key"]) not in acc:
            continue
        role = str(row["role"])
        if role not in ROLES:
            raise ValueError(f"failure kind {row['key']}: repair role {role!r} is not one of {', '.join(ROLES)}")
        weight = float(row["weight"]) if row.get("weight") is not None else 1.0
        rep = Repair(_local(row["action"]), role, weight)
        if rep not in acc[str(row["key"])]["repairs"]:
            acc[str(row["key"])]["repairs"].append(rep)
    kinds = tuple(sorted(
        (FailureKindSpec(key, v["order"], tuple(sorted(v["patterns"])), v["persistent"], v["elsewhere"], v["viewpoint"],
                         tuple(sorted(v["repairs"], key=lambda r: (-r.weight, r.action, r.role))))
         for key, v in acc.items()),
        key=lambda k: (k.order, k.key)))
    view: dict[str, ViewChange] = {}
    for row in select(_PREFIX + _VIEW):
        name = _local(row["action"])
        prev = view.get(name, ViewChange())
        view[name] = ViewChange(float(row["height"]) if row.get("height") is not None else prev.height,
                                float(row["horizon"]) if row.get("horizon") is not None else prev.horizon)
    offset, fov = 0.0, 90.0
    for row in select(_PREFIX + _CAMERA):
        offset = float(row["offset"]) if row.get("offset") is not None else offset
        fov = float(row["fov"]) if row.get("fov") is not None else fov
    return RecoveryKnowledge(kinds, view, offset, fov)


class _GraphSelect:
    """``select`` over an rdflib Graph, rows as Python values (for the bundled file without an SDT)."""

    def __init__(self, graph: Any) -> None:
        self.graph = graph

    def __call__(self, query: str) -> Iterable[dict[str, Any]]:
        from rdflib import Literal

        res = self.graph.query(query)
        names = [str(v) for v in res.vars]
        for r in res:
            yield {n: (v.toPython() if isinstance(v, Literal) else v) for n, v in zip(names, r)}


@functools.lru_cache(maxsize=1)
def default_recovery() -> RecoveryKnowledge:
    """The table of the bundled ontology (``ontology/sdt-actions.ttl``), for callers without an SDT."""
    from rdflib import Graph

    g = Graph()
    g.parse(ONTOLOGY_DIR / "sdt-actions.ttl", format="turtle")
    return read_recovery(_GraphSelect(g))


def recovery_of(sdt: Any) -> RecoveryKnowledge:
    """The SDT's own table (cached with its :class:`~planner.knowledge.Knowledge`); the bundled one without an SDT."""
    if sdt is None or not hasattr(sdt, "select"):
        return default_recovery()
    from planner.knowledge import Knowledge

    return Knowledge.of(sdt).recovery()
