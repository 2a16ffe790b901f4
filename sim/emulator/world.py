"""World state of the emulator: objects, containment, the agent, and the manipulation API.

``World.objects`` maps objectId → a metadata-like dict with the §4.2 keys (the
per-step fields ``visible``, ``isInteractable`` and ``distance`` are computed when an
event is emitted). Values are replaced, never mutated in place (copy-on-write), so
events already handed out keep showing the state of their own step.

Containment model (§2.9): each object has one *direct* parent (the receptacle it
rests in/on). ``parentReceptacles`` lists the direct parent, the direct parent's own
support when the parent is a movable receptacle (a mug in a coffee machine also lies
in the counter's trigger box), and the room ``Floor`` when the object rests within
``FLOOR_BOX_HEIGHT`` of the floor outside a fixed enclosure (a cloth in a garbage can
on the floor reports ``[GarbageCan, Floor]`` in real 5.0.0 output).
"""
from __future__ import annotations

import math
from typing import Any, Iterable

from sim.emulator.typefacts import TypeFacts

OBJECT_KEYS: tuple[str, ...] = (
    "name", "position", "rotation", "visible", "isInteractable", "receptacle", "toggleable", "isToggled",
    "breakable", "isBroken", "canFillWithLiquid", "isFilledWithLiquid", "fillLiquid", "dirtyable", "isDirty",
    "canBeUsedUp", "isUsedUp", "cookable", "isCooked", "temperature", "isHeatSource", "isColdSource",
    "sliceable", "isSliced", "openable", "isOpen", "openness", "pickupable", "isPickedUp", "moveable", "mass",
    "salientMaterials", "receptacleObjectIds", "distance", "objectType", "objectId", "assetId",
    "parentReceptacles", "controlledObjects", "isMoving", "axisAlignedBoundingBox", "objectOrientedBoundingBox",
)  # §4.2, in ai2thor 5.0.0's order

_DEFAULTS: dict[str, Any] = {
    "visible": False, "isInteractable": False, "receptacle": False, "toggleable": False, "isToggled": False,
    "breakable": False, "isBroken": False, "canFillWithLiquid": False, "isFilledWithLiquid": False,
    "fillLiquid": None, "dirtyable": False, "isDirty": False, "canBeUsedUp": False, "isUsedUp": False,
    "cookable": False, "isCooked": False, "temperature": "RoomTemp", "isHeatSource": False, "isColdSource": False,
    "sliceable": False, "isSliced": False, "openable": False, "isOpen": False, "openness": 0.0,
    "pickupable": False, "isPickedUp": False, "moveable": False, "mass": 0.0, "salientMaterials": None,
    "receptacleObjectIds": None, "distance": 0.0, "parentReceptacles": None, "controlledObjects": None,
    "isMoving": False, "objectOrientedBoundingBox": None, "rotation": {"x": 0.0, "y": 0.0, "z": 0.0},
}

FLOOR_BOX_HEIGHT = 0.5  # m above the floor top within which a resting object also reports the Floor (§2.9 obs)
AGENT_Y_DEFAULT = 0.9009992  # agent capsule centre above a floor at y=0 (§4.3 obs, ALFRED init_action)
CAMERA_STANDING_OFFSET = 0.675  # camera above the agent centre when standing; Crouch lowers it by this (§3.9)
DOOR_ONLY_M = 0.08  # a closed InReceptacle box thinner than this (and a tenth of its width) is its door alone (World.interior)
HAND_FORWARD, HAND_DOWN = 0.38, 0.16  # held-object offset from the camera (example event heldObjectPose)


