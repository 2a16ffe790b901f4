"""An ALFRED trajectory's initial state, rebuilt on the ai2thor 5.0.0 scene.

ALFRED's ``ThorEnv.restore_scene`` (2.1.0) does ``SetObjectToggles`` → ``SetStateOfAllObjects``
(when ``dirty_and_empty``) → ``SetObjectPoses(object_poses)``, then eval steps ``init_action``.
5.0.0 has neither of the first two actions and its object names differ from ALFRED's, so we
rebuild the resulting metadata directly from the vendored 5.0.0 scene:

* **Poses.** Every movable type named in ``object_poses`` is replaced by exactly the posed
  instances (ALFRED recorded every pickupable/moveable it had; extra 5.0.0 instances of those
  types did not exist in its world). Each pose becomes one object whose objectId is ALFRED's
  (``Type|fmt(x)|fmt(y)|fmt(z)`` of the pose, §4.1), copied from a 5.0.0 instance of the type
  (the nearest one, one per ALFRED ``objectName``: duplicates share that instance's ``name``).
  Movable types absent from ``object_poses`` (a HandTowel on its holder) keep their 5.0.0
  objects: they are fixed parts of the scene.
* **Containment.** Each posed object goes into the receptacle it rests on or is inside, judged
  from axis-aligned boxes around its position (see :func:`_support`: the highest top just below
  its base, unless a smaller box encloses it). Plus the Floor, with ``receptacleObjectIds`` /
  ``parentReceptacles`` kept in step. Receptacles that are themselves pickupable (a Mug, a Pot)
  only hold smaller objects.
* **Toggles.** ``object_toggles`` ``{"objectType", "isOn"}`` set ``isToggled`` on every toggleable
  of that type.
* **dirty_and_empty.** ALFRED's ``SetStateOfAllObjects("CanBeDirty")`` and ``("CanBeFilled",
  forceAction=False)`` are, in 5.0.0 terms: every ``dirtyable`` object ``isDirty=True`` and every
  ``canFillWithLiquid`` object emptied (``isFilledWithLiquid=False``, ``fillLiquid=None``). When
  the flag is false the 5.0.0 scene's own dirty/filled states are kept.
* **Agent.** ``init_action`` (2.1.0 ``TeleportFull`` with x, y, z, float rotation, horizon,
  ``rotateOnTeleport``) becomes the 5.x ``TeleportFull(position, rotation={x:0,y,z:0}, horizon,
  standing=True)`` (§3.11), and the ``agent`` entry of the metadata.

:class:`IdMapper` maps the ids ALFRED acts on to ids of the rebuilt scene: verbatim, else the
same type nearest by position within :data:`NEAR_M` / :data:`FAR_M` (y weighted 1/4: ALFRED's
table ids carry the top's height, 5.0.0's the floor's), else the only instance of
the type; anything else is reported as unmapped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

from sim.alfred.ids import alfred_type, make_object_id, parse_object_id, thor_type
from sim.alfred.tasks import AlfredTask, SceneInit
from sim.emulator.typefacts import TypeFacts, load_type_facts
from sim.scenes import json_copy, load_scene_metadata

ABOVE_SURFACE_M = 0.30  # receptacle trigger volumes sit on top of the surface box
BOX_TOLERANCE_M = 0.03  # float slack on the box sides
RESTING_GAP_M = 0.15  # an object whose base is at most this far above a box top rests on it
RESTING_ABOVE_M = 0.05  # ...or at most this far below it (sunken into a cushion, a basin)
NEARBY_SLACK_M = 0.25  # second pass: thin shelf boxes sit behind the objects resting on them
NEAR_M = 0.30  # §4.1: 120 of ALFRED's acted-on ids have a same-type 5.0.0 object this close
FAR_M = 1.00  # §4.1: 41 more within 1 m


# ---------------------------------------------------------------------------- geometry


def _corner_points(center: Mapping[str, float], size: Mapping[str, float]) -> list[list[float]]:
    cx, cy, cz = center["x"], center["y"], center["z"]
    hx, hy, hz = size["x"] / 2, size["y"] / 2, size["z"] / 2
    return [
        [cx + sx * hx, cy + sy * hy, cz + sz * hz]
        for sx in (1, -1)
        for sy in (1, -1)
        for sz in (1, -1)
    ]


def _yaw_quarter_turns(a: float, b: float) -> int:
    return int(round(((a - b) % 360) / 90.0)) % 4


def _moved_box(template: Mapping[str, Any], position: Mapping[str, float], rotation: Mapping[str, float]) -> dict[str, Any]:
    """The template's AABB carried to a new pose (translation; quarter-turn yaw swaps x/z extents)."""
    box = template.get("axisAlignedBoundingBox") or {}
    tpos = template["position"]
    c0 = box.get("center") or tpos
    size = dict(box.get("size") or {"x": 0.1, "y": 0.1, "z": 0.1})
    center = {k: c0[k] - tpos[k] + position[k] for k in ("x", "y", "z")}
    if _yaw_quarter_turns(rotation.get("y", 0.0), template["rotation"].get("y", 0.0)) % 2 == 1:
        size["x"], size["z"] = size["z"], size["x"]
    return {"cornerPoints": _corner_points(center, size), "center": center, "size": size}


