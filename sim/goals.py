"""Goal checks for ALFRED tasks: ALFRED's own (``env/tasks.py`` + ThorEnv bookkeeping) and a
state-based one. Both work on plain ai2thor 5.0.0 metadata dicts and any :class:`SimBackend`.

**ALFRED's check** (§5.4) is reproduced exactly, quirks included:

* targets match by *substring of objectId* (``get_objects_with_name_and_prop``), so ``"Knife"``
  also matches ``ButterKnife|…``, ``"Pot"`` matches ``Potato|…``, ``"Apple"`` matches its slices;
* a ``Sliced`` target adds a condition (two for pick_two);
* clean/heat/cool are never read from object state but from ThorEnv's ``cleaned_objects`` /
  ``heated_objects`` / ``cooled_objects`` sets, kept by :class:`AlfredTracker`.

:class:`AlfredTracker` mirrors ``ThorEnv.update_states`` / ``check_post_conditions`` (§5.1): after
a successful ``ToggleObjectOn`` of a ``Faucet`` it adds the closest *visible* SinkBasin's contents
to ``cleaned_objects`` and then runs ALFRED's ``check_clean`` (``Pass``, then ``CleanObject`` on
every dirty dirtyable in that basin); ``ToggleObjectOn`` of a ``Microwave`` adds the first
Microwave's contents to ``heated_objects``; ``CloseObject`` of a ``Fridge`` adds the first Fridge's
contents to ``cooled_objects``. ALFRED's precedence quirk is kept: ``S | set(ids) if ids is not
None else set()`` *empties* the set when the receptacle's ``receptacleObjectIds`` is None.
:class:`ThorEnvLike` wraps a backend with a tracker and ALFRED's model→THOR conversions.

**The state-based check** asks what the world says: the target really is ``Cold`` / ``Hot`` /
not ``isDirty`` / a slice (exact ``objectType``), and is in the receptacle.

>>> md = {"objects": [
...     {"objectId": "ButterKnife|1|1|1", "objectType": "ButterKnife", "pickupable": True, "receptacle": False,
...      "receptacleObjectIds": None, "parentReceptacles": ["Drawer|2|2|2"], "isDirty": False},
...     {"objectId": "Drawer|2|2|2", "objectType": "Drawer", "pickupable": False, "receptacle": True,
...      "receptacleObjectIds": ["ButterKnife|1|1|1"], "parentReceptacles": None}], "inventoryObjects": []}
>>> params = {"object_target": "Knife", "parent_target": "Drawer", "object_sliced": False}
>>> alfred_goal_conditions("pick_and_place_simple", params, md)  # "Knife" matches ButterKnife
(1, 1)
>>> state_goal_check("pick_and_place_simple", params, md).satisfied  # ...the state check does not
False
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Protocol

from sim.alfred.ids import thor_type
from sim.alfred.tasks import AlfredTask

Metadata = Mapping[str, Any]


class _Backend(Protocol):  # the parts of sim.protocol.SimBackend used here
    def step(self, action: str | dict, **kwargs: Any) -> Any: ...

    @property
    def last_event(self) -> Any: ...


# ---------------------------------------------------------------------------- ALFRED helpers (gen/utils/game_util.py)


def get_objects_with_name_and_prop(name: str, prop: str, metadata: Metadata) -> list[Mapping[str, Any]]:
    """ALFRED's helper: substring match on objectId, property truthy."""
    return [o for o in metadata["objects"] if name in o["objectId"] and o.get(prop)]


def get_objects_of_type(object_type: str, metadata: Metadata) -> list[Mapping[str, Any]]:
    """ALFRED's helper: exact objectType."""
    return [o for o in metadata["objects"] if o["objectType"] == object_type]


def get_object(object_id: str, metadata: Metadata) -> Mapping[str, Any] | None:
    return next((o for o in metadata["objects"] if o["objectId"] == object_id), None)