def vec(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": float(z)}


def aabb_dict(cx: float, cy: float, cz: float, sx: float, sy: float, sz: float) -> dict[str, Any]:
    """AABB in ai2thor's layout (cornerPoints order of the 5.0.0 output: +x first, then +y, then +z)."""
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    corners = [[cx + ax * hx, cy + ay * hy, cz + az * hz] for ax in (1, -1) for ay in (1, -1) for az in (1, -1)]
    return {"cornerPoints": corners, "center": vec(cx, cy, cz), "size": vec(sx, sy, sz)}


class World:
    """Mutable world state plus the stable manipulation API used by ALFRED set-up and fault injection."""

    def __init__(self, metadata: dict[str, Any], facts: TypeFacts) -> None:
        self.facts = facts
        self.scene_name: str = str(metadata.get("sceneName") or metadata.get("scene") or "FloorPlan1")
        self.objects: dict[str, dict[str, Any]] = {}
        self.parent: dict[str, str | None] = {}  # direct parent (resting support), None when held/free
        self.children: dict[str, list[str]] = {}  # direct contents, inverse of ``parent``
        # world attribute: needs Crouch to be seen; value None = everywhere, else only while inside that
        # receptacle (an objectId or objectType), e.g. a bottle low in the fridge
        self.occluded_when_standing: dict[str, str | None] = {}
        self.capacity_scale: dict[str, float] = {}  # receptacle id → fraction of its free area usable
        self.area_limit: dict[str, float] = {}  # receptacle id → usable floor area in m² (a full receptacle)
        self.held: str | None = None
        self.version = 0  # bumps on every geometric change (visibility cache key)
        for raw in metadata.get("objects", []):
            self._insert(raw)
        for oid, o in self.objects.items():  # infer direct parents from the recorded parentReceptacles
            self.parent[oid] = self._infer_direct_parent(o)
        for oid in self.objects:  # overlapping trigger boxes can still list each other: break any cycle
            p, seen = self.parent.get(oid), 0
            while p is not None and p != oid and seen < len(self.objects):
                p, seen = self.parent.get(p), seen + 1
            if p == oid:
                self.parent[oid] = None
        for oid, p in self.parent.items():
            if p is not None:
                self.children.setdefault(p, []).append(oid)
        picked = [oid for oid, o in self.objects.items() if o.get("isPickedUp")]
        inv = metadata.get("inventoryObjects") or []
        self.held = inv[0]["objectId"] if inv and inv[0]["objectId"] in self.objects else (picked[0] if picked else None)
        floors = [oid for oid, o in self.objects.items() if o["objectType"] == "Floor"]
        self.floor_id: str | None = floors[0] if floors else None
        self.floor_top = self._floor_top()
        self.bounds = self._scene_bounds(metadata.get("sceneBounds"))
        agent = metadata.get("agent") or {}
        pos = agent.get("position") or self._default_agent_position()
        self.agent_position: dict[str, float] = vec(pos["x"], pos["y"], pos["z"])
        self.agent_yaw: float = float((agent.get("rotation") or {}).get("y", 0.0)) % 360.0
        self.horizon: float = float(agent.get("cameraHorizon", 0.0)) + 0.0
        self.standing: bool = bool(agent.get("isStanding", True))

    # ---------------------------------------------------------------- construction helpers
    def _insert(self, raw: dict[str, Any]) -> dict[str, Any]:
        o: dict[str, Any] = {}
        for k in OBJECT_KEYS:
            o[k] = raw[k] if k in raw else _DEFAULTS.get(k)
        bb = raw.get("axisAlignedBoundingBox") or {}
        c, s = bb.get("center") or raw["position"], bb.get("size") or {"x": 0.1, "y": 0.1, "z": 0.1}
        o["axisAlignedBoundingBox"] = aabb_dict(c["x"], c["y"], c["z"], s["x"], s["y"], s["z"])
        o["objectOrientedBoundingBox"] = None  # no oriented boxes in the emulator (brief: may be None)
        o["visible"] = o["isInteractable"] = False
        o["isMoving"] = False
        if o["receptacle"] and o["receptacleObjectIds"] is None:
            o["receptacleObjectIds"] = []
        self.objects[o["objectId"]] = o
        return o

    def _infer_direct_parent(self, o: dict[str, Any]) -> str | None:
        cands = [p for p in (o.get("parentReceptacles") or []) if p in self.objects]
        if not cands or o.get("isPickedUp"):
            return None
        if not o["pickupable"]:
            # Fixed furniture overlapping a cabinet's trigger box is not inside it (a fridge next to a drawer),
            # nor inside a pickupable object whose trigger box it overlaps (FloorPlan9's CounterTop lists a Plate).
            cands = [p for p in cands if self.objects[p]["objectType"] not in self.facts.must_be_open
                     and not self.objects[p]["pickupable"]] or [p for p in cands if not self.objects[p]["pickupable"]]
            if not cands:
                return None
        if len(cands) == 1:
            return cands[0]
        non_floor = [p for p in cands if self.objects[p]["objectType"] != "Floor"] or cands
        # The innermost candidate is the one that itself lies in another candidate (mug in machine on table).
        inner = [p for p in non_floor if set(self.objects[p].get("parentReceptacles") or []) & set(non_floor)]
        pool = inner or non_floor
        return min(pool, key=lambda p: self._volume(p))

    def _volume(self, oid: str) -> float:
        s = self.objects[oid]["axisAlignedBoundingBox"]["size"]
        return s["x"] * s["y"] * s["z"]

    def _floor_top(self) -> float:
        if self.floor_id is None:
            return 0.0
        bb = self.objects[self.floor_id]["axisAlignedBoundingBox"]
        return bb["center"]["y"] + bb["size"]["y"] / 2

    def _scene_bounds(self, recorded: dict[str, Any] | None) -> tuple[float, float, float, float, float, float]:
        if recorded and recorded.get("center") and recorded.get("size"):
            c, s = recorded["center"], recorded["size"]
            return (c["x"] - s["x"] / 2, c["x"] + s["x"] / 2, c["y"] - s["y"] / 2, c["y"] + s["y"] / 2,
                    c["z"] - s["z"] / 2, c["z"] + s["z"] / 2)
        xs, ys, zs = [], [], []
        for o in self.objects.values():
            bb = o["axisAlignedBoundingBox"]
            c, s = bb["center"], bb["size"]
            xs += [c["x"] - s["x"] / 2, c["x"] + s["x"] / 2]
            ys += [c["y"] - s["y"] / 2, c["y"] + s["y"] / 2]
            zs += [c["z"] - s["z"] / 2, c["z"] + s["z"] / 2]
        if not xs:
            return (-5.0, 5.0, -0.1, 3.0, -5.0, 5.0)
        return (min(xs) - 0.1, max(xs) + 0.1, min(ys) - 0.1, max(max(ys), 2.6) + 0.1, min(zs) - 0.1, max(zs) + 0.1)

    def _default_agent_position(self) -> dict[str, float]:
        """Deterministic start pose for scene-file resets: the floor's centre (the files carry no agent)."""
        if self.floor_id is not None:
            c = self.objects[self.floor_id]["axisAlignedBoundingBox"]["center"]
            return vec(round(c["x"] * 4) / 4, self.floor_top + AGENT_Y_DEFAULT, round(c["z"] * 4) / 4)
        return vec(0.0, AGENT_Y_DEFAULT, 0.0)

    # ---------------------------------------------------------------- geometry
    def center(self, oid: str) -> dict[str, float]:
        return self.objects[oid]["axisAlignedBoundingBox"]["center"]

    def size(self, oid: str) -> dict[str, float]:
        return self.objects[oid]["axisAlignedBoundingBox"]["size"]

    def interior(self, recep: str) -> dict[str, float]:
        """The box a receptacle holds things in: its AABB, except where the metadata box is a closed door alone.

        Five cabinets of the 120 iTHOR scenes (FloorPlan407's four under the sinks, one in FloorPlan318) report a box
        under :data:`DOOR_ONLY_M` deep behind a door ten times as wide; Unity places into a trigger box
        the metadata does not give, and ALFRED's expert puts spray bottles there. Such a box is taken as deep as wide.
        """
        r = self.size(recep)
        thin, wide = sorted((r["x"], r["z"]))
        if self.objects[recep]["objectType"] not in self.facts.in_receptacles or thin >= DOOR_ONLY_M or wide < 10 * thin:
            return r
        return {"x": wide, "y": r["y"], "z": wide}

    def camera_position(self) -> dict[str, float]:
        p = self.agent_position
        return vec(p["x"], p["y"] + (CAMERA_STANDING_OFFSET if self.standing else 0.0), p["z"])

    def hand_position(self) -> dict[str, float]:
        cam = self.camera_position()
        yaw = math.radians(self.agent_yaw)
        return vec(cam["x"] + HAND_FORWARD * math.sin(yaw), cam["y"] - HAND_DOWN, cam["z"] + HAND_FORWARD * math.cos(yaw))

    def move_object_to(self, oid: str, cx: float, cy: float, cz: float, yaw: float | None = None) -> None:
        """Move an object's AABB centre (and everything resting in it) to (cx, cy, cz)."""
        c = self.center(oid)
        self._translate(oid, cx - c["x"], cy - c["y"], cz - c["z"], yaw)

    def _translate(self, oid: str, dx: float, dy: float, dz: float, yaw: float | None = None) -> None:
        o = self.objects[oid]
        p, bb = o["position"], o["axisAlignedBoundingBox"]
        c, s = bb["center"], bb["size"]
        o["position"] = vec(p["x"] + dx, p["y"] + dy, p["z"] + dz)
        o["axisAlignedBoundingBox"] = aabb_dict(c["x"] + dx, c["y"] + dy, c["z"] + dz, s["x"], s["y"], s["z"])
        if yaw is not None:
            o["rotation"] = vec(o["rotation"]["x"], yaw, o["rotation"]["z"])
        for child in self.children.get(oid, ()):
            self._translate(child, dx, dy, dz)
        self.version += 1

    def bottom(self, oid: str) -> float:
        return self.center(oid)["y"] - self.size(oid)["y"] / 2

    def top(self, oid: str) -> float:
        return self.center(oid)["y"] + self.size(oid)["y"] / 2

    # ---------------------------------------------------------------- containment
    def enclosing_closed(self, oid: str) -> str | None:
        """The closed must-be-open receptacle (Fridge, Cabinet, …) the object is inside, if any."""
        p = self.parent.get(oid)
        seen = 0
        while p is not None and seen < 16:
            po = self.objects[p]
            if po["openable"] and not po["isOpen"] and po["objectType"] in self.facts.must_be_open:
                return p
            p, seen = self.parent.get(p), seen + 1
        return None

    def ancestors(self, oid: str) -> list[str]:
        out, p = [], self.parent.get(oid)
        while p is not None and len(out) < 16:
            out.append(p)
            p = self.parent.get(p)
        return out

    def descendants(self, oid: str) -> list[str]:
        out: list[str] = []
        stack = list(self.children.get(oid, ()))
        while stack:
            c = stack.pop()
            out.append(c)
            stack.extend(self.children.get(c, ()))
        return out

    def _parent_receptacles(self, oid: str) -> list[str] | None:
        direct = self.parent.get(oid)
        if direct is None:
            return None
        out = [direct]
        dobj = self.objects[direct]
        grand = self.parent.get(direct)
        if grand is not None and (dobj["pickupable"] or dobj["moveable"]) and grand != self.floor_id:
            out.append(grand)  # a movable receptacle's contents also lie in its support's trigger box
        enclosed = (not dobj["pickupable"]) and dobj["objectType"] in self.facts.must_be_open
        if (self.floor_id is not None and self.floor_id not in out and not enclosed
                and self.bottom(oid) - self.floor_top < FLOOR_BOX_HEIGHT):
            out.append(self.floor_id)
        return out

    def refresh_containment(self, roots: Iterable[str]) -> None:
        """Recompute parentReceptacles/receptacleObjectIds for ``roots`` and everything resting in them."""
        todo: list[str] = []
        for r in roots:
            todo.append(r)
            todo.extend(self.descendants(r))
        for oid in todo:
            o = self.objects[oid]
            old = o["parentReceptacles"] or []
            new = self._parent_receptacles(oid)
            if oid == self.held:
                new = None
            new_l = new or []
            for r in old:
                if r not in new_l and r in self.objects:
                    ids = self.objects[r]["receptacleObjectIds"] or []
                    self.objects[r]["receptacleObjectIds"] = [i for i in ids if i != oid]
            for r in new_l:
                ro = self.objects[r]
                ids = ro["receptacleObjectIds"] or []
                if oid not in ids:
                    ro["receptacleObjectIds"] = ids + [oid]
            o["parentReceptacles"] = new

    def set_parent(self, oid: str, recep: str | None) -> None:
        """Re-home ``oid`` under ``recep`` (None = held/free) and refresh containment metadata."""
        old = self.parent.get(oid)
        if old is not None and oid in self.children.get(old, []):
            self.children[old] = [c for c in self.children[old] if c != oid]
        self.parent[oid] = recep
        if recep is not None:
            self.children.setdefault(recep, []).append(oid)
        self.refresh_containment([oid])
        self.version += 1

    # ---------------------------------------------------------------- capacity model
    def footprint_fit(self, oid: str, recep: str, scale: float = 1.0) -> float | None:
        """Smallest footprint area of ``oid`` that fits ``recep``'s box, or None if no orientation fits.

        Orientations: yaw swaps of x/z; types not in AlwaysPlaceUpright (§1.3) may also be
        stood on end, which keeps ALFRED's pencil-in-mug style placements feasible.
        """
        s, r = self.size(oid), self.interior(recep)
        rt = self.objects[recep]["objectType"]
        if rt not in self.facts.in_receptacles:
            # Surfaces and open containers: Unity needs only a free spawn point on the surface and
            # objects may overhang, so only the free area is checked (the smallest face, as packed).
            d = sorted((s["x"], s["y"], s["z"]))
            return d[0] * d[1]
        check_height = True  # InReceptacles: all 8 corners inside the box (§1.3)
        lin = math.sqrt(scale)
        rx, ry, rz = r["x"] * lin + 0.02, r["y"] + 0.02, r["z"] * lin + 0.02  # 2 cm slack for rounding
        dims = (s["x"], s["y"], s["z"])
        perms = [(0, 1, 2), (2, 1, 0)]
        if self.objects[oid]["objectType"] not in self.facts.always_upright:
            perms += [(1, 0, 2), (1, 2, 0), (0, 2, 1), (2, 0, 1)]
        best: float | None = None
        for a, b, c in perms:
            fx, fy, fz = dims[a], dims[b], dims[c]
            if fx <= rx and fz <= rz and (not check_height or fy <= ry):
                area = fx * fz
                best = area if best is None or area < best else best
        return best

    def free_area(self, recep: str) -> float:
        """Usable floor area of a receptacle minus what its current direct contents occupy."""
        r = self.interior(recep)
        area = min(r["x"] * r["z"] * self.capacity_scale.get(recep, 1.0), self.area_limit.get(recep, math.inf))
        used = 0.0
        for c in self.children.get(recep, ()):
            if c == self.held or not self.objects[c]["pickupable"]:
                continue  # fixed fittings (faucets, appliances) sit mostly outside the usable area
            cs = self.size(c)
            used += min(cs["x"] * cs["z"], cs["x"] * cs["y"], cs["y"] * cs["z"])  # as packed: smallest face
        return area - used

    # ---------------------------------------------------------------- stable manipulation API
    def place_object(self, obj_id: str, receptacle_id: str) -> None:
        """Put ``obj_id`` into/onto ``receptacle_id`` (no checks: for initial states and fault injection)."""
        self._require(obj_id)
        self._require(receptacle_id)
        if self.held == obj_id:
            self.held = None
            self.objects[obj_id]["isPickedUp"] = False
        cx, cy, cz = self.placement_point(obj_id, receptacle_id)
        self.move_object_to(obj_id, cx, cy, cz)
        self.set_parent(obj_id, receptacle_id)

    def placement_point(self, oid: str, recep: str) -> tuple[float, float, float]:
        """Deterministic resting point: a slot on the receptacle's box, bottom-resting or on top (§1.3 classes)."""
        rc, rs, s = self.center(recep), self.size(recep), self.size(oid)
        k = len([c for c in self.children.get(recep, ()) if c != oid])
        ox = ((k % 3) - 1) * 0.25 * rs["x"]  # slots on a 3x3 pattern so items do not coincide
        oz = (((k // 3) % 3) - 1) * 0.25 * rs["z"]
        rt = self.objects[recep]["objectType"]
        inside = (rt in self.facts.in_receptacles or rt in self.facts.in_bottom_four
                  or rt in self.facts.basin_types or rt in self.facts.object_specific)
        base = (rc["y"] - rs["y"] / 2) if inside else (rc["y"] + rs["y"] / 2)
        if rt == "Floor":
            base = self.floor_top
        return rc["x"] + ox, base + s["y"] / 2 + 0.001, rc["z"] + oz

    def set_object_state(self, obj_id: str, **fields: Any) -> None:
        """Overwrite metadata fields (e.g. ``isDirty=True``, ``isOpen=False``); openness follows isOpen."""
        o = self._require(obj_id)
        unknown = set(fields) - set(OBJECT_KEYS)
        if unknown:
            raise KeyError(f"not object metadata fields: {sorted(unknown)}")
        for k, v in fields.items():
            o[k] = v
        if "isOpen" in fields and "openness" not in fields:
            o["openness"] = 1.0 if fields["isOpen"] else 0.0
        if "isFilledWithLiquid" in fields and not fields["isFilledWithLiquid"] and "fillLiquid" not in fields:
            o["fillLiquid"] = None
        self.version += 1

    def give_to_agent(self, obj_id: str) -> None:
        """Make ``obj_id`` the held object (replacing nothing: raises if the hand is full)."""
        o = self._require(obj_id)
        if self.held is not None and self.held != obj_id:
            raise ValueError(f"agent already holds {self.held}")
        self.held = obj_id
        o["isPickedUp"] = True
        hp = self.hand_position()
        self.move_object_to(obj_id, hp["x"], hp["y"], hp["z"], yaw=self.agent_yaw)
        self.set_parent(obj_id, None)

    def set_occluded_when_standing(self, obj_id: str, flag: bool = True, only_in: str | None = None) -> None:
        """Mark an object hidden from a standing agent (needs Crouch), e.g. a bottle low in the fridge.

        ``only_in`` (a receptacle objectId or an objectType) limits the occlusion to the times the object
        rests inside that receptacle, so the same bottle is visible on the table but not low in the fridge.
        """
        self._require(obj_id)
        if flag:
            self.occluded_when_standing[obj_id] = only_in
        else:
            self.occluded_when_standing.pop(obj_id, None)
        self.version += 1

    def is_occluded_when_standing(self, obj_id: str) -> bool:
        """Is ``obj_id`` hidden from a standing agent right now (see :meth:`set_occluded_when_standing`)?"""
        if obj_id not in self.occluded_when_standing:
            return False
        where = self.occluded_when_standing[obj_id]
        if where is None:
            return True
        parents = self.objects[obj_id].get("parentReceptacles") or []
        return any(p == where or (p in self.objects and self.objects[p]["objectType"] == where) for p in parents)

    def set_receptacle_capacity(self, recep_id: str, scale: float) -> None:
        """Scale a receptacle's usable area (0 = full, 1 = its whole box) for the capacity model."""
        self._require(recep_id)
        self.capacity_scale[recep_id] = float(scale)

    def limit_receptacle_area(self, recep_id: str, area: float) -> None:
        """Cap a receptacle's usable floor area (m²): with contents that cover it, it is full until one is taken out."""
        self._require(recep_id)
        self.area_limit[recep_id] = max(0.0, float(area))

    def occupied_area(self, recep: str) -> float:
        """Floor area its direct pickupable contents cover, as :meth:`free_area` counts them."""
        r = self.size(recep)
        return min(r["x"] * r["z"] * self.capacity_scale.get(recep, 1.0), self.area_limit.get(recep, math.inf)) - self.free_area(recep)

    def remove_object(self, obj_id: str) -> None:
        """Delete an object (its contents drop to its own parent)."""
        self._require(obj_id)
        parent = self.parent.get(obj_id)
        for c in list(self.children.get(obj_id, ())):
            self.set_parent(c, parent)
        self.set_parent(obj_id, None)
        for o in self.objects.values():
            if o["controlledObjects"] and obj_id in o["controlledObjects"]:
                o["controlledObjects"] = [i for i in o["controlledObjects"] if i != obj_id]
        if self.held == obj_id:
            self.held = None
        del self.objects[obj_id]
        self.parent.pop(obj_id, None)
        self.children.pop(obj_id, None)
        self.occluded_when_standing.pop(obj_id, None)
        self.version += 1

    def add_object(self, obj: dict[str, Any], receptacle_id: str | None = None) -> dict[str, Any]:
        """Add an object from a metadata-like dict (needs objectId, objectType, position); optionally place it."""
        for k in ("objectId", "objectType", "position"):
            if k not in obj:
                raise KeyError(f"add_object needs {k!r}")
        if obj["objectId"] in self.objects:
            raise ValueError(f"object {obj['objectId']} already exists")
        raw = dict(obj)
        raw.setdefault("name", f"{obj['objectType']}_emu{len(self.objects):04d}")
        raw.setdefault("assetId", f"{obj['objectType']}_1")
        o = self._insert(raw)
        self.parent[o["objectId"]] = None
        parent = receptacle_id or self._infer_direct_parent(o)
        o["parentReceptacles"] = None
        if parent is not None:
            if receptacle_id:
                self.place_object(o["objectId"], parent)
            else:
                self.set_parent(o["objectId"], parent)
        self.version += 1
        return o

    def _require(self, oid: str) -> dict[str, Any]:
        try:
            return self.objects[oid]
        except KeyError:
            raise KeyError(f"no object {oid!r} in the world") from None
