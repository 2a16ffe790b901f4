"""Seeded, composable fault injection: alter the world's ground truth before an episode.

The paper creates failures "by altering the environment's ground truth from the dataset, such as
making an object dirty or placing it inside a closed container"; its examples add a wine bottle
low in the fridge (needs Crouch) and a drawer too small for a knife. Each fault here changes the
emulator's world through its manipulation API (``emu.world``) and returns a JSON-able
:class:`FaultRecord` (name, seed, what it changed, before → after) for the episode record.

=====================  ====================================================  ==============================================
name                   change                                                the failure it causes
=====================  ====================================================  ==============================================
dirty                  every target instance that can be dirty: isDirty      a clean goal needs washing first
in_closed              every target instance moved into a closed openable    PickupObject: "Target object not found within
                       receptacle that accepts it (drawer, cabinet, fridge)  the specified visibility."
needs_crouch           every target instance hidden from a standing agent    PickupObject: "Target object not found within
                       (in a cool task: only while it is low in the Fridge)  the specified visibility." until Crouch
recep_small            one destination instance too small for the target     PutObject: "No valid positions to place
                                                                             object found"
recep_full             one destination instance full: a movable object put   PutObject: "No valid positions to place
                       in it covers all its usable area (take it out first)  object found"
appliance_open_or_on   the task's appliance left on/open (microwave on,      OpenObject Microwave: "Target must be OFF to
                       faucet on, fridge open)                               open!"; ToggleObjectOn Faucet: "can't toggle
                                                                             object on if it's already on!"
hand_full              the agent holds an unrelated small object             PickupObject: "Agent hand has something in it
                                                                             already! Can't pick up anything else"
=====================  ====================================================  ==============================================

``parse_faults("dirty,in_closed")`` validates a CLI list (ValueError naming the valid names);
``apply_faults(emu, names, FaultContext.from_task(task), seed=0)`` applies them in order, each
with its own ``random.Random(f"{seed}:{name}")``, so adding a fault never changes another's choice.
``PAPER_FAULTS`` is the per-task preset for the paper's Table 1 (see sim/data/alfred/PAPER_FAULTS.md).
"""
from __future__ import annotations

import random
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Iterable, Sequence

from sim.alfred.tasks import AlfredTask

FAULT_NAMES: tuple[str, ...] = (
    "dirty",
    "in_closed",
    "needs_crouch",
    "recep_small",
    "recep_full",
    "appliance_open_or_on",
    "hand_full",
)

# Which appliance a task type leaves on/open (ALFRED's heat/cool/clean devices, §5.1).
_APPLIANCE_BY_TASK: dict[str, tuple[str, dict[str, Any]]] = {
    "pick_heat_then_place_in_recep": ("Microwave", {"isToggled": True}),
    "pick_clean_then_place_in_recep": ("Faucet", {"isToggled": True}),
    "pick_cool_then_place_in_recep": ("Fridge", {"isOpen": True}),
}
_APPLIANCE_DEFAULTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("Microwave", {"isToggled": True}),
    ("Faucet", {"isToggled": True}),
    ("Fridge", {"isOpen": True}),
)
# Where needs_crouch hides the target, per task type (None = everywhere).
_CROUCH_PLACE_BY_TASK: dict[str, str] = {"pick_cool_then_place_in_recep": "Fridge"}
RECEP_SMALL_SCALE = 0.02  # usable area fraction: a knife-sized drawer no longer fits the object
CLOSED_CONTAINER_TYPES: tuple[str, ...] = ("Drawer", "Cabinet", "Fridge", "Microwave", "Safe", "Box")
STORAGE_CONTAINER_TYPES: tuple[str, ...] = ("Drawer", "Cabinet", "Safe", "Box")  # preferred hiding places


class FaultError(ValueError):
    """A fault that cannot be parsed or cannot apply to this world."""


@dataclass
class Change:
    """One field changed by a fault (``field='parent'`` for moves, ``'held'`` for the hand)."""

    object_id: str
    field: str
    before: Any
    after: Any