def get_obj_of_type_closest_to_obj(object_type: str, ref_object_id: str, metadata: Metadata) -> Mapping[str, Any]:
    """ALFRED's helper: the closest *visible* object of a type (3-D); raises like ALFRED when none."""
    ref = get_object(ref_object_id, metadata)
    objs = [o for o in metadata["objects"] if o["objectType"] == object_type and o.get("visible")]
    if not objs or ref is None:
        raise RuntimeError(f"No closest {ref} found!")
    rp = ref["position"]
    return min(objs, key=lambda o: math.dist((o["position"]["x"], o["position"]["y"], o["position"]["z"]), (rp["x"], rp["y"], rp["z"])))


def alfred_targets(pddl_params: Mapping[str, Any]) -> dict[str, str]:
    """``BaseTask.get_targets``: object (+``Sliced``), parent, toggle, mrecep.

    The one deviation from ALFRED: its 2.1.0 type names that 5.0.0 renamed (``Glassbottle`` →
    ``Bottle``) are translated, since 5.0.0 objectIds carry the new name.
    """
    t = {
        "object": thor_type(pddl_params.get("object_target") or ""),
        "parent": thor_type(pddl_params.get("parent_target") or ""),
        "toggle": thor_type(pddl_params.get("toggle_target") or ""),
        "mrecep": thor_type(pddl_params.get("mrecep_target") or ""),
    }
    if pddl_params.get("object_sliced"):
        t["object"] += "Sliced"
    return t


# ---------------------------------------------------------------------------- ThorEnv bookkeeping


@dataclass
class AlfredTracker:
    """ThorEnv's cleaned/heated/cooled sets, updated from (action, kwargs, event) triples.

    Use :meth:`observe` after every step of any backend, or wrap the backend in :class:`ThorEnvLike`.
    """

    cleaned_objects: set[str] = field(default_factory=set)
    heated_objects: set[str] = field(default_factory=set)
    cooled_objects: set[str] = field(default_factory=set)
    errors: list[str] = field(default_factory=list)  # exceptions ALFRED's update_states would raise

    def reset(self) -> None:
        self.cleaned_objects, self.heated_objects, self.cooled_objects = set(), set(), set()
        self.errors = []

    @staticmethod
    def _union(current: set[str], ids: Iterable[str] | None) -> set[str]:
        # ALFRED: `S = S | set(ids) if ids is not None else set()` — None *resets* the set
        return current | set(ids) if ids is not None else set()

    def update_states(self, action: str, object_id: str | None, metadata: Metadata) -> None:
        """``ThorEnv.update_states``; raises RuntimeError where ALFRED would (no visible SinkBasin)."""
        if not metadata.get("lastActionSuccess"):
            return
        oid = object_id or ""
        if action == "ToggleObjectOn" and "Faucet" in oid:
            basin = get_obj_of_type_closest_to_obj("SinkBasin", oid, metadata)
            self.cleaned_objects = self._union(self.cleaned_objects, basin.get("receptacleObjectIds"))
        if action == "ToggleObjectOn" and "Microwave" in oid:
            mws = get_objects_of_type("Microwave", metadata)
            self.heated_objects = self._union(self.heated_objects, mws[0].get("receptacleObjectIds") if mws else None)
        if action == "CloseObject" and "Fridge" in oid:
            frs = get_objects_of_type("Fridge", metadata)
            self.cooled_objects = self._union(self.cooled_objects, frs[0].get("receptacleObjectIds") if frs else None)

    def check_clean(self, backend: _Backend, object_id: str) -> Any:
        """``ThorEnv.check_clean``: after a Faucet turns on, Pass and CleanObject every dirty item in the basin."""
        event = backend.last_event
        if event.metadata.get("lastActionSuccess") and "Faucet" in object_id:
            event = backend.step("Pass")  # ALFRED: "delay one frame to let isDirty update"
            basin = get_obj_of_type_closest_to_obj("SinkBasin", object_id, event.metadata)
            for in_sink in list(basin.get("receptacleObjectIds") or []):
                o = get_object(in_sink, event.metadata)
                if o is not None and o.get("dirtyable") and o.get("isDirty"):
                    event = backend.step("CleanObject", objectId=in_sink, forceAction=True)
        return event

    def observe(self, backend: _Backend, action: str, kwargs: Mapping[str, Any], event: Any) -> Any:
        """Apply ThorEnv's post-step logic for one step already taken on ``backend``; returns the
        last event. ALFRED's exceptions are recorded in :attr:`errors` and re-raised."""
        oid = kwargs.get("objectId")
        try:
            self.update_states(action, oid, event.metadata)
            if action == "ToggleObjectOn" and oid:
                event = self.check_clean(backend, oid)
        except RuntimeError as exc:
            self.errors.append(str(exc))
            raise
        return event

    def to_dict(self) -> dict[str, list[str]]:
        return {
            "cleaned_objects": sorted(self.cleaned_objects),
            "heated_objects": sorted(self.heated_objects),
            "cooled_objects": sorted(self.cooled_objects),
        }