def _xz_gap(box: Mapping[str, Any], point: Mapping[str, float]) -> float:
    """Horizontal distance from a point to a box (0 inside)."""
    c, s = box["center"], box["size"]
    gx = max(0.0, abs(point["x"] - c["x"]) - s["x"] / 2)
    gz = max(0.0, abs(point["z"] - c["z"]) - s["z"] / 2)
    return math.hypot(gx, gz)


def _y_in(box: Mapping[str, Any], point: Mapping[str, float]) -> bool:
    c, s = box["center"], box["size"]
    return c["y"] - s["y"] / 2 - BOX_TOLERANCE_M <= point["y"] <= c["y"] + s["y"] / 2 + ABOVE_SURFACE_M


def _box_contains(box: Mapping[str, Any], point: Mapping[str, float], slack: float = BOX_TOLERANCE_M) -> bool:
    return _xz_gap(box, point) <= slack and _y_in(box, point)


def _height_gap(box: Mapping[str, Any], point: Mapping[str, float]) -> float:
    """How far a point sits above a box's top (0 when inside)."""
    return max(0.0, point["y"] - (box["center"]["y"] + box["size"]["y"] / 2))


def _may_hold(facts: TypeFacts, recep_type: str, obj_type: str) -> bool:
    """The world's placement tables (§1.3): object-specific receptacles (a CoffeeMachine holds a
    Mug, a StoveBurner a Pot) and per-type restrictions."""
    only = facts.object_specific.get(recep_type)
    if only is not None and obj_type not in only:
        return False
    allowed = facts.placement_restrictions(obj_type)
    return allowed is None or recep_type in allowed


def _top(box: Mapping[str, Any]) -> float:
    return box["center"]["y"] + box["size"]["y"] / 2


def _bottom(box: Mapping[str, Any]) -> float:
    return box["center"]["y"] - box["size"]["y"] / 2


def _support(
    pool: list[dict[str, Any]], obj_box: Mapping[str, Any], points: tuple[Mapping[str, float], ...], slack: float
) -> dict[str, Any] | None:
    """The receptacle an object is in or rests on.

    Among boxes around the object horizontally: *resting* boxes have their top just below the
    object's base (the highest wins: the counter top over the drawer under it); *enclosing* boxes
    hold the base inside (the smallest wins: the drawer inside the dresser). A resting box is
    chosen when nothing encloses the object or when it lies inside the enclosing box (a shelf in
    a shelving unit); otherwise the enclosing one. Openable boxes (drawers) are surfaces only when
    nothing else is.
    """
    base = _bottom(obj_box)
    around = []
    for r in pool:
        box = r["axisAlignedBoundingBox"]
        xz = min(_xz_gap(box, pt) for pt in points)
        if xz <= slack:
            around.append((round(xz, 1) if slack > BOX_TOLERANCE_M else 0.0, r, box))
    if not around:
        return None
    nearest = min(a[0] for a in around)
    around = [(r, box) for xz, r, box in around if xz <= nearest]  # second pass: the nearest boxes only
    resting = [(r, box) for r, box in around if base - RESTING_GAP_M <= _top(box) <= base + RESTING_ABOVE_M]
    # a closed drawer's top is not a surface (it lies under a desk or counter top): openables only
    # serve as surfaces when nothing else is around (objects on a toilet tank)
    surfaces = [rb for rb in resting if not rb[0].get("openable")]
    enclosing = [(r, box) for r, box in around if _bottom(box) - BOX_TOLERANCE_M <= base < _top(box) - RESTING_ABOVE_M]
    encl = min(enclosing, key=lambda rb: _volume(rb[1]), default=None)
    if surfaces or encl is not None:
        resting = surfaces
    rest = max(resting, key=lambda rb: (_top(rb[1]), -_volume(rb[1])), default=None)
    if rest is not None and (encl is None or _top(rest[1]) > _bottom(encl[1]) + 0.02):
        return rest[0]
    if encl is not None:
        return encl[0]
    return None