@dataclass
class FaultRecord:
    """What one fault did; stored in the planner's episode."""

    name: str
    seed: int
    applied: bool
    targets: list[str] = field(default_factory=list)
    changes: list[Change] = field(default_factory=list)
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class FaultContext:
    """What the faults aim at: the task's target/destination types (and optional explicit ids)."""

    target_type: str | None = None  # e.g. "WineBottle" (a sliced target names its source: "Apple")
    destination_type: str | None = None  # e.g. "Drawer"
    task_type: str | None = None
    target_ids: Sequence[str] | None = None  # override: exactly these instances
    destination_ids: Sequence[str] | None = None  # override: the receptacle instance to shrink/fill
    expert_destination: str | None = None  # the receptacle ALFRED's expert used (preferred)

    @classmethod
    def from_task(cls, task: AlfredTask, id_map: Callable[[str], str | None] | None = None) -> FaultContext:
        """Targets from ``pddl_params``; the expert's final PutObject receptacle as the destination."""
        p = task.pddl_params
        dest = p.get("mrecep_target") if task.task_type == "pick_and_place_with_movable_recep" else None
        dest = p.get("parent_target") or dest or None
        expert = None
        for a in reversed(task.low_actions):
            if a.action == "PutObject" and a.receptacle_object_id and dest and dest in a.receptacle_object_id:
                expert = id_map(a.receptacle_object_id) if id_map else a.receptacle_object_id
                break
        return cls(p.get("object_target") or None, dest, task.task_type, expert_destination=expert)


def parse_faults(spec: str | Iterable[str] | None) -> list[str]:
    """``"dirty,in_closed"`` → ``["dirty", "in_closed"]``; ``none``/empty → []; ``all`` → every fault."""
    if spec is None:
        return []
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s and s.strip()]
    if items in ([], ["none"]):
        return []
    if items == ["all"]:
        return list(FAULT_NAMES)
    bad = [s for s in items if s not in FAULT_NAMES]
    if bad:
        raise FaultError(f"unknown fault(s) {', '.join(map(repr, bad))}; valid: {', '.join(FAULT_NAMES)} (or none, all, paper)")
    seen: list[str] = []
    for s in items:
        if s not in seen:
            seen.append(s)
    return seen


# ---------------------------------------------------------------------------- helpers


def _world(emu: Any) -> Any:
    return getattr(emu, "world", emu)


def _objects_of_type(world: Any, object_type: str | None) -> list[dict[str, Any]]:
    if not object_type:
        return []
    return [o for oid, o in sorted(world.objects.items()) if o["objectType"] == object_type]


def _targets(world: Any, ctx: FaultContext, pred: Callable[[dict[str, Any]], bool] = lambda o: True) -> list[dict[str, Any]]:
    if ctx.target_ids:
        return [world.objects[i] for i in ctx.target_ids if i in world.objects and pred(world.objects[i])]
    return [o for o in _objects_of_type(world, ctx.target_type) if o.get("pickupable") and pred(o)]


def _not_applicable(name: str, seed: int, why: str) -> FaultRecord:
    return FaultRecord(name, seed, False, note=why)


# ---------------------------------------------------------------------------- the faults


def fault_dirty(world: Any, ctx: FaultContext, rng: random.Random, seed: int) -> FaultRecord:
    objs = _targets(world, ctx, lambda o: bool(o.get("dirtyable")))
    if not objs:
        return _not_applicable("dirty", seed, f"no dirtyable {ctx.target_type} in the scene")
    rec = FaultRecord("dirty", seed, True)
    for o in objs:
        rec.changes.append(Change(o["objectId"], "isDirty", o["isDirty"], True))
        world.set_object_state(o["objectId"], isDirty=True)
        rec.targets.append(o["objectId"])
    return rec


def _closed_containers(world: Any) -> list[dict[str, Any]]:
    return [
        o
        for oid, o in sorted(world.objects.items())
        if o.get("openable") and o.get("receptacle") and o["objectType"] in CLOSED_CONTAINER_TYPES and not o.get("pickupable")
    ]