class AlfredActionError(RuntimeError):
    """An action ALFRED's wrapper refuses before it reaches the simulator (``to_thor_api_exec``)."""


class ThorEnvLike:
    """A :class:`SimBackend` wrapper with ALFRED ThorEnv semantics on top of any backend.

    ``step`` forwards to the backend and then runs :class:`AlfredTracker`. ``interact`` takes
    ALFRED's model-level actions and applies ``to_thor_api_exec``'s 5.x conversions (PutObject with
    ``forceAction``/``placeStationary``, CloseObject with ``forceAction``, the knife check before
    SliceObject).
    """

    def __init__(self, backend: Any, tracker: AlfredTracker | None = None) -> None:
        self.backend = backend
        self.tracker = tracker or AlfredTracker()

    def reset(self, scene: str | dict) -> Any:
        self.tracker.reset()
        return self.backend.reset(scene)

    @property
    def last_event(self) -> Any:
        return self.backend.last_event

    def stop(self) -> None:
        self.backend.stop()

    def step(self, action: str | dict, **kwargs: Any) -> Any:
        if isinstance(action, dict):
            kwargs = {**{k: v for k, v in action.items() if k != "action"}, **kwargs}
            action = action["action"]
        event = self.backend.step(action, **kwargs)
        return self.tracker.observe(self.backend, action, kwargs, event)

    def interact(self, action: str, object_id: str = "") -> Any:
        """ALFRED's ``to_thor_api_exec`` for interaction actions, in their 5.x form."""
        if action == "OpenObject":
            return self.step("OpenObject", objectId=object_id)  # ALFRED's moveMagnitude=1.0 = full openness
        if action == "CloseObject":
            return self.step("CloseObject", objectId=object_id, forceAction=True)
        if action == "PickupObject":
            return self.step("PickupObject", objectId=object_id)
        if action == "PutObject":  # 5.x: objectId is the receptacle, the held object is implicit (§3.3)
            return self.step("PutObject", objectId=object_id, forceAction=True, placeStationary=True)
        if action in ("ToggleObjectOn", "ToggleObjectOff"):
            return self.step(action, objectId=object_id)
        if action == "SliceObject":
            inv = self.last_event.metadata.get("inventoryObjects") or []
            if not inv or "Knife" not in inv[0]["objectType"]:
                raise AlfredActionError("Agent should be holding a knife before slicing.")
            return self.step("SliceObject", objectId=object_id)
        raise AlfredActionError(f"Invalid action. Conversion to THOR API failed! (action='{action}')")


# ---------------------------------------------------------------------------- ALFRED's goal conditions