def _volume(box: Mapping[str, Any]) -> float:
    s = box["size"]
    return max(s["x"], 1e-3) * max(s["y"], 1e-3) * max(s["z"], 1e-3)


def _dist(a: Mapping[str, float], b: Mapping[str, float]) -> float:
    return math.sqrt(sum((a[k] - b[k]) ** 2 for k in ("x", "y", "z")))


def _id_dist(a: Mapping[str, float], b: Mapping[str, float]) -> float:
    """Distance between id positions; y counts a quarter: ALFRED's table ids sit at the top, 5.0.0's at the floor."""
    return math.sqrt((a["x"] - b["x"]) ** 2 + (a["z"] - b["z"]) ** 2 + (0.25 * (a["y"] - b["y"])) ** 2)


# ---------------------------------------------------------------------------- agent pose


def agent_pose_from_init_action(init_action: Mapping[str, Any]) -> dict[str, Any]:
    """ALFRED's 2.1.0 ``TeleportFull`` → ``{position, rotation, horizon, standing}`` (5.x form)."""
    if "position" in init_action:  # already 5.x form
        pos = dict(init_action["position"])
    else:
        pos = {"x": float(init_action["x"]), "y": float(init_action["y"]), "z": float(init_action["z"])}
    rot = init_action.get("rotation", 0.0)
    yaw = float(rot["y"]) if isinstance(rot, Mapping) else float(rot)
    return {
        "position": pos,
        "rotation": {"x": 0.0, "y": yaw, "z": 0.0},
        "horizon": float(init_action.get("horizon", 0.0)),
        "standing": bool(init_action.get("standing", True)),  # ALFRED's agent always stands
    }


def teleport_action(init_action: Mapping[str, Any]) -> dict[str, Any]:
    """The 5.x ``TeleportFull`` step for an ALFRED ``init_action`` (``rotateOnTeleport`` dropped)."""
    pose = agent_pose_from_init_action(init_action)
    return {"action": "TeleportFull", **pose, "forceAction": True}


def agent_metadata(pose: Mapping[str, Any]) -> dict[str, Any]:
    """The 5.0.0 ``metadata['agent']`` entry for a pose (§4.3)."""
    return {
        "name": "agent",
        "position": dict(pose["position"]),
        "rotation": dict(pose["rotation"]),
        "cameraHorizon": float(pose["horizon"]),
        "isStanding": bool(pose["standing"]),
        "inHighFrictionArea": False,
    }


# ---------------------------------------------------------------------------- the builder


@dataclass
class PlacedObject:
    """How one ALFRED pose was realised (for reports and tests)."""

    object_id: str
    object_name: str  # ALFRED objectName
    template_id: str  # the 5.0.0 instance copied
    parent: str  # smallest containing receptacle (or the Floor)


@dataclass
class InitialState:
    """The rebuilt initial metadata of one trajectory plus how it was built."""

    task_key: str
    scene_name: str
    metadata: dict[str, Any]
    agent_pose: dict[str, Any]
    placed: list[PlacedObject] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)  # 5.0.0 movable instances replaced by poses
    missing_types: list[str] = field(default_factory=list)  # pose types with no 5.0.0 template
    toggled: list[str] = field(default_factory=list)
    dirtied: list[str] = field(default_factory=list)
    emptied: list[str] = field(default_factory=list)

    def object(self, object_id: str) -> dict[str, Any]:
        for o in self.metadata["objects"]:
            if o["objectId"] == object_id:
                return o
        raise KeyError(object_id)

    def summary(self) -> dict[str, Any]:
        return {
            "task": self.task_key,
            "scene": self.scene_name,
            "objects": len(self.metadata["objects"]),
            "placed": len(self.placed),
            "removed": len(self.removed),
            "missing_types": self.missing_types,
            "toggled": self.toggled,
            "dirtied": len(self.dirtied),
            "emptied": len(self.emptied),
        }