def _accepts(world: Any, obj_id: str, recep: dict[str, Any]) -> bool:
    """The emulator's own placement rules: type restriction (§1.3) and the footprint fit."""
    facts = getattr(world, "facts", None)
    otype = world.objects[obj_id]["objectType"]
    allowed = facts.placement_restrictions(otype) if facts is not None else None
    if allowed is not None and recep["objectType"] not in allowed:
        return False
    fit = getattr(world, "footprint_fit", None)
    return fit is None or fit(obj_id, recep["objectId"]) is not None


def fault_in_closed(world: Any, ctx: FaultContext, rng: random.Random, seed: int) -> FaultRecord:
    objs = _targets(world, ctx, lambda o: o["objectId"] != getattr(world, "held", None))
    if not objs:
        return _not_applicable("in_closed", seed, f"no {ctx.target_type} to hide")
    # the task's own appliance (a microwave for heating, a fridge for cooling) would do the task's work
    # for it, so hide the object in storage; an appliance is used only when nothing else accepts it
    busy = _APPLIANCE_BY_TASK.get(ctx.task_type or "", (None, {}))[0]
    containers = sorted(
        (c for c in _closed_containers(world) if c["objectType"] != busy),
        key=lambda c: c["objectType"] not in STORAGE_CONTAINER_TYPES,
    )
    rec = FaultRecord("in_closed", seed, True)
    for o in objs:
        oid = o["objectId"]
        ok = [c for c in containers if _accepts(world, oid, c)]
        storage = [c for c in ok if c["objectType"] in STORAGE_CONTAINER_TYPES]
        ok = storage or ok
        if not ok:
            rec.note += f"no closed container accepts {oid}; "
            continue
        c = rng.choice(ok)
        before = world.parent.get(oid) if hasattr(world, "parent") else (o.get("parentReceptacles") or [None])[0]
        if c.get("isOpen"):
            rec.changes.append(Change(c["objectId"], "isOpen", True, False))
            world.set_object_state(c["objectId"], isOpen=False)
        world.place_object(oid, c["objectId"])
        rec.changes.append(Change(oid, "parent", before, c["objectId"]))
        rec.targets.append(oid)
    rec.applied = bool(rec.targets)
    return rec


def fault_needs_crouch(world: Any, ctx: FaultContext, rng: random.Random, seed: int) -> FaultRecord:
    objs = _targets(world, ctx)
    if not objs:
        return _not_applicable("needs_crouch", seed, f"no {ctx.target_type} in the scene")
    rec = FaultRecord("needs_crouch", seed, True)
    # a cool task's object ends up low in the cold appliance (the paper's wine bottle low in the fridge);
    # elsewhere it is hidden from a standing agent wherever it is
    only_in = _CROUCH_PLACE_BY_TASK.get(ctx.task_type or "")
    for o in objs:
        world.set_occluded_when_standing(o["objectId"], True, only_in=only_in)
        after = True if only_in is None else f"while in {only_in}"
        rec.changes.append(Change(o["objectId"], "occluded_when_standing", False, after))
        rec.targets.append(o["objectId"])
    return rec


def _destination(world: Any, ctx: FaultContext, rng: random.Random) -> dict[str, Any] | None:
    if ctx.destination_ids:
        ids = [i for i in ctx.destination_ids if i in world.objects]
        return world.objects[ids[0]] if ids else None
    if ctx.expert_destination and ctx.expert_destination in world.objects:
        return world.objects[ctx.expert_destination]
    cands = [o for o in _objects_of_type(world, ctx.destination_type) if o.get("receptacle")]
    return rng.choice(cands) if cands else None