def alfred_goal_conditions(
    task_type: str,
    pddl_params: Mapping[str, Any],
    metadata: Metadata,
    tracker: AlfredTracker | None = None,
) -> tuple[int, int]:
    """``goal_conditions_met`` of ALFRED's ``env/tasks.py`` for one task type → ``(s, ts)``."""
    tr = tracker or AlfredTracker()
    t = alfred_targets(pddl_params)
    md = metadata
    pickupables = get_objects_with_name_and_prop(t["object"], "pickupable", md)
    s, ts = 0, 0
    sliced = "Sliced" in t["object"]

    def in_recep(p: Mapping[str, Any], r: Mapping[str, Any]) -> bool:
        return r.get("receptacleObjectIds") is not None and p["objectId"] in r["receptacleObjectIds"]

    if task_type == "pick_and_place_simple":
        ts = 1
        receptacles = get_objects_with_name_and_prop(t["parent"], "receptacle", md)
        if sliced:
            ts += 1
            s += int(any("Sliced" in p["objectId"] for p in pickupables))
        s += int(any(in_recep(p, r) for p in pickupables for r in receptacles))
    elif task_type == "pick_two_obj_and_place":
        ts = 2
        receptacles = get_objects_with_name_and_prop(t["parent"], "receptacle", md)
        if sliced:
            ts += 2
            s += min(len([p for p in pickupables if "Sliced" in p["objectId"]]), 2)
        counts = [sum(1 for p in pickupables if in_recep(p, r)) for r in receptacles]
        s += min(max(counts), 2) if counts else 0  # ALFRED's np.max raises on no receptacle; count 0
    elif task_type == "look_at_obj_in_light":
        ts = 2
        toggleables = get_objects_with_name_and_prop(t["toggle"], "toggleable", md)
        inv = md.get("inventoryObjects") or []
        if sliced:
            ts += 1
            s += int(any("Sliced" in p["objectId"] for p in pickupables))
        s += int(bool(inv) and inv[0]["objectId"] in {p["objectId"] for p in pickupables})
        s += int(any(o.get("isToggled") and o.get("visible") for o in toggleables))
    elif task_type in ("pick_heat_then_place_in_recep", "pick_cool_then_place_in_recep", "pick_clean_then_place_in_recep"):
        ts = 3
        done = {
            "pick_heat_then_place_in_recep": tr.heated_objects,
            "pick_cool_then_place_in_recep": tr.cooled_objects,
            "pick_clean_then_place_in_recep": tr.cleaned_objects,
        }[task_type]
        receptacles = get_objects_with_name_and_prop(t["parent"], "receptacle", md)
        if sliced:
            ts += 1
            s += int(any("Sliced" in p["objectId"] for p in pickupables))
        in_place = [p["objectId"] for p in pickupables for r in receptacles if in_recep(p, r)]
        changed = [p["objectId"] for p in pickupables if p["objectId"] in done]
        s += int(bool(in_place)) + int(bool(changed)) + int(any(i in changed for i in in_place))
    elif task_type == "pick_and_place_with_movable_recep":
        ts = 3
        receptacles = get_objects_with_name_and_prop(t["parent"], "receptacle", md)
        movables = get_objects_with_name_and_prop(t["mrecep"], "pickupable", md)
        if sliced:
            ts += 1
            s += int(any("Sliced" in p["objectId"] for p in pickupables))
        s += int(any(in_recep(p, m) for p in pickupables for m in movables))
        s += int(any(in_recep(m, r) for m in movables for r in receptacles))
        s += int(
            any(
                any(p["objectId"] in m["receptacleObjectIds"] for p in pickupables)
                and any(r["objectId"] in m["parentReceptacles"] for r in receptacles)
                for m in movables
                if m.get("parentReceptacles") is not None and m.get("receptacleObjectIds") is not None
            )
        )
    else:
        raise ValueError(f"unknown ALFRED task type {task_type!r}")
    return s, ts


def alfred_goal_satisfied(task_type: str, pddl_params: Mapping[str, Any], metadata: Metadata, tracker: AlfredTracker | None = None) -> bool:
    s, ts = alfred_goal_conditions(task_type, pddl_params, metadata, tracker)
    return s == ts


# ---------------------------------------------------------------------------- state-based check


@dataclass(frozen=True)
class GoalCheck:
    """One goal check's verdict: satisfied, (s, ts), and a line per condition."""

    name: str
    satisfied: bool
    conditions_met: int
    conditions_total: int
    details: tuple[str, ...] = ()

    @property
    def fraction(self) -> float:
        return self.conditions_met / self.conditions_total if self.conditions_total else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "check": self.name,
            "satisfied": self.satisfied,
            "conditions_met": self.conditions_met,
            "conditions_total": self.conditions_total,
            "details": list(self.details),
        }