def _template_for_types(
    objects: list[dict[str, Any]], poses: Iterable[Mapping[str, Any]]
) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """ALFRED objectName → the 5.0.0 instance to copy: per type, names in order of appearance
    take the nearest unused instance (then the nearest at all once the instances run out)."""
    by_type: dict[str, list[dict[str, Any]]] = {}
    for o in objects:
        by_type.setdefault(o["objectType"], []).append(o)
    first_pose: dict[str, Mapping[str, Any]] = {}
    for p in poses:
        first_pose.setdefault(p["objectName"], p)
    chosen: dict[str, dict[str, Any]] = {}
    used: set[str] = set()
    missing: list[str] = []
    for name, pose in first_pose.items():
        typ = thor_type(alfred_type(name))
        cands = [o for o in by_type.get(typ, []) if o.get("pickupable") or o.get("moveable")]
        if not cands:
            if typ not in missing:
                missing.append(typ)
            continue
        free = [o for o in cands if o["objectId"] not in used] or cands
        best = min(free, key=lambda o: _dist(o["position"], pose["position"]))
        used.add(best["objectId"])
        chosen[name] = best
    return chosen, missing


def build_initial_state(task: AlfredTask | SceneInit, task_key: str | None = None) -> InitialState:
    """Rebuild the trajectory's initial 5.0.0 metadata (see the module docstring for the rules).

    The result's ``metadata`` is ``{"sceneName", "objects", "agent"}``, ready for
    ``Emulator.reset(metadata)``; step :func:`teleport_action` afterwards on backends that ignore
    the agent entry.
    """
    scene = task.scene if isinstance(task, AlfredTask) else task
    key = task.key if isinstance(task, AlfredTask) else (task_key or scene.floor_plan)
    md = load_scene_metadata(scene.floor_plan)
    objects: list[dict[str, Any]] = md["objects"]
    poses = list(scene.object_poses)
    state = InitialState(key, md["sceneName"], md, agent_pose_from_init_action(scene.init_action))

    templates, state.missing_types = _template_for_types(objects, poses)
    posed_types = {thor_type(alfred_type(p["objectName"])) for p in poses} - set(state.missing_types)

    # 1. drop the 5.0.0 instances of every posed movable type (the poses replace them)
    keep: list[dict[str, Any]] = []
    for o in objects:
        if o["objectType"] in posed_types and (o.get("pickupable") or o.get("moveable")):
            state.removed.append(o["objectId"])
        else:
            keep.append(o)
    removed = set(state.removed)
    for o in keep:
        if o.get("receptacleObjectIds") is not None:
            o["receptacleObjectIds"] = [i for i in o["receptacleObjectIds"] if i not in removed]
        if o.get("parentReceptacles") is not None:
            o["parentReceptacles"] = [i for i in o["parentReceptacles"] if i not in removed] or o["parentReceptacles"]

    # 2. one object per pose, copied from its template
    new_objs: list[tuple[dict[str, Any], str]] = []
    seen_ids: set[str] = {o["objectId"] for o in keep}
    for p in poses:
        tmpl = templates.get(p["objectName"])
        if tmpl is None:
            continue
        typ = tmpl["objectType"]
        oid = make_object_id(typ, p["position"])
        if oid in seen_ids:  # two poses on the same centimetre: ALFRED would have one id too
            continue
        seen_ids.add(oid)
        o = json_copy(tmpl)
        o["objectId"] = oid
        o["position"] = {k: float(p["position"][k]) for k in ("x", "y", "z")}
        o["rotation"] = {k: float(p["rotation"][k]) for k in ("x", "y", "z")}
        o["axisAlignedBoundingBox"] = _moved_box(tmpl, o["position"], o["rotation"])
        if o.get("objectOrientedBoundingBox"):
            d = {k: o["position"][k] - tmpl["position"][k] for k in ("x", "y", "z")}
            o["objectOrientedBoundingBox"] = {
                "cornerPoints": [[c[0] + d["x"], c[1] + d["y"], c[2] + d["z"]] for c in tmpl["objectOrientedBoundingBox"]["cornerPoints"]]
            }
        o["isPickedUp"] = False
        if o.get("receptacle"):
            o["receptacleObjectIds"] = []
        new_objs.append((o, p["objectName"]))
    all_objs = keep + [o for o, _ in new_objs]

    # 3. containment: smallest receptacle whose box holds the object's box centre, plus the Floor
    facts = load_type_facts()
    floor = next((o for o in keep if o["objectType"] == "Floor"), None)
    receptacles = [o for o in all_objs if o.get("receptacle") and o["objectType"] != "Floor" and o.get("axisAlignedBoundingBox")]
    by_id = {o["objectId"]: o for o in all_objs}
    for o, name in new_objs:
        points = (o["axisAlignedBoundingBox"]["center"], o["position"])  # box centre or pivot (often the base)
        own = _volume(o["axisAlignedBoundingBox"])
        pool = [
            r
            for r in receptacles
            if r["objectId"] != o["objectId"]
            and (not r.get("pickupable") or _volume(r["axisAlignedBoundingBox"]) > own)  # a mug holds a pen, not a plate
            and _may_hold(facts, r["objectType"], o["objectType"])
        ]
        obj_box = o["axisAlignedBoundingBox"]
        best = _support(pool, obj_box, points, BOX_TOLERANCE_M) or _support(pool, obj_box, points, NEARBY_SLACK_M)
        parents: list[str] = [best["objectId"]] if best is not None else []
        if floor is not None:
            parents.append(floor["objectId"])
        o["parentReceptacles"] = parents or None
        for pid in parents:
            rec = by_id[pid]
            if rec.get("receptacleObjectIds") is None:
                rec["receptacleObjectIds"] = []
            rec["receptacleObjectIds"].append(o["objectId"])
        state.placed.append(PlacedObject(o["objectId"], name, templates[name]["objectId"], parents[0] if parents else ""))

    # 4. toggles and dirty_and_empty
    for t in scene.object_toggles:
        for o in all_objs:
            if o["objectType"] == t.get("objectType") and o.get("toggleable"):
                o["isToggled"] = bool(t.get("isOn"))
                state.toggled.append(o["objectId"])
    if scene.dirty_and_empty:
        for o in all_objs:
            if o.get("dirtyable"):
                o["isDirty"] = True
                state.dirtied.append(o["objectId"])
            if o.get("canFillWithLiquid"):
                o["isFilledWithLiquid"] = False
                o["fillLiquid"] = None
                state.emptied.append(o["objectId"])

    md["objects"] = all_objs
    md["agent"] = agent_metadata(state.agent_pose)
    return state


