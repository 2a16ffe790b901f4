"""``Emulator``: an embedded, symbolic ai2thor 5.0.0 world (object state, not pixels).

Usage::

    from sim.emulator import Emulator
    emu = Emulator()
    ev = emu.reset("FloorPlan1")
    ev = emu.step("GoToObject", objectId="Fridge|-02.10|+00.00|+01.07")
    ev = emu.step(action="OpenObject", objectId="Fridge|-02.10|+00.00|+01.07")
    assert ev and ev.get_object("Fridge|-02.10|+00.00|+01.07")["isOpen"]

Rules follow the fact sheet of the project (sections cited as §n in comments). The
models that replace Unity physics (visibility, capacity, GoToObject, movement) are
described in ``sim/emulator/README.md``.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Any

from sim.emulator.dispatch import DispatchError, validate
from sim.emulator.typefacts import TypeFacts, load_type_facts
from sim.emulator.visibility import VisibilityModel
from sim.emulator.world import AGENT_Y_DEFAULT, CAMERA_STANDING_OFFSET, HAND_DOWN, HAND_FORWARD, World, aabb_dict, vec
from sim.event import Event, MetadataWrapper
from sim.scenes import json_copy, list_scenes, load_scene_metadata, normalize_scene_name, scene_objects_raw

TRACE = "  at UnityStandardAssets.Characters.FirstPerson.PhysicsRemoteFPSAgentController.{a} () [0x00000] in <emulator>:0"
LIQUIDS = ("water", "coffee", "wine")  # §2.4
MAX_UP, MAX_DOWN = 30.0, 60.0  # §3.10 horizon limits
APPROACH_GAP = 0.55  # m between the object's box and the GoToObject stand point


class ActionFailed(Exception):
    """An action that runs but fails: plain message, or a thrown C# exception (prefix + trace, §3.1)."""

    def __init__(self, message: str, thrown: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.thrown = thrown


def _v3(v: dict[str, float]) -> str:
    """Unity's Vector3.ToString() (two decimals)."""
    return f"({v['x']:.2f}, {v['y']:.2f}, {v['z']:.2f})"


def _complete_from_scene(md: dict[str, Any]) -> None:
    """Fill keys a trimmed recording lacks (AABB, mass, assetId, …) from the vendored scene of the same name.

    The AABB is taken from the scene file and shifted by the object's displacement, so
    recorded metadata without boxes still drives the capacity and visibility models.
    """
    try:  # read-only: what is taken from it is copied below
        base = {o["objectId"]: o for o in scene_objects_raw(normalize_scene_name(md["sceneName"]))}
    except ValueError:
        return
    for o in md["objects"]:
        b = base.get(o.get("objectId"))
        if b is None:
            continue
        for k, v in b.items():
            if k not in o:
                o[k] = json_copy(v)
        if "axisAlignedBoundingBox" in b and o.get("position") and b.get("position"):
            d = {k: o["position"][k] - b["position"][k] for k in ("x", "y", "z")}
            c = b["axisAlignedBoundingBox"]["center"]
            o["axisAlignedBoundingBox"] = {"center": {k: c[k] + d[k] for k in ("x", "y", "z")},
                                           "size": dict(b["axisAlignedBoundingBox"]["size"])}


# action → handler method name (names, not bound methods: a table of those would make every emulator a reference cycle)
_HANDLERS: dict[str, str] = {
    "PickupObject": "_pickup", "PutObject": "_put", "OpenObject": "_open",
    "CloseObject": "_close", "ToggleObjectOn": "_toggle_on", "ToggleObjectOff": "_toggle_off",
    "SliceObject": "_slice", "BreakObject": "_break", "DirtyObject": "_dirty",
    "CleanObject": "_clean", "FillObjectWithLiquid": "_fill", "EmptyLiquidFromObject": "_empty",
    "UseUpObject": "_use_up", "CookObject": "_cook", "DropHandObject": "_drop",
    "DropHeldObject": "_drop", "Crouch": "_crouch", "Stand": "_stand", "LookUp": "_look_up",
    "LookDown": "_look_down", "MoveAhead": "_move", "MoveBack": "_move", "MoveLeft": "_move",
    "MoveRight": "_move", "RotateLeft": "_rotate", "RotateRight": "_rotate",
    "Teleport": "_teleport", "TeleportFull": "_teleport",
    "GetReachablePositions": "_reachable", "GetInteractablePoses": "_interactable_poses",
    "GoToObject": "_goto", "Pass": "_noop", "NoOp": "_noop", "Done": "_noop",
    "Initialize": "_initialize", "GetScenesInBuild": "_scenes_in_build",
}


class Emulator:
    """Embedded world implementing ``sim.protocol.SimBackend``; also exposes the world-manipulation API."""

    def __init__(self, visibility_distance: float = 1.5, grid_size: float = 0.25, facts: TypeFacts | None = None) -> None:
        self.facts = facts or load_type_facts()
        self.visibility = VisibilityModel(visibility_distance)
        self.grid_size = grid_size
        self.world: World | None = None
        self._last_event: Event | None = None
        self._time = 0.0
        self._vis_key: tuple[Any, ...] | None = None
        self._vis: dict[str, bool] = {}
        self._dist: dict[str, float] = {}
        self._basin_of: dict[str, str] = {}
        self._action = ""

    # ================================================================= protocol
    def reset(self, scene: str | dict[str, Any] = "FloorPlan1") -> Event:
        """Load a vendored scene by name or any recorded metadata dict (objects list, optional agent pose)."""
        if isinstance(scene, str):
            md = load_scene_metadata(scene)  # raises ValueError for unknown scenes, as Controller.reset does
            md["sceneName"] = f"{md['sceneName']}_physics"  # §4.4: FloorPlanN → FloorPlanN_physics
        elif isinstance(scene, dict):
            if "objects" not in scene:
                raise ValueError("metadata dict needs an 'objects' list")
            md = json_copy(scene)
            name = str(md.get("sceneName") or md.get("scene") or "FloorPlan1")
            md["sceneName"] = name if name.endswith("_physics") or not name.startswith("FloorPlan") else f"{name}_physics"
            _complete_from_scene(md)
        else:
            raise TypeError(f"scene must be a name or a metadata dict, not {type(scene).__name__}")
        self.world = World(md, self.facts)
        self.world.scene_name = md["sceneName"]
        self._time = 0.0
        self._vis_key = None
        self._index_water()
        self._apply_context()
        self._last_event = self._emit("Initialize", True, "", None, {"cameraNearPlane": 0.01, "cameraFarPlane": 20.0})
        return self._last_event

    def step(self, action: str | dict[str, Any] | None = None, **kwargs: Any) -> Event:
        """Run one action like ``Controller.step``; ValueError for dispatcher errors (§3.1)."""
        if self.world is None:
            self.reset()
        if isinstance(action, dict):
            kw = dict(action)
            kw.update(kwargs)
        else:
            kw = dict(kwargs)
            if action is not None:
                kw["action"] = action
        name = kw.pop("action", None)
        raise_for_failure = bool(kw.pop("raise_for_failure", False))
        if isinstance(kw.get("rotation"), (int, float)) and not isinstance(kw.get("rotation"), bool):
            kw["rotation"] = {"y": float(kw["rotation"])}  # P1 Controller.step converts a float rotation
        if name is None:
            raise ValueError("no action given")
        name = str(name)
        self._action = name
        try:
            args = validate(name, kw)
        except DispatchError as e:
            self._last_event = self._emit(name, False, e.message, e.code, None)
            raise ValueError(e.message) from None
        try:
            ret = getattr(self, _HANDLERS[name])(args)
        except ActionFailed as e:
            msg = f"{e.thrown}: {e.message}. trace: {TRACE.format(a=name)}" if e.thrown else e.message
            self._last_event = self._emit(name, False, msg, "UnhandledException" if e.thrown else None, None)
            if raise_for_failure:
                raise RuntimeError(msg)
            return self._last_event
        self._apply_context()
        self._last_event = self._emit(name, True, "", None, ret)
        return self._last_event

    @property
    def last_event(self) -> Event:
        if self._last_event is None:
            raise RuntimeError("call reset() first")
        return self._last_event

    def stop(self) -> None:
        """Nothing to release; kept for the protocol."""
        self.world = None

    # ================================================================= manipulation API (stable)
    def _w(self) -> World:
        if self.world is None:
            raise RuntimeError("call reset() first")
        return self.world

    def place_object(self, obj_id: str, receptacle_id: str) -> None:
        """Place ``obj_id`` in/on ``receptacle_id`` without any check (initial states, faults)."""
        self._w().place_object(obj_id, receptacle_id)
        self._changed()

    def set_object_state(self, obj_id: str, **fields: Any) -> None:
        """Overwrite object metadata fields, e.g. ``set_object_state(id, isDirty=True)``."""
        self._w().set_object_state(obj_id, **fields)
        for knob in self._w().objects.values():  # keep burners in step with a knob set directly
            if knob["objectId"] == obj_id and knob["controlledObjects"] and "isToggled" in fields:
                for b in knob["controlledObjects"]:
                    if b in self._w().objects:
                        self._w().objects[b]["isToggled"] = bool(fields["isToggled"])
        self._changed()

    def give_to_agent(self, obj_id: str) -> None:
        """Put ``obj_id`` in the agent's hand (raises ValueError if the hand is full)."""
        self._w().give_to_agent(obj_id)
        self._changed()

    def set_occluded_when_standing(self, obj_id: str, flag: bool = True, only_in: str | None = None) -> None:
        """Hide ``obj_id`` from a standing agent (only Crouch reveals it), optionally only while inside ``only_in``."""
        self._w().set_occluded_when_standing(obj_id, flag, only_in)
        self._changed()

    def set_receptacle_capacity(self, recep_id: str, scale: float) -> None:
        """Scale a receptacle's usable area; 0 makes every placement fail with 'No valid positions…'."""
        self._w().set_receptacle_capacity(recep_id, scale)

    def limit_receptacle_area(self, recep_id: str, area: float) -> None:
        """Cap a receptacle's usable floor area in m² (see :meth:`World.limit_receptacle_area`)."""
        self._w().limit_receptacle_area(recep_id, area)

    def remove_object(self, obj_id: str) -> None:
        self._w().remove_object(obj_id)
        self._changed()

    def add_object(self, obj: dict[str, Any], receptacle_id: str | None = None) -> dict[str, Any]:
        o = self._w().add_object(obj, receptacle_id)
        self._index_water()
        self._changed()
        return o

    def set_agent_pose(self, position: dict[str, float] | None = None, rotation: float | dict[str, float] | None = None,
                       horizon: float | None = None, standing: bool | None = None) -> None:
        """Move the agent without checks (the held object follows)."""
        w = self._w()
        if position is not None:
            w.agent_position = vec(position["x"], position.get("y", w.agent_position["y"]), position["z"])
        if rotation is not None:
            w.agent_yaw = float(rotation["y"] if isinstance(rotation, dict) else rotation) % 360.0
        if horizon is not None:
            w.horizon = float(horizon)
        if standing is not None:
            w.standing = bool(standing)
        self._carry_held()
        self._changed()

    def metadata(self) -> dict[str, Any]:
        """Current per-agent metadata (after API edits), keeping the last action's result fields."""
        le = self._last_event
        m = le.metadata if le is not None else {}
        ev = self._emit(m.get("lastAction", "Initialize"), m.get("lastActionSuccess", True),
                        m.get("errorMessage", ""), m.get("errorCode"), m.get("actionReturn"))
        return ev.metadata

    def _changed(self) -> None:
        self._apply_context()
        self._vis_key = None
        if self._last_event is not None:
            self._last_event = Event(self.metadata())

    # ================================================================= metadata
    def _visibility(self) -> tuple[dict[str, bool], dict[str, float]]:
        w = self._w()
        p = w.agent_position
        key = (id(w), w.version, len(w.objects), p["x"], p["y"], p["z"], w.agent_yaw, w.horizon, w.standing, w.held)
        if key != self._vis_key:
            self._vis, self._dist = self.visibility.compute(w)
            self._vis_key = key
        return self._vis, self._dist

    def _emit(self, action: str, ok: bool, err: str, error_code: str | None, ret: Any) -> Event:
        """Build the per-agent metadata (§4.3 key set) for the current world state."""
        w = self._w()
        vis, dist = self._visibility()
        objs = []
        for oid, o in w.objects.items():
            e = dict(o)
            v = vis.get(oid, False)
            e["visible"] = v
            e["isInteractable"] = v
            e["distance"] = dist.get(oid, 0.0)
            objs.append(e)
        cam = w.camera_position()
        hand = w.hand_position()
        held = w.objects.get(w.held) if w.held else None
        x0, x1, y0, y1, z0, z1 = w.bounds
        self._time += 0.0 if action == "Initialize" else 0.1
        md: dict[str, Any] = {
            "objects": objs,
            "isSceneAtRest": True,
            "agent": {"name": "agent", "position": dict(w.agent_position),
                      "rotation": {"x": 0.0, "y": w.agent_yaw, "z": 0.0}, "cameraHorizon": w.horizon,
                      "isStanding": w.standing, "inHighFrictionArea": False},
            "heldObjectPose": {"position": dict(held["position"]) if held else hand,
                               "rotation": dict(held["rotation"]) if held else {"x": 0.0, "y": w.agent_yaw, "z": 0.0},
                               "localPosition": {"x": 0.0, "y": -HAND_DOWN, "z": HAND_FORWARD},
                               "localRotation": {"x": 0.0, "y": 0.0, "z": 0.0}},
            "arm": None,
            "fov": 90.0,
            "cameraPosition": cam,
            "cameraOrthSize": -1.0,
            "thirdPartyCameras": [],
            "collided": False,
            "collidedObjects": [],
            "inventoryObjects": [{"objectId": held["objectId"], "objectType": held["objectType"]}] if held else [],
            "sceneName": w.scene_name,
            "lastAction": action,
            "errorMessage": err,
            "errorCode": error_code,
            "lastActionSuccess": ok,
            "screenWidth": 300,
            "screenHeight": 300,
            "agentId": 0,
            "depthFormat": "Meters",
            "flatSurfacesOnGrid": [],
            "distances": [],
            "normals": [],
            "isOpenableGrid": [],
            "segmentedObjectIds": [],
            "objectIdsInBox": [],
            "actionIntReturn": 0,
            "actionFloatReturn": 0.0,
            "actionStringsReturn": [],
            "actionFloatsReturn": [],
            "actionVector3sReturn": [],
            "visibleRange": None,
            "currentTime": self._time,
            "sceneBounds": aabb_dict((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2, x1 - x0, y1 - y0, z1 - z0),
            "actionReturn": ret,
        }
        return Event(MetadataWrapper(md))

    # ================================================================= helpers
    def _fail(self, msg: str, thrown: str | None = None) -> ActionFailed:
        return ActionFailed(msg, thrown)

    def _resolve(self, oid: Any, force: bool) -> dict[str, Any]:
        """§3.1 getInteractableSimObjectFromId, checks in order; thrown exceptions."""
        w = self._w()
        if oid is None or oid not in w.objects:
            raise self._fail(f"objectId: {oid} is not the objectId on any object in the scene!", "ArgumentException")
        if not force:
            vis, _ = self._visibility()
            if not vis.get(oid, False):
                raise self._fail("Target object not found within the specified visibility.", "NullReferenceException")
        return w.objects[oid]

    def _target(self, args: dict[str, Any]) -> dict[str, Any]:
        if "objectId" not in args and "x" in args:
            # The emulator renders nothing, so screen-coordinate targeting has nothing to hit (§3.1).
            x, y = args.get("x", 0.0), args.get("y", 0.0)
            if not (0 <= x <= 1 and 0 <= y <= 1):
                raise self._fail("x/y must be in [0:1]")
            raise self._fail(f"No SimObject found at (x: {x}, y: {y})")
        return self._resolve(args.get("objectId"), bool(args.get("forceAction", False)))

    def _carry_held(self) -> None:
        w = self._w()
        if w.held:
            hp = w.hand_position()
            w.move_object_to(w.held, hp["x"], hp["y"], hp["z"], yaw=w.agent_yaw)

    def _is_controlled(self, oid: str) -> bool:
        return any(o["controlledObjects"] and oid in o["controlledObjects"] for o in self._w().objects.values())

    # ================================================================= interaction actions
    def _pickup(self, a: dict[str, Any]) -> Any:
        w = self._w()
        o = self._target(a)
        oid = o["objectId"]
        if not o["pickupable"]:  # §3.2 step 1
            raise self._fail(f"{oid} must have the property CanPickup to be picked up.", "InvalidOperationException")
        if w.held is not None:  # §3.2 step 2
            raise self._fail("Agent hand has something in it already! Can't pick up anything else",
                             "InvalidOperationException")
        rot = o["rotation"]
        upright = abs(((rot["x"] + 180) % 360) - 180) <= 60 and abs(((rot["z"] + 180) % 360) - 180) <= 60
        old_parent = w.parent.get(oid)
        for c in list(w.children.get(oid, ())):
            co = w.objects[c]
            # §3.2: pickupable contents go along when upright; a sliced (deactivated) source stays behind.
            if not upright or not co["pickupable"] or co["isSliced"]:
                w.set_parent(c, old_parent)
        w.held = oid
        o["isPickedUp"] = True
        hp = w.hand_position()
        w.move_object_to(oid, hp["x"], hp["y"], hp["z"], yaw=w.agent_yaw)
        w.set_parent(oid, None)  # §2.9 parentReceptacles None while held
        return oid

    def _put(self, a: dict[str, Any]) -> Any:
        w = self._w()
        r = self._target(a)  # §3.3 step 1: receptacle resolution runs before the hand check
        rid = r["objectId"]
        force = bool(a.get("forceAction", False))
        if w.held is None:  # §3.3 step 2
            raise self._fail("Can't place an object if Agent isn't holding anything", "InvalidOperationException")
        held = w.objects[w.held]
        if not r["receptacle"]:  # §3.3 step 4
            raise self._fail("This target object is NOT a receptacle!", "InvalidOperationException")
        if r["openable"] and r["objectType"] in self.facts.must_be_open and not r["isOpen"]:  # §3.3 step 5
            raise self._fail("Target openable Receptacle is CLOSED, can't place if target is not open!",
                             "InvalidOperationException")
        osr = self.facts.object_specific.get(r["objectType"])
        if osr is not None:  # §3.3 step 6: object-specific receptacle
            if any(c != w.held for c in w.children.get(rid, ())):
                raise self._fail(f"{r['name']} is full right now", "InvalidOperationException")
            if held["objectType"] not in osr:
                raise self._fail(f"{held['name']} is not a valid Object Type to be placed in {r['name']}",
                                 "InvalidOperationException")
        else:
            allowed = self.facts.placement_restrictions(held["objectType"])
            if not force and allowed is not None and r["objectType"] not in allowed:  # §3.3 step 7
                raise self._fail(f"{held['name']} cannot be placed in {r['name']}", "InvalidOperationException")
            # §3.3 step 8: spawn-point search, modelled by the footprint/free-area capacity model.
            scale = w.capacity_scale.get(rid, 1.0)
            need = w.footprint_fit(w.held, rid, scale) if scale > 0 else None
            if rid == w.held or rid in w.descendants(w.held) or need is None or need > w.free_area(rid) + 1e-9:
                raise self._fail("No valid positions to place object found")
        oid = w.held
        w.held = None
        held["isPickedUp"] = False
        cx, cy, cz = w.placement_point(oid, rid)
        w.move_object_to(oid, cx, cy, cz)
        w.set_parent(oid, rid)
        return None

    def _set_openness(self, a: dict[str, Any], openness: float) -> None:
        o = self._target(a)
        oid = o["objectId"]
        if not o["openable"]:  # §3.4 step 4
            raise self._fail(f"{oid} is not an Openable object")
        if openness > 0 and o["objectType"] in self.facts.must_be_off_to_open and o["isToggled"]:  # §3.4 step 5
            raise self._fail("Target must be OFF to open!")
        o["openness"] = float(openness)
        o["isOpen"] = openness > 0
        self._w().version += 1

    def _open(self, a: dict[str, Any]) -> Any:
        openness = a.get("openness", 1.0)
        if a.get("moveMagnitude") is not None:  # §3.4 legacy alias: 0 means 1
            openness = a["moveMagnitude"] or 1.0
        if not 0.0 <= openness <= 1.0:  # §3.4 step 1
            raise self._fail("openness must be in [0:1]")
        self._set_openness(a, openness)
        return None

    def _close(self, a: dict[str, Any]) -> Any:
        self._set_openness(a, 0.0)
        return None

    def _toggle(self, a: dict[str, Any], on: bool) -> Any:
        o = self._target(a)
        oid = o["objectId"]
        if not o["toggleable"]:
            if self._is_controlled(oid):  # §3.5 step 4 (StoveBurner: CanToggleOnOff, not self-controlled)
                raise self._fail("target object is controlled by another sim object. target object cannot be "
                                 "turned on/off directly")
            raise self._fail("object is not toggleable.")  # §3.5 step 3
        if on and o["isToggled"]:
            raise self._fail("can't toggle object on if it's already on!")
        if not on and not o["isToggled"]:
            raise self._fail("can't toggle object off if it's already off!")
        if on and o["objectType"] in self.facts.must_be_closed_to_turn_on and o["isOpen"]:  # §3.5 step 6
            raise self._fail("Target must be closed to Toggle On!")
        if on and o["isBroken"]:  # §3.5 step 7
            raise self._fail("Target is broken and cannot be Toggled On!")
        o["isToggled"] = on
        for c in o["controlledObjects"] or []:  # §2.8 controlled objects follow the controller
            if c in self._w().objects:
                self._w().objects[c]["isToggled"] = on
        return None

    def _toggle_on(self, a: dict[str, Any]) -> Any:
        return self._toggle(a, True)

    def _toggle_off(self, a: dict[str, Any]) -> Any:
        return self._toggle(a, False)

    def _spawn_pieces(self, src: dict[str, Any], piece_type: str, n: int) -> list[str]:
        """Create ``<srcId>|<Type>_<k>`` pieces along the source's longest horizontal axis (§2.5)."""
        w = self._w()
        c, s = src["axisAlignedBoundingBox"]["center"], src["axisAlignedBoundingBox"]["size"]
        along_x = s["x"] >= s["z"]
        L = s["x"] if along_x else s["z"]
        flags = self.facts.default_flags(piece_type)
        parent = w.parent.get(src["objectId"])
        ids = []
        for k in range(n):
            off = -L / 2 + (k + 0.5) * L / n
            cx, cz = (c["x"] + off, c["z"]) if along_x else (c["x"], c["z"] + off)
            sx, sz = (L / n, s["z"]) if along_x else (s["x"], L / n)
            pid = f"{src['objectId']}|{piece_type}_{k}"
            if pid in w.objects:
                continue
            py = c["y"] - s["y"] / 2 + s["y"] / 2
            raw = {
                "objectId": pid, "objectType": piece_type, "name": f"{piece_type}_{k}_{src['name']}",
                "assetId": f"{src.get('assetId') or piece_type}_Slice_{k + 1}" if n > 1 else f"{piece_type}_1",
                "position": vec(cx, py, cz), "rotation": dict(src["rotation"]),
                "axisAlignedBoundingBox": {"center": vec(cx, py, cz), "size": vec(sx, s["y"], sz)},
                "mass": (src["mass"] or 0.0) / n, "salientMaterials": self.facts.salient_materials(piece_type)
                # §2.2/§2.5: Slice() instantiates fresh prefabs and propagates only Cook(); a new piece is at
                # room temperature until a heat/cold zone touches it (the contextual pass below)
                or src["salientMaterials"], "temperature": "RoomTemp",
                **{k2: bool(v) for k2, v in flags.items()},
            }
            o = w.add_object(raw)
            if o["cookable"] and src["isCooked"]:  # §2.2: slicing a cooked object yields cooked pieces
                o["isCooked"] = True
            if parent is not None:
                w.set_parent(pid, parent)
            ids.append(pid)
        return ids

    def _slice(self, a: dict[str, Any]) -> Any:
        o = self._target(a)
        if o["objectId"] == self._w().held:  # §3.6
            raise self._fail("target object cannot be sliced if it is in the agent's hand")
        if not o["sliceable"]:
            raise self._fail(f"{o['name']} Does not have the CanBeSliced property!")
        if o["isSliced"]:  # §2.5 Slice() returns early on a sliced object
            return None
        piece = self.facts.slices.get(o["objectType"])
        o["isSliced"] = True
        if piece is not None:
            self._spawn_pieces(o, piece[0], piece[1])
        return None

    def _break(self, a: dict[str, Any]) -> Any:
        w = self._w()
        o = self._target(a)
        oid = o["objectId"]
        if not o["breakable"]:
            raise self._fail(f"{o['name']} does not have the CanBreak property!!")
        if w.held == oid:  # §3.7: a held object is dropped (contents released, hand cleared) before breaking
            w.held = None
            o["isPickedUp"] = False
            self._land(oid)
        o["isBroken"] = True
        if o["toggleable"] and o["isToggled"]:  # §2.6 broken screens switch off
            o["isToggled"] = False
        if o["objectType"] in self.facts.breaks:
            self._spawn_pieces(o, self.facts.breaks[o["objectType"]], 1)
        return None

    def _dirty(self, a: dict[str, Any]) -> Any:
        o = self._target(a)
        if not o["dirtyable"]:
            raise self._fail(f"{o['name']} does not have CanBeDirty property!")
        if o["isDirty"]:
            raise self._fail(f"{o['name']} is already dirty!")
        o["isDirty"] = True
        return None

    def _clean(self, a: dict[str, Any]) -> Any:
        o = self._target(a)
        if not o["dirtyable"]:
            raise self._fail(f"{o['name']} does not have dirtyable property!")
        if not o["isDirty"]:
            raise self._fail(f"{o['name']} is already Clean!")
        o["isDirty"] = False
        return None

    def _fill(self, a: dict[str, Any]) -> Any:
        liquid = a.get("fillLiquid")
        if not liquid:  # §3.7: FillObjectWithLiquid's failures are thrown
            raise self._fail("Missing Liquid string for FillObject action", "ArgumentException")
        o = self._target(a)
        if not o["canFillWithLiquid"]:
            raise self._fail(f"{o['name']} does not have CanBeFilled property!", "InvalidOperationException")
        liquid = str(liquid).lower()
        if liquid not in LIQUIDS:
            raise self._fail(f"{liquid} is not a valid Liquid Type", "ArgumentException")
        if o["isFilledWithLiquid"]:
            raise self._fail(f"{o['name']} is already Filled!", "InvalidOperationException")
        self._fill_with(o, liquid)
        return None

    def _fill_with(self, o: dict[str, Any], liquid: str) -> None:
        o["isFilledWithLiquid"] = True
        o["fillLiquid"] = liquid
        if liquid == "coffee":  # §2.4 Fill.FillObject("coffee") also makes the object Hot
            o["temperature"] = "Hot"

    def _empty(self, a: dict[str, Any]) -> Any:
        o = self._target(a)
        if not o["canFillWithLiquid"]:
            raise self._fail(f"{o['name']} does not have CanBeFilled property!")
        if not o["isFilledWithLiquid"]:
            raise self._fail("object already empty")
        o["isFilledWithLiquid"] = False
        o["fillLiquid"] = None
        return None

    def _use_up(self, a: dict[str, Any]) -> Any:
        o = self._target(a)
        if not o["canBeUsedUp"]:
            raise self._fail(f"{o['name']} does not have CanBeUsedUp property!")
        if o["isUsedUp"]:
            raise self._fail("object already used up!")
        o["isUsedUp"] = True
        return None

    def _cook(self, a: dict[str, Any]) -> Any:
        o = self._target(a)
        if not o["cookable"]:
            raise self._fail("target object is not cookable")
        if o["isCooked"]:
            raise self._fail(f"{o['objectId']} is already Toasted!")
        o["isCooked"] = True
        return None

    def _land(self, oid: str) -> dict[str, float]:
        """Drop an object straight down onto the highest open support below it, else the Floor (§3.8)."""
        w = self._w()
        c = w.center(oid)
        bottom = w.bottom(oid)
        best, best_top = w.floor_id, w.floor_top
        skip = {oid, *w.descendants(oid)}
        for rid, r in w.objects.items():
            if not r["receptacle"] or rid in skip or r["objectType"] == "Floor":
                continue
            if r["openable"] and r["objectType"] in self.facts.must_be_open and not r["isOpen"]:
                continue
            rc, rs = r["axisAlignedBoundingBox"]["center"], r["axisAlignedBoundingBox"]["size"]
            if abs(c["x"] - rc["x"]) > rs["x"] / 2 or abs(c["z"] - rc["z"]) > rs["z"] / 2:
                continue
            top = rc["y"] + rs["y"] / 2
            if best_top < top <= bottom + 0.05:
                best, best_top = rid, top
        s = w.size(oid)
        w.move_object_to(oid, c["x"], best_top + s["y"] / 2, c["z"])
        w.set_parent(oid, best)
        return dict(w.objects[oid]["position"])

    def _drop(self, a: dict[str, Any]) -> Any:
        w = self._w()
        if w.held is None:
            raise self._fail("Nothing is in the agent's hand to drop!")
        oid = w.held
        w.held = None
        w.objects[oid]["isPickedUp"] = False
        return self._land(oid)  # §3.8 actionReturn = final position

    # ================================================================= agent actions
    def _crouch(self, a: dict[str, Any]) -> Any:
        w = self._w()
        if not w.standing:
            raise self._fail("Already crouching.")
        w.standing = False
        self._carry_held()
        return None

    def _stand(self, a: dict[str, Any]) -> Any:
        w = self._w()
        if w.standing:
            raise self._fail("Already standing.")
        w.standing = True
        self._carry_held()
        return None

    def _look(self, a: dict[str, Any], sign: int) -> Any:
        w = self._w()
        name = "LookDown" if sign > 0 else "LookUp"
        d = float(a.get("degrees") or 0.0) or 30.0  # §3.10 default 30 when 0
        if d < 0:
            raise self._fail(f"{name} action requires positive degree value. Invalid value used: {d:g}")
        if abs(d * 10 - round(d * 10)) > 1e-4:
            raise self._fail(f"{name} action requires degree value to be a multiple of 0.1f")
        new = round(w.horizon + sign * d, 4)
        if sign > 0 and new > MAX_DOWN + 1e-4:
            raise self._fail("can't look down beyond 60 degrees below the forward horizon")
        if sign < 0 and new < -MAX_UP - 1e-4:
            raise self._fail("can't look up beyond 30 degrees above the forward horizon")
        w.horizon = new + 0.0
        return None

    def _look_up(self, a: dict[str, Any]) -> Any:
        return self._look(a, -1)

    def _look_down(self, a: dict[str, Any]) -> Any:
        return self._look(a, +1)

    def _in_bounds(self, p: dict[str, float]) -> bool:
        x0, x1, _, _, z0, z1 = self._w().bounds
        return x0 <= p["x"] <= x1 and z0 <= p["z"] <= z1

    def _move(self, a: dict[str, Any]) -> Any:
        w = self._w()
        mag = a.get("moveMagnitude")
        mag = self.grid_size if mag is None else float(mag)
        if mag <= 0:
            raise self._fail("moveMagnitude must be > 0")
        rel = {"MoveAhead": 0.0, "MoveRight": 90.0, "MoveBack": 180.0, "MoveLeft": 270.0}[self._action]
        yaw = math.radians(w.agent_yaw + rel)
        p = w.agent_position
        target = vec(p["x"] + mag * math.sin(yaw), p["y"], p["z"] + mag * math.cos(yaw))
        if not self._in_bounds(target):  # §3.10 step 2; no collision model (coarse, README)
            raise self._fail("Scene bounds do not contain target position: " + _v3(target))
        w.agent_position = target
        self._carry_held()
        return None

    def _rotate(self, a: dict[str, Any]) -> Any:
        w = self._w()
        d = a.get("degrees")
        d = 90.0 if d is None else float(d)
        if d == 0:
            raise self._fail("Cannot rotate by 0 degrees as this previously defaulted to rotating by a diferent amount.")
        w.agent_yaw = (w.agent_yaw + (d if self._action == "RotateRight" else -d)) % 360.0
        self._carry_held()
        return None

    def _teleport(self, a: dict[str, Any]) -> Any:
        w = self._w()
        full = self._action == "TeleportFull"
        force = bool(a.get("forceAction", False))
        p = w.agent_position
        if "position" in a and a["position"] is not None:
            pos = dict(a["position"])
        elif any(k in a for k in ("x", "y", "z")):
            pos = vec(a.get("x", p["x"]), a.get("y", p["y"]), a.get("z", p["z"]))
        else:
            pos = dict(p)
        rot = a.get("rotation") or {"x": 0.0, "y": w.agent_yaw, "z": 0.0}
        horizon = float(a["horizon"]) if a.get("horizon") is not None else w.horizon
        standing = bool(a["standing"]) if a.get("standing") is not None else w.standing
        if full and a.get("standing") is None:  # §3.11: standing has no default in TeleportFull
            raise self._fail("action: TeleportFull is missing the following arguments: standing")
        if not force:  # §3.11 checks, all skipped with forceAction
            if abs(rot.get("x", 0.0)) > 1e-6 or abs(rot.get("z", 0.0)) > 1e-6:
                raise self._fail("No agents currently can change in pitch or roll. So, you must set rotation(x=0, "
                                 f"y=yaw, z=0). You gave {_v3(rot)}.")
            if not -MAX_UP <= horizon <= MAX_DOWN:
                raise self._fail(f"Each horizon must be in [-30:60]. You gave {horizon:g}.")
            if not self._in_bounds(pos):
                raise self._fail(f"Teleport position {_v3(pos)} out of scene bounds! Ignore this by setting "
                                 "forceAction=true.")
            settled = w.floor_top + AGENT_Y_DEFAULT
            if abs(pos["y"] - settled) > 0.05:
                raise self._fail("After teleporting and adjusting agent position to floor, there was too large a "
                                 f"change({abs(pos['y'] - settled):g} > 0.05) in the y component. Consider using "
                                 "`forceAction=true` if you'd like to teleport anyway.")
            pos["y"] = settled
        w.agent_position = vec(pos["x"], pos["y"], pos["z"])
        w.agent_yaw = float(rot.get("y", w.agent_yaw)) % 360.0
        w.horizon = horizon
        w.standing = standing
        self._carry_held()
        return None

    def _blocked_cells(self, step: float) -> set[tuple[int, int]]:
        """Grid cells covered by furniture standing on the floor (coarse navigation obstacles)."""
        w = self._w()
        out: set[tuple[int, int]] = set()
        for oid, o in w.objects.items():
            if o["pickupable"] or oid == w.floor_id or w.bottom(oid) - w.floor_top > 0.3 or w.size(oid)["y"] < 0.25:
                continue
            c, s = w.center(oid), w.size(oid)
            for i in range(math.floor((c["x"] - s["x"] / 2) / step), math.ceil((c["x"] + s["x"] / 2) / step) + 1):
                for k in range(math.floor((c["z"] - s["z"] / 2) / step), math.ceil((c["z"] + s["z"] / 2) / step) + 1):
                    if abs(i * step - c["x"]) < s["x"] / 2 + 0.1 and abs(k * step - c["z"]) < s["z"] / 2 + 0.1:
                        out.add((i, k))
        return out

    def _reachable_list(self, step: float, max_steps: int = 10000) -> list[dict[str, float]]:
        w = self._w()
        if w.floor_id is not None:
            fc, fs = w.center(w.floor_id), w.size(w.floor_id)
            x0, x1, z0, z1 = fc["x"] - fs["x"] / 2 + 0.2, fc["x"] + fs["x"] / 2 - 0.2, fc["z"] - fs["z"] / 2 + 0.2, fc["z"] + fs["z"] / 2 - 0.2
        else:
            x0, x1, _, _, z0, z1 = w.bounds
        blocked = self._blocked_cells(step)
        p = w.agent_position
        start = (round(p["x"] / step), round(p["z"] / step))
        seen, order, q = {start}, [start], deque([start])
        while q and len(order) < max_steps:
            i, k = q.popleft()
            for di, dk in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                n = (i + di, k + dk)
                if n in seen or n in blocked or not (x0 <= n[0] * step <= x1 and z0 <= n[1] * step <= z1):
                    continue
                seen.add(n)
                order.append(n)
                q.append(n)
        return [vec(i * step, p["y"], k * step) for i, k in order]

    def _reachable(self, a: dict[str, Any]) -> Any:
        step = float(a.get("gridSize") or self.grid_size)
        return self._reachable_list(step, int(a.get("maxStepCount") or 10000))

    def _interactable_poses(self, a: dict[str, Any]) -> Any:
        w = self._w()
        oid = a["objectId"]
        if oid not in w.objects:
            raise self._fail(f"objectId: {oid} is not the objectId on any object in the scene!", "ArgumentException")
        positions = a.get("positions") or self._reachable_list(self.grid_size)
        rotations = a.get("rotations") or [0.0, 90.0, 180.0, 270.0]
        horizons = a.get("horizons") or [-30.0, 0.0, 30.0, 60.0]
        standings = a.get("standings") if a.get("standings") is not None else [False, True]
        max_d = float(a.get("maxDistance") or self.visibility.visibility_distance)
        max_poses = a.get("maxPoses")
        c, s = w.center(oid), w.size(oid)
        saved = (dict(w.agent_position), w.agent_yaw, w.horizon, w.standing)
        out: list[dict[str, Any]] = []
        try:
            for p in positions:
                dx = max(abs(p["x"] - c["x"]) - s["x"] / 2, 0.0)
                dz = max(abs(p["z"] - c["z"]) - s["z"] / 2, 0.0)
                if math.hypot(dx, dz) > max_d:  # far cells cannot see it; skip the costly check
                    continue
                for st in standings:
                    for r in rotations:
                        for h in horizons:
                            w.agent_position = vec(p["x"], p.get("y", saved[0]["y"]), p["z"])
                            w.agent_yaw, w.horizon, w.standing = float(r) % 360.0, float(h), bool(st)
                            if self.visibility.compute(w)[0].get(oid):
                                out.append({"x": p["x"], "y": w.agent_position["y"], "z": p["z"],
                                            "rotation": float(r), "standing": bool(st), "horizon": float(h)})
                                if max_poses and len(out) >= int(max_poses):
                                    return out
        finally:
            w.agent_position, w.agent_yaw, w.horizon, w.standing = saved
        return out

    def goto_pose(self, obj_id: str) -> dict[str, Any]:
        """The deterministic interaction pose of GoToObject (README: 'GoToObject model').

        Candidate approach directions are tried in a fixed order, starting with the one
        from the object towards the room centre; the first pose from which the object
        (or, when it is shut inside something, that container) is visible wins.
        """
        w = self._w()
        c = w.center(obj_id)
        x0, x1, _, _, z0, z1 = w.bounds
        room = ((x0 + x1) / 2, (z0 + z1) / 2)
        if w.floor_id is not None:
            fc = w.center(w.floor_id)
            room = (fc["x"], fc["z"])
        dx, dz = room[0] - c["x"], room[1] - c["z"]
        if math.hypot(dx, dz) < 1e-3:  # object at the room centre: approach from the agent's side
            dx, dz = w.agent_position["x"] - c["x"], w.agent_position["z"] - c["z"]
        if math.hypot(dx, dz) < 1e-3:
            dx, dz = 0.0, -1.0
        base = math.atan2(dx, dz)
        seen_id = w.enclosing_closed(obj_id) or obj_id
        first: dict[str, Any] | None = None
        for k in (0, 1, -1, 2, -2, 3, -3, 4):
            ang = base + k * math.pi / 4
            for gap in (APPROACH_GAP, APPROACH_GAP + 0.35, APPROACH_GAP - 0.25):
                pose = self._pose_from(obj_id, math.sin(ang), math.cos(ang), gap)
                if not self._in_bounds(pose):
                    continue
                first = first or pose
                if self._sees(pose, seen_id):
                    return pose
        return first or self._pose_from(obj_id, math.sin(base), math.cos(base), APPROACH_GAP)

    def _pose_from(self, obj_id: str, dx: float, dz: float, gap: float) -> dict[str, Any]:
        w = self._w()
        c, s = w.center(obj_id), w.size(obj_id)
        t_edge = min((s["x"] / 2) / abs(dx) if abs(dx) > 1e-6 else math.inf,
                     (s["z"] / 2) / abs(dz) if abs(dz) > 1e-6 else math.inf, 2.0)
        px, pz = c["x"] + dx * (t_edge + gap), c["z"] + dz * (t_edge + gap)
        yaw = math.degrees(math.atan2(c["x"] - px, c["z"] - pz)) % 360.0
        y = w.floor_top + AGENT_Y_DEFAULT
        cam_y = y + CAMERA_STANDING_OFFSET
        horizon = math.degrees(math.atan2(cam_y - c["y"], max(math.hypot(c["x"] - px, c["z"] - pz), 1e-3)))
        horizon = max(-MAX_UP, min(MAX_DOWN, horizon))
        return {"x": px, "y": y, "z": pz, "rotation": yaw, "horizon": horizon, "standing": True}

    def _sees(self, pose: dict[str, Any], oid: str) -> bool:
        """Would ``oid`` be visible from ``pose``? (agent state restored afterwards)"""
        w = self._w()
        saved = (w.agent_position, w.agent_yaw, w.horizon, w.standing)
        try:
            w.agent_position = vec(pose["x"], pose["y"], pose["z"])
            w.agent_yaw, w.horizon, w.standing = pose["rotation"], pose["horizon"], pose["standing"]
            held_saved = w.held
            vis = self.visibility.sees(w, oid) if oid in w.objects else False
            w.held = held_saved
            return bool(vis) or (w.is_occluded_when_standing(oid) and w.enclosing_closed(oid) is None)
        finally:
            w.agent_position, w.agent_yaw, w.horizon, w.standing = saved

    def _goto(self, a: dict[str, Any]) -> Any:
        w = self._w()
        oid = a["objectId"]
        if oid not in w.objects:
            raise self._fail(f"objectId: {oid} is not the objectId on any object in the scene!", "ArgumentException")
        pose = self.goto_pose(w.held if oid == w.held else oid)
        if oid == w.held:  # already in hand: stay put
            return {"x": w.agent_position["x"], "y": w.agent_position["y"], "z": w.agent_position["z"],
                    "rotation": w.agent_yaw, "horizon": w.horizon, "standing": w.standing}
        w.agent_position = vec(pose["x"], pose["y"], pose["z"])
        w.agent_yaw, w.horizon, w.standing = pose["rotation"], pose["horizon"], True
        self._carry_held()
        return pose

    def _noop(self, a: dict[str, Any]) -> Any:
        return None

    def _initialize(self, a: dict[str, Any]) -> Any:
        g = a.get("gridSize", self.grid_size)
        g = 0.25 if not g else float(g)
        if not 0 < g <= 5:  # §3.13
            raise self._fail("grid size must be in the range (0,5]")
        fov = a.get("fieldOfView")
        if fov is not None and not 0 < float(fov) < 180:
            raise self._fail("fov must be set to (0, 180) noninclusive.")
        self.grid_size = g
        vd = a.get("visibilityDistance")
        if vd and float(vd) > 0:
            self.visibility.visibility_distance = float(vd)
            self._vis_key = None
        return {"cameraNearPlane": 0.01, "cameraFarPlane": 20.0}

    def _scenes_in_build(self, a: dict[str, Any]) -> Any:
        return [f"{s}_physics" for s in list_scenes()]

    # ================================================================= contextual interactions (§2)
    def _index_water(self) -> None:
        """Map each water source to the basin its stream falls into: the nearest basin within 1 m in x/z."""
        w = self._w()
        basins = [oid for oid, o in w.objects.items() if o["objectType"] in self.facts.basin_types]
        self._basin_of = {}
        for oid, o in w.objects.items():
            if o["objectType"] not in self.facts.water_sources or not basins:
                continue
            c = w.center(oid)
            best = min(basins, key=lambda b: math.hypot(w.center(b)["x"] - c["x"], w.center(b)["z"] - c["z"]))
            bc = w.center(best)
            if math.hypot(bc["x"] - c["x"], bc["z"] - c["z"]) <= 1.0:
                self._basin_of[oid] = best

    def _apply_context(self) -> None:
        """Apply zone effects to everything resting (directly or nested) in an active zone."""
        w = self._w()
        objs = w.objects
        for o in objs.values():  # §2.8 controlled objects follow their controller
            if o["controlledObjects"] and o["toggleable"]:
                for b in o["controlledObjects"]:
                    if b in objs:
                        objs[b]["isToggled"] = o["isToggled"]
        wet = {b for f, b in self._basin_of.items() if f in objs and b in objs and objs[f]["isToggled"]}
        for oid, o in objs.items():
            p = w.parent.get(oid)
            depth = 0
            while p is not None and depth < 8:
                po = objs[p]
                pt = po["objectType"]
                if po["isColdSource"]:  # §2.1 ColdZone: contact cools, door state irrelevant (obs)
                    if o["temperature"] != "Cold":
                        o["temperature"] = "Cold"
                    break
                zone = self.facts.heat_zones.get(pt)
                if zone is not None and po["isToggled"]:  # §2.1 HeatZone of an active heat source
                    o["temperature"] = "Hot"
                    if o["cookable"] and not o["isCooked"] and (
                            o["objectType"] not in self.facts.toast_only or zone.get("toasts_bread")):
                        o["isCooked"] = True  # §2.2 one-way
                    break
                liquid = self.facts.liquid_dispensers.get(pt)
                if liquid is not None and po["isToggled"] and depth == 0:  # §2.1 coffee machine fills a mug
                    if o["canFillWithLiquid"] and not o["isFilledWithLiquid"]:
                        self._fill_with(o, liquid)
                    o["temperature"] = "Hot"
                    break
                if p in wet:  # §2.3/2.4 running water reaches what lies in the basin under the stream
                    if o["dirtyable"] and o["isDirty"]:
                        o["isDirty"] = False
                    if o["canFillWithLiquid"] and not o["isFilledWithLiquid"] and depth == 0:
                        self._fill_with(o, "water")
                    break
                p = w.parent.get(p)
                depth += 1