# Which state each task type requires, as (field, value) on the 5.0.0 object entry.
_STATE_REQUIREMENT: dict[str, tuple[str, Callable[[Mapping[str, Any]], bool]]] = {
    "pick_heat_then_place_in_recep": ("Hot", lambda o: o.get("temperature") == "Hot"),
    "pick_cool_then_place_in_recep": ("Cold", lambda o: o.get("temperature") == "Cold"),
    "pick_clean_then_place_in_recep": ("clean", lambda o: not o.get("isDirty")),
}


def _of_type(metadata: Metadata, object_type: str) -> list[Mapping[str, Any]]:
    return [o for o in metadata["objects"] if o["objectType"] == object_type]


def _inside(obj: Mapping[str, Any], recep: Mapping[str, Any]) -> bool:
    """Containment read from either side of the bookkeeping."""
    return obj["objectId"] in (recep.get("receptacleObjectIds") or []) or recep["objectId"] in (obj.get("parentReceptacles") or [])


def state_goal_check(task_type: str, pddl_params: Mapping[str, Any], metadata: Metadata) -> GoalCheck:
    """The world's verdict: exact types, real object states, real containment."""
    t = alfred_targets(pddl_params)
    objs = _of_type(metadata, t["object"])
    recs = _of_type(metadata, t["parent"]) if t["parent"] else []
    details: list[str] = []
    met = total = 0

    def cond(ok: bool, text: str) -> None:
        nonlocal met, total
        total += 1
        met += int(ok)
        details.append(("✓ " if ok else "✗ ") + text)

    if task_type == "look_at_obj_in_light":
        inv = {i["objectId"] for i in metadata.get("inventoryObjects") or []}
        cond(any(o["objectId"] in inv for o in objs), f"holding a {t['object']}")
        lamps = _of_type(metadata, t["toggle"])
        cond(any(o.get("isToggled") for o in lamps), f"a {t['toggle']} is on")
    elif task_type == "pick_two_obj_and_place":
        best = max((sum(_inside(o, r) for o in objs) for r in recs), default=0)
        cond(best >= 1, f"a {t['object']} in a {t['parent']}")
        cond(best >= 2, f"two {t['object']} in the same {t['parent']}")
    elif task_type == "pick_and_place_with_movable_recep":
        movs = _of_type(metadata, t["mrecep"])
        cond(any(_inside(o, m) for o in objs for m in movs), f"a {t['object']} in a {t['mrecep']}")
        cond(any(_inside(m, r) for m in movs for r in recs), f"a {t['mrecep']} in a {t['parent']}")
        cond(
            any(_inside(o, m) and _inside(m, r) for o in objs for m in movs for r in recs),
            f"a {t['object']} in a {t['mrecep']} in a {t['parent']}",
        )
    elif task_type in _STATE_REQUIREMENT or task_type == "pick_and_place_simple":
        placed = [o for o in objs if any(_inside(o, r) for r in recs)]
        cond(bool(placed), f"a {t['object']} in a {t['parent']}")
        if task_type in _STATE_REQUIREMENT:
            word, test = _STATE_REQUIREMENT[task_type]
            cond(any(test(o) for o in objs), f"a {t['object']} is {word}")
            cond(any(test(o) for o in placed), f"a {word} {t['object']} in a {t['parent']}")
    else:
        raise ValueError(f"unknown ALFRED task type {task_type!r}")
    return GoalCheck("state", met == total, met, total, tuple(details))


def alfred_goal_check(task_type: str, pddl_params: Mapping[str, Any], metadata: Metadata, tracker: AlfredTracker | None = None) -> GoalCheck:
    s, ts = alfred_goal_conditions(task_type, pddl_params, metadata, tracker)
    return GoalCheck("alfred", s == ts, s, ts)


def check_goals(task: AlfredTask | tuple[str, Mapping[str, Any]], metadata: Metadata, tracker: AlfredTracker | None = None) -> dict[str, GoalCheck]:
    """Both checks for a task: ``{"alfred": ..., "state": ...}``."""
    task_type, params = (task.task_type, task.pddl_params) if isinstance(task, AlfredTask) else task
    return {
        "alfred": alfred_goal_check(task_type, params, metadata, tracker),
        "state": state_goal_check(task_type, params, metadata),
    }