# ---------------------------------------------------------------------------- id mapping


@dataclass(frozen=True)
class IdMapping:
    """How one ALFRED id was resolved; ``method`` ∈ verbatim, near, far, unique, unmapped."""

    alfred_id: str
    thor_id: str | None
    method: str
    distance: float = 0.0
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"alfred_id": self.alfred_id, "thor_id": self.thor_id, "method": self.method, "distance": round(self.distance, 3), "reason": self.reason}


class IdMapper:
    """Map ALFRED objectIds to ids present in a metadata dict (§4.1 mapping facts)."""

    def __init__(self, metadata: Mapping[str, Any]) -> None:
        self._ids = {o["objectId"]: o for o in metadata["objects"]}
        self._by_type: dict[str, list[Mapping[str, Any]]] = {}
        for o in metadata["objects"]:
            self._by_type.setdefault(o["objectType"], []).append(o)
        self.cache: dict[str, IdMapping] = {}

    def _id_position(self, o: Mapping[str, Any]) -> dict[str, float]:
        parsed = parse_object_id(o["objectId"])  # setup-time position, comparable to ALFRED's id
        return parsed.position if parsed and not parsed.is_slice else dict(o["position"])

    def map(self, alfred_id: str) -> IdMapping:
        """Resolve one id (cached)."""
        if alfred_id in self.cache:
            return self.cache[alfred_id]
        self.cache[alfred_id] = m = self._map(alfred_id)
        return m

    def _map(self, alfred_id: str) -> IdMapping:
        if alfred_id in self._ids:
            return IdMapping(alfred_id, alfred_id, "verbatim")
        parsed = parse_object_id(alfred_id)
        if parsed is None:
            return IdMapping(alfred_id, None, "unmapped", reason="not an objectId of the Type|x|y|z form")
        typ = thor_type(parsed.object_type)
        cands = [o for o in self._by_type.get(typ, []) if "Sliced_" not in o["objectId"]]
        if not cands:
            return IdMapping(alfred_id, None, "unmapped", reason=f"no {typ} in the 5.0.0 scene")
        best = min(cands, key=lambda o: _id_dist(self._id_position(o), parsed.position))
        d = _id_dist(self._id_position(best), parsed.position)
        if d <= NEAR_M:
            return IdMapping(alfred_id, best["objectId"], "near", d)
        if d <= FAR_M:
            return IdMapping(alfred_id, best["objectId"], "far", d)
        if len(cands) == 1:  # the only instance of its type: unambiguous even though it moved
            return IdMapping(alfred_id, best["objectId"], "unique", d)
        return IdMapping(
            alfred_id, None, "unmapped", d, reason=f"nearest of {len(cands)} {typ} is {d:.2f} m away (> {FAR_M} m)"
        )

    def report(self) -> list[dict[str, Any]]:
        return [m.to_dict() for m in self.cache.values() if m.method != "verbatim"]
