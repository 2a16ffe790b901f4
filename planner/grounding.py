"""The Action Interpretation Engine: a triplet slot → a concrete objectId of the current scene.

A slot is a type name (``"Fridge"``), an objectId (``"Fridge|-01.30|+00.01|+00.99"``, which
may come from another ai2thor version and then maps to the nearest instance of its type),
or the paper's slice form ``Apple+01.38|+01.04|+03.33|AppleSliced-0``. The choice among
instances uses the SDT state, the task and the history:

* instances already used keep being used (a type bound once stays bound, so the bottle put
  into the fridge is the bottle taken out again);
* a piece of a sliced object is taken from the source that was sliced;
* the held object is the object of a PutObject; it is never the object of a pickup;
* a receptacle that is full is avoided; a closed container's contents come after free ones;
* then visible before invisible, then the nearest (to the agent, or to the receptacle the
  plan used last when the instance is related to it, e.g. the faucet over that basin).

>>> parse_slot("Apple+01.38|+01.04|+03.33|AppleSliced-0")
'Apple|+01.38|+01.04|+03.33|AppleSliced_0'
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Collection

from planner.knowledge import Knowledge, ObjState, SceneState, innermost_parent
from planner.types import ActionPair, Triplet

_SLICE_FORM = re.compile(r"^(?P<type>[A-Za-z]+)(?P<x>[+-]?\d+\.\d+)\|(?P<y>[+-]?\d+\.\d+)\|(?P<z>[+-]?\d+\.\d+)\|(?P<piece>[A-Za-z]+)[-_](?P<n>\d+)$")
_ID = re.compile(r"^(?P<type>[A-Za-z]+)\|(?P<x>[+-]?\d+\.\d+)\|(?P<y>[+-]?\d+\.\d+)\|(?P<z>[+-]?\d+\.\d+)(?:\|(?P<rest>.+))?$")
_PIECE_SUFFIX = re.compile(r"^(?P<piece>[A-Za-z]+)_(?P<n>\d+)$")


class GroundingError(ValueError):
    """A slot names nothing in the scene; lists close matches."""

    def __init__(self, slot: str, message: str, close: list[str] | None = None) -> None:
        self.slot = slot
        self.close_matches = close or []
        hint = f" Did you mean: {', '.join(self.close_matches)}?" if self.close_matches else ""
        super().__init__(f"cannot ground {slot!r}: {message}.{hint}")


def parse_slot(slot: str) -> str:
    """Normalize the paper's slice form to an ai2thor piece id; other slots are returned stripped."""
    s = slot.strip()
    m = _SLICE_FORM.match(s)
    if m:
        return f"{m['type']}|{m['x']}|{m['y']}|{m['z']}|{m['piece']}_{m['n']}"
    return s


def _id_pos(object_id: str) -> tuple[float, float, float] | None:
    m = _ID.match(object_id)
    return (float(m["x"]), float(m["y"]), float(m["z"])) if m else None