def _capacity_fault(name: str, scale: float) -> Callable[[Any, FaultContext, random.Random, int], FaultRecord]:
    def apply(world: Any, ctx: FaultContext, rng: random.Random, seed: int) -> FaultRecord:
        d = _destination(world, ctx, rng)
        if d is None:
            return _not_applicable(name, seed, f"no {ctx.destination_type} receptacle in the scene")
        before = getattr(world, "capacity_scale", {}).get(d["objectId"], 1.0)
        world.set_receptacle_capacity(d["objectId"], scale)
        return FaultRecord(name, seed, True, [d["objectId"]], [Change(d["objectId"], "capacity_scale", before, scale)])

    return apply


def fault_recep_full(world: Any, ctx: FaultContext, rng: random.Random, seed: int) -> FaultRecord:
    """One destination filled: a movable object is put in it, and its usable area is what its contents cover.

    Taking an object out frees room again (the object chosen covers at least the target's footprint), as a
    full sink or shelf does. Where no movable object can fill it, the usable area is set to none, and no
    clearing helps: the record says so.
    """
    d = _destination(world, ctx, rng)
    if d is None:
        return _not_applicable("recep_full", seed, f"no {ctx.destination_type} receptacle in the scene")
    rid = d["objectId"]
    fit = getattr(world, "footprint_fit", None)
    targets = _targets(world, ctx)
    needs = [n for n in ((fit(t["objectId"], rid) if fit else None) for t in targets) if n is not None]
    need = max(needs, default=0.0)
    avoid = {ctx.target_type, ctx.destination_type}
    enclosed = getattr(world, "enclosing_closed", lambda oid: None)
    cands = []
    for oid, o in sorted(world.objects.items()):
        if (not o.get("pickupable") or o["objectType"] in avoid or "Knife" in o["objectType"] or oid == getattr(world, "held", None)
                or world.parent.get(oid) == rid or rid in world.descendants(oid) or enclosed(oid) is not None or world.children.get(oid)):
            continue  # not the task's objects, no knife (it would enable slicing), nothing that holds other things
        area = fit(oid, rid) if fit else None
        if area is not None and area >= need and area <= world.free_area(rid) and _accepts(world, oid, d):
            cands.append((area, oid))
    rec = FaultRecord("recep_full", seed, True, [rid])
    before_limit = getattr(world, "area_limit", {}).get(rid)
    if not cands and needs and need > world.free_area(rid):
        return _not_applicable("recep_full", seed, f"{rid} already has no room for the target (e.g. made small): nothing to fill")
    if not cands or not hasattr(world, "limit_receptacle_area"):
        world.set_receptacle_capacity(rid, 0.0)
        rec.changes.append(Change(rid, "capacity_scale", 1.0, 0.0))
        rec.note = f"no movable object can fill {rid}: its usable area is set to none, so taking things out cannot help"
        return rec
    smallest = min(a for a, _ in cands)
    occupant = rng.choice([oid for a, oid in cands if a <= smallest * 1.5])  # a small object that still blocks the target
    before = world.parent.get(occupant)
    world.place_object(occupant, rid)
    world.limit_receptacle_area(rid, world.occupied_area(rid))
    rec.changes += [Change(occupant, "parent", before, rid), Change(rid, "area_limit", before_limit, world.area_limit[rid])]
    rec.note = f"{rid} is full with {occupant}; taking an object out makes room"
    return rec


def fault_appliance_open_or_on(world: Any, ctx: FaultContext, rng: random.Random, seed: int) -> FaultRecord:
    choices = [_APPLIANCE_BY_TASK[ctx.task_type]] if ctx.task_type in _APPLIANCE_BY_TASK else list(_APPLIANCE_DEFAULTS)
    present = [(t, f) for t, f in choices if _objects_of_type(world, t)]
    if not present:
        return _not_applicable("appliance_open_or_on", seed, "no Microwave, Faucet or Fridge in the scene")
    typ, fields = rng.choice(present)
    rec = FaultRecord("appliance_open_or_on", seed, True)
    for o in _objects_of_type(world, typ):
        for k, v in fields.items():
            rec.changes.append(Change(o["objectId"], k, o.get(k), v))
        world.set_object_state(o["objectId"], **fields)
        rec.targets.append(o["objectId"])
    return rec