@dataclass
class Grounder:
    """Grounds triplets against a SceneState, remembering which instance each type was bound to."""

    knowledge: Knowledge
    bindings: dict[str, str] = field(default_factory=dict)  # type → objectId used for it
    anchor: str | None = None  # the receptacle the plan used last
    history: list[ActionPair] = field(default_factory=list)
    # the objectIds the planner's model reasons about now: of equally usable instances (the pieces of one
    # slicing), the one the model tracks is taken, so that what the world does to it is what the model predicted
    tracked: Callable[[], Collection[str]] | None = None

    def ground(self, triplet: Triplet, scene: SceneState) -> ActionPair:
        """Return the concrete (action, objectId, targetId); raise GroundingError naming close matches."""
        held = scene.agent.holds
        obj_id = tgt_id = None
        if triplet.object is not None:
            if _releases(self.knowledge, triplet.action) and held and self._matches(held, triplet.object, scene):
                obj_id = held  # a placement's object is the held one
            else:
                obj_id = self.resolve(triplet.object, triplet.action, "object", scene)
        if triplet.target is not None:
            tgt_id = self.resolve(triplet.target, triplet.action, "target", scene, moving=obj_id)
        return ActionPair(triplet.action, obj_id, tgt_id)

    def commit(self, pair: ActionPair, scene: SceneState) -> None:
        """Record an executed pair: bind its instances to their types and move the anchor."""
        self.history.append(pair)
        for oid in (pair.object_id, pair.target_id):
            if oid and oid in scene.objects:
                self.bindings[scene.objects[oid].object_type] = oid
        if pair.target_id:
            self.anchor = pair.target_id
        elif _sets(self.knowledge, pair.action, "isOpen") and pair.object_id:
            self.anchor = pair.object_id

    def rebind(self, object_id: str, scene: SceneState) -> None:
        """Use ``object_id`` from now on for its type (after the resolver switched instances)."""
        o = scene.objects.get(object_id)
        if o is not None:
            self.bindings[o.object_type] = object_id

    # -- slots ---------------------------------------------------------------------------
    def _matches(self, object_id: str, slot: str, scene: SceneState) -> bool:
        o = scene.objects.get(object_id)
        s = parse_slot(slot)
        return object_id == s or (o is not None and (o.object_type == s or o.object_type.lower() == s.lower()
                                                     or o.object_type == s.split("|", 1)[0]))

    def resolve(self, slot: str, action: str, role: str, scene: SceneState, moving: str | None = None) -> str:
        s = parse_slot(slot)
        if s in scene.objects:
            return s
        m = _ID.match(s)
        if m:  # an id from elsewhere (ALFRED's 2.1.0 poses): nearest instance of its type
            return self._nearest_id(s, m["type"], m["rest"], scene)
        cls = self._class_name(s, scene)
        return self._choose(cls, action, role, scene, moving)

    def _class_name(self, s: str, scene: SceneState) -> str:
        types = scene.types() | set(self.knowledge.classes())
        if s in types:
            return s
        low = {t.lower(): t for t in types}
        if s.lower() in low:
            return low[s.lower()]
        compact = s.replace(" ", "").lower()
        if compact in low:
            return low[compact]
        # a generic name for a present compound type ("Knife" → "ButterKnife")
        heads = sorted(t for t in scene.types() if t.lower().endswith(compact) and t.lower() != compact)
        if heads:
            return heads[0]
        raise GroundingError(s, "no object type or objectId of that name in the scene",
                             difflib.get_close_matches(s, sorted(scene.types()), n=5, cutoff=0.5))

    def _nearest_id(self, s: str, cls: str, rest: str | None, scene: SceneState) -> str:
        pos = _id_pos(s)
        srcs = scene.of_type(cls)
        if not srcs:
            raise GroundingError(s, f"no {cls} in the scene",
                                 difflib.get_close_matches(cls, sorted(scene.types()), n=5, cutoff=0.5))
        src = min(srcs, key=lambda o: math.dist(o.pos, pos) if (o.pos and pos) else math.inf)
        if rest:
            pm = _PIECE_SUFFIX.match(rest)
            pieces = scene.pieces_of(src.object_id)
            if pm and pieces:
                want = f"{src.object_id}|{pm['piece']}_{pm['n']}"
                return want if want in scene.objects else pieces[0].object_id
            raise GroundingError(s, f"{src.object_id} has no piece {rest!r} (it is not sliced)")
        return src.object_id

    def _candidates(self, cls: str, scene: SceneState) -> list[ObjState]:
        cands = scene.of_type(cls)
        src_cls = self.knowledge.piece_source(cls)
        if src_cls and src_cls in self.bindings:  # a piece of the source that was sliced
            mine = [p for p in scene.pieces_of(self.bindings[src_cls]) if p.object_type == cls]
            if mine:
                return mine
        return cands

    def _choose(self, cls: str, action: str, role: str, scene: SceneState, moving: str | None) -> str:
        cands = self._candidates(cls, scene)
        if not cands:
            raise GroundingError(cls, f"the scene has no {cls}" + (" (nothing has been sliced yet)" if self.knowledge.piece_source(cls) else ""),
                                 difflib.get_close_matches(cls, sorted(scene.types()), n=5, cutoff=0.5))
        held = scene.agent.holds
        bound = self.bindings.get(cls)
        takes = _takes(self.knowledge, action)
        if bound and any(c.object_id == bound for c in cands) and not (takes and bound == held):
            return bound
        anchor = scene.objects.get(self.anchor) if self.anchor else None
        moving_type = scene.objects[moving].object_type if moving and moving in scene.objects else None

        switches = _sets(self.knowledge, action, "isToggled")  # a switch is chosen near what it switches
        known = self.tracked() if self.tracked is not None else ()
        tracking = bool(known) and any(c.object_id in known for c in cands)

        def key(o: ObjState) -> tuple:
            unusable = 0
            if takes and (o.object_id == held or o.get("isSliced") is True):
                unusable = 2  # a held or already-sliced source cannot be picked up
            if role == "target" and o.object_id == moving:
                unusable = 2
            full = 0
            if role == "target" and self.knowledge.is_a(o.object_type, "ObjectSpecificReceptacle") and [c for c in o.contains if c != moving]:
                full = 1
            wrong = 1 if role == "target" and moving_type and not self.knowledge.accepts(o.object_type, moving_type) else 0
            inner = innermost_parent(scene, o.object_id, self.knowledge) if role == "object" else None
            enclosed = 1 if inner and scene.objects[inner].get("isOpen") is False else 0
            related = 0
            if anchor is not None:
                related = 0 if (anchor.object_id in o.controls or o.object_id in anchor.parents or anchor.object_id in o.parents
                                or any(c in anchor.parents for c in o.controls)) else 1  # e.g. the knob of the pot's burner
            d_anchor = scene.distance_between(o.object_id, anchor.object_id) if anchor is not None and role == "object" and switches else 0.0
            untracked = 1 if tracking and o.object_id not in known else 0
            return (unusable, full, wrong, enclosed, untracked, related if switches else 0, d_anchor,
                    0 if o.visible else 1, o.distance, o.object_id)

        return min(cands, key=key).object_id


def _effects(knowledge: Any, action: str) -> frozenset:
    read = getattr(knowledge, "action_effects", None)
    return read(action) if callable(read) else frozenset()


def _sets(knowledge: Any, action: str, prop: str) -> bool:
    """Does the action's effect template set ``prop`` of its object (``sdt:effectTemplate``)?"""
    return any(on == "object" and p == prop for on, p, _ in _effects(knowledge, action))


def _takes(knowledge: Any, action: str) -> bool:
    """The action puts its object in the agent's hand (its effect sets isPickedUp true)."""
    return ("object", "isPickedUp", True) in _effects(knowledge, action)


def _releases(knowledge: Any, action: str) -> bool:
    """The action lets go of its object (its effect sets isPickedUp false): the object is the held one."""
    return ("object", "isPickedUp", False) in _effects(knowledge, action)