def fault_hand_full(world: Any, ctx: FaultContext, rng: random.Random, seed: int) -> FaultRecord:
    if getattr(world, "held", None):
        return _not_applicable("hand_full", seed, f"the agent already holds {world.held}")
    avoid = {ctx.target_type, ctx.destination_type}
    cands = [
        o
        for oid, o in sorted(world.objects.items())
        if o.get("pickupable") and o["objectType"] not in avoid and not o.get("receptacle")
        and "Knife" not in o["objectType"]  # a held knife would silently enable slicing
        and (not hasattr(world, "enclosing_closed") or world.enclosing_closed(oid) is None)
    ]
    if not cands:
        return _not_applicable("hand_full", seed, "no free pickupable object to hold")
    o = rng.choice(cands)
    before = world.parent.get(o["objectId"]) if hasattr(world, "parent") else None
    world.give_to_agent(o["objectId"])
    return FaultRecord("hand_full", seed, True, [o["objectId"]], [Change("agent", "held", None, o["objectId"]), Change(o["objectId"], "parent", before, None)])


FAULTS: dict[str, Callable[[Any, FaultContext, random.Random, int], FaultRecord]] = {
    "dirty": fault_dirty,
    "in_closed": fault_in_closed,
    "needs_crouch": fault_needs_crouch,
    "recep_small": _capacity_fault("recep_small", RECEP_SMALL_SCALE),
    "recep_full": fault_recep_full,
    "appliance_open_or_on": fault_appliance_open_or_on,
    "hand_full": fault_hand_full,
}
assert tuple(FAULTS) == FAULT_NAMES


def apply_faults(emu: Any, names: str | Iterable[str] | None, ctx: FaultContext, seed: int = 0, strict: bool = False) -> list[FaultRecord]:
    """Apply faults in order to an emulator (or its world); one record per fault.

    A fault that does not apply (no such object) is recorded with ``applied=False`` and a note,
    or raises :class:`FaultError` when ``strict``. Emit a fresh event afterwards (``Pass``) so
    metadata shows the change.
    """
    world = _world(emu)
    out: list[FaultRecord] = []
    for name in parse_faults(names):
        rng = random.Random(f"{seed}:{name}")  # per-fault stream: composition never shifts a choice
        rec = FAULTS[name](world, ctx, rng, seed)
        if strict and not rec.applied:
            raise FaultError(f"fault {name!r} does not apply: {rec.note}")
        out.append(rec)
    return out


# ---------------------------------------------------------------------------- the paper preset

# paper_task_id → faults reproducing Table 1's "No. Failure" as far as the paper's text says.
# Derivation (task list in sim/data/alfred/paper_table1_tasks.json; table in PAPER_FAULTS.md).
PAPER_FAULTS: dict[int, tuple[str, ...]] = {
    1: ("in_closed", "hand_full"),  # 2 failures: the potato in a closed container, an occupied hand
    2: (),  # 0 failures (2 replans: the forgotten slice, issue 4)
    3: ("recep_small",),  # the paper's small drawer
    4: ("in_closed",),  # 1 failure: the apple in a closed container
    5: (),
    6: ("in_closed", "appliance_open_or_on"),  # 2 failures: the apple hidden, the microwave left on
    7: ("in_closed",),  # 1 failure
    8: ("in_closed", "appliance_open_or_on"),  # 2 failures: the plate hidden, the fridge left open
    9: ("needs_crouch",),  # the paper's wine bottle low in the fridge
    10: (),
    11: (),
    # the paper's kind "dirty" cannot apply: a DishSponge is not dirtyable in 5.0.0 metadata
    12: ("in_closed",),  # 1 failure: the sponge in a closed container
    13: (),
    14: ("in_closed",),  # 1 failure (2 replans)
}


def paper_faults(paper_task_id: int) -> list[str]:
    """The preset fault list for one of the paper's 14 tasks."""
    if paper_task_id not in PAPER_FAULTS:
        raise FaultError(f"no paper task {paper_task_id}; valid: 1..14")
    return list(PAPER_FAULTS[paper_task_id])
