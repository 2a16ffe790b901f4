"""The context-aware failure resolver (paper, Fig. "Context-Aware Failure Resolver").

On an execution error:

1. :func:`classify` the ai2thor error message (exact 5.x strings);
2. build the ActionSearch Graph for the objects concerned (``sdt.action_search_graph``: every
   step whose C_a holds now, on the object, its containers, same-type alternatives, …);
3. turn each valid step into a candidate pair A' = (recovery step, retry), e.g.
   ``[(Crouch), (PickupObject WineBottle)]`` or ``[(OpenObject Drawer|B), (PutObject Drawer|B)]``;
4. drop pairs already tried at this failure point (adaptive memory);
5. ask the ranker (the query generator's question, with the feedback of earlier attempts);
6. run the best pair through the gate and the executor; stop when the retry succeeds.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from planner.knowledge import Knowledge, SceneState, innermost_parent
from planner.recovery import RecoveryKnowledge, default_recovery
from planner.proposers.base import Proposer
from planner.types import ActionPair, FailureContext, Triplet

def classify(message: str, recovery: RecoveryKnowledge | None = None) -> str:
    """The kind of an ai2thor error message, by the ontology's ``sdt:FailureKind`` patterns.

    >>> classify("Target object not found within the specified visibility.")
    'not_visible'
    >>> classify("No valid positions to place object found")
    'no_valid_position'
    >>> classify("something new")
    'other'
    """
    return (recovery or default_recovery()).classify(message)


@dataclass
class Attempt:
    pair: list[list[Any]]
    outcome: str  # "resolved" | "step failed: …" | "rejected: …" | "retry failed: …"


@dataclass
class FailureRecord:
    """One execution failure and how the resolver handled it."""

    triplet: list[Any]
    grounded: list[Any]
    error: str
    kind: str
    iterations: int = 0
    resolved: bool = False
    attempts: list[Attempt] = field(default_factory=list)
    candidates: int = 0
    final: list[Any] | None = None  # the retry that succeeded (its target may differ)

    def to_dict(self) -> dict[str, Any]:
        return {"triplet": self.triplet, "grounded": self.grounded, "error": self.error, "kind": self.kind,
                "iterations": self.iterations, "resolved": self.resolved, "candidates": self.candidates,
                "pairs_tried": [a.pair for a in self.attempts], "attempts": [a.__dict__ for a in self.attempts],
                "final": self.final}


# act(pair, phase, navigate) -> (ok, message): runs the gate and the executor for one step
Act = Callable[[ActionPair, str, bool], tuple[bool, str]]

def _recovery(knowledge: Any) -> RecoveryKnowledge:
    """The ontology's failure table of ``knowledge``'s SDT (the bundled one for a source without it)."""
    read = getattr(knowledge, "recovery", None)
    return read() if callable(read) else default_recovery()


def _local(iri: Any) -> str:
    return str(iri).rsplit("#", 1)[-1]


def _has_object_effect(sdt: Any, action: str) -> bool:
    try:
        return any(e.on == "object" for e in sdt.action(action).effects)
    except Exception:  # noqa: BLE001 - an action the SDT does not know has no effect
        return False


def enabling_steps(sdt: Any, refused: dict[str, Any], valid: list[dict[str, Any]]) -> list[ActionPair]:
    """Valid steps on a refused step's object whose ontology effect changes what its failed C_a part tests.

    E.g. OpenObject Microwave is refused by the part "object is off if it must be" (its ASK
    tests ``sdt:isToggled``); ToggleObjectOff Microwave is valid and has the effect
    ``isToggled false`` on its object, so it enables the opening.
    """
    same = [d for d in valid if d.get("object") == refused.get("object") and d.get("target") is None
            and d["action"] != refused["action"] and _has_object_effect(sdt, d["action"])]
    if not same:  # nothing could enable it: its failing parts need not be computed (a lazy check stays unrun)
        return []
    check = refused.get("check")
    failed = set(getattr(check, "failed_parts", ()) or ())
    try:
        spec = sdt.action(refused["action"])
    except Exception:  # noqa: BLE001 - an action the SDT does not know enables nothing
        return []
    asks = " ".join(p.ask for p in spec.parts if p.label in failed)
    if not asks:
        return []
    out = []
    for d in same:
        try:
            effects = sdt.action(d["action"]).effects
        except Exception:  # noqa: BLE001
            continue
        if any(e.on == "object" and (f"sdt:{_local(e.property)}" in asks or str(e.property) in asks) for e in effects):
            out.append(ActionPair(d["action"], d.get("object")))
    return sorted(out, key=lambda p: (p.action, p.object_id or ""))


def _can_enable(sdt: Any, step: ActionPair, retry: ActionPair) -> bool:
    """Could ``retry`` pass C_a after ``step``? When it passes now: unless ``step`` changes a property of
    ``retry``'s objects that ``retry`` tests (closing the drawer it would put into). When it fails now: when an
    ontology effect of ``step`` changes a property that a failing part of ``retry`` tests."""
    if not hasattr(sdt, "check"):  # nothing to predict with: keep the pair for the ranker
        return True
    try:
        check = sdt.check(retry.action, retry.object_id, retry.target_id)
    except Exception:  # noqa: BLE001 - an unknown object/action cannot be enabled
        return False
    try:
        spec, effects = sdt.action(retry.action), sdt.action(step.action).effects
    except Exception:  # noqa: BLE001
        return bool(check.valid)
    if check.valid:  # it passes now: a step that changes what it tests on its objects can only put that at risk
        asks = " ".join(p.ask for p in spec.parts)
        risky = {step.object_id if e.on == "object" else step.target_id for e in effects
                 if e.on != "agent" and (f"sdt:{_local(e.property)}" in asks or str(e.property) in asks)}
        return not (risky & {retry.object_id, retry.target_id} - {None})
    failed = set(check.failed_parts or ())
    asks = " ".join(p.ask for p in spec.parts if p.label in failed)
    tested = [e for e in effects if f"sdt:{_local(e.property)}" in asks or str(e.property) in asks]
    if any(e.on == "agent" for e in tested):
        return True  # the agent is in every step: an effect on it can enable the retry
    touched = {step.object_id if e.on == "object" else step.target_id for e in tested}
    return bool(touched & {retry.object_id, retry.target_id} - {None})


def candidate_pairs(sdt: Any, failed: ActionPair, scene: SceneState, knowledge: Knowledge,
                    kind: str | None = None) -> list[list[ActionPair]]:
    """A' from the ActionSearch Graph: (valid step now, retry) pairs for the objects concerned.

    A step C_a refuses now enters as a chain (enabling step, that step, retry) when a valid
    step on the same object has an effect on what the refusing part tests (see
    :func:`enabling_steps`), so one resolver iteration runs e.g. ToggleObjectOff, OpenObject, PickupObject.
    For a failure ``kind`` the ontology marks ``sdt:repairedByViewpoint``, a valid change of the
    camera's height followed by a tilt enters as one chain too (Crouch, LookUp, PickupObject), since a
    crouch can take an object out of the view that it uncovers.
    """
    objects = [o for o in (failed.object_id, failed.target_id, scene.agent.holds) if o]
    # refused steps are decided by their single ASK; a refusal is explained only where read below
    graph = sdt.action_search_graph(list(dict.fromkeys(objects)), include_invalid=True, explain="lazy", invalid_pairs=False)
    ftype = scene.objects[failed.target_id].object_type if failed.target_id in scene.objects else None
    out: list[list[ActionPair]] = []
    seen: set[tuple] = set()
    steps = [d for _, d in graph.nodes(data=True) if d.get("kind") == "step"]
    valid = [d for d in steps if d.get("valid", True)]
    for d in steps:
        if d.get("valid", True) or d.get("target") is not None or d["action"] == failed.action:
            continue
        for pre in enabling_steps(sdt, d, valid):
            chain = [pre, ActionPair(d["action"], d.get("object")), failed]
            key = tuple((p.action, p.object_id, p.target_id) for p in chain)
            if key not in seen:
                seen.add(key)
                out.append(chain)
    for d in valid:
        step = ActionPair(d["action"], d.get("object"), d.get("target"))
        if step == failed:
            continue
        retry = failed
        alt = step.target_id or step.object_id  # the receptacle a placement step uses, else the step's object
        if failed.target_id and alt and alt != failed.target_id and alt in scene.objects and scene.objects[alt].object_type == ftype:
            retry = ActionPair(failed.action, failed.object_id, alt)  # another receptacle of the same type
        if step == retry:
            continue  # the retry itself
        if retry != failed and not _can_enable(sdt, step, retry):
            continue  # e.g. walking to a closed drawer cannot make putting into it valid; opening it can
        pair = [step, retry]
        key = tuple((p.action, p.object_id, p.target_id) for p in pair)
        if key not in seen:
            seen.add(key)
            out.append(pair)
    rk = _recovery(knowledge)
    spec = rk.spec(kind) if kind else None
    if spec is not None and spec.retry_elsewhere and failed.target_id in scene.objects and hasattr(sdt, "holds"):
        # the same step into another receptacle of the class that C_a accepts now, nearest first
        same = sorted((o for o in scene.objects.values() if o.object_type == ftype and o.object_id != failed.target_id),
                      key=lambda o: (o.distance, o.object_id))
        for o in same[:6]:
            retry = ActionPair(failed.action, failed.object_id, o.object_id)
            key = ((retry.action, retry.object_id, retry.target_id),)
            if key not in seen and sdt.holds(failed.action, failed.object_id, o.object_id):
                seen.add(key)
                out.append([retry])
    for chain in _clearing_chains(sdt, spec, failed, scene, valid, knowledge):
        key = tuple((p.action, p.object_id, p.target_id) for p in chain)
        if key not in seen:
            seen.add(key)
            out.append(chain)
    if spec is not None and spec.viewpoint:
        lifts = [d["action"] for d in valid if rk.is_view_action(d["action"]) and rk.view[d["action"]].height]
        tilts = sorted(a for a, v in rk.view.items() if v.horizon and not v.height)
        for lift in sorted(lifts):
            for tilt in tilts:
                chain = [ActionPair(lift), ActionPair(tilt), failed]
                key = tuple((p.action, p.object_id, p.target_id) for p in chain)
                if key not in seen:
                    seen.add(key)
                    out.append(chain)
    return sorted(out, key=lambda p: [(s.action, s.object_id or "", s.target_id or "") for s in p])


def _clearing_chains(sdt: Any, spec: Any, failed: ActionPair, scene: SceneState, valid: list[dict[str, Any]],
                     knowledge: Any) -> list[list[ActionPair]]:
    """For a refused placement whose kind has an ``occupant`` repair: take an object out of the receptacle first.

    The chain puts the held object aside (the failed action, into the nearest other receptacle C_a
    accepts now), takes the occupant out with the repair's action, puts it aside the same way, takes
    the held object back with the repair's action, and retries: e.g. PutObject Potato→CounterTop,
    PickupObject Mug, PutObject Mug→CounterTop, PickupObject Potato, PutObject Potato→SinkBasin.
    """
    held, dest = scene.agent.holds, failed.target_id
    if spec is None or not held or failed.object_id != held or dest not in scene.objects:
        return []
    if not any(rep.role == "occupant" for rep in spec.repairs):
        return []
    asides = sorted((d["target"] for d in valid if d["action"] == failed.action and d.get("object") == held
                     and d.get("target") not in (None, dest) and d.get("target") in scene.objects),
                    key=lambda t: (scene.objects[t].distance, t))
    if not asides and hasattr(sdt, "holds"):  # the graph's neighbourhood has no room: the nearest receptacle C_a accepts
        near = sorted((o for o in scene.objects.values() if o.object_id not in (dest, held) and "Receptacle" in knowledge.affords(o.object_type)),
                      key=lambda o: (o.distance, o.object_id))
        asides = next(([o.object_id] for o in near if sdt.holds(failed.action, held, o.object_id)), [])
    if not asides:
        return []
    aside = asides[0]
    sources = {o.slice_of for o in scene.objects.values() if o.slice_of}  # a sliced source is gone from the world
    out = []
    for rep in spec.repairs:
        if rep.role != "occupant":
            continue
        for c in sorted(scene.objects[dest].contains):
            o = scene.objects.get(c)
            if o is None or c == held or c in sources or innermost_parent(scene, c, knowledge) != dest:
                continue
            affords = getattr(knowledge, "affords", None)
            if callable(affords) and "Pickupable" not in affords(o.object_type):
                continue  # a fitting (a faucet on the sink) does not take up the room
            out.append([ActionPair(failed.action, held, aside), ActionPair(rep.action, c), ActionPair(failed.action, c, aside),
                        ActionPair(rep.action, held), failed])
    return out


def relations(scene: SceneState, ids: Sequence[str], knowledge: Knowledge) -> list[tuple[str, str, Any]]:
    """SDT relations about the objects of the candidates, for the ranker (and the LLM's facts)."""
    rel: list[tuple[str, str, Any]] = []
    if scene.agent.holds:
        rel.append(("agent", "holds", scene.agent.holds))
    rel.append(("agent", "isStanding", scene.agent.standing))
    rel.append(("agent", "height", scene.agent.pos[1] if scene.agent.pos else 0.9))
    rel.append(("agent", "horizon", scene.agent.horizon))
    if scene.agent.pos is not None:
        rel.append(("agent", "position", tuple(round(v, 3) for v in scene.agent.pos)))
    for oid in dict.fromkeys(ids):
        o = scene.objects.get(oid)
        if o is None:
            continue
        rel.append((oid, "type", o.object_type))
        for k in ("isOpen", "isToggled", "isVisible", "isPickedUp"):
            if k in o.props:
                rel.append((oid, k, o.props[k]))
        if o.pos is not None:
            rel.append((oid, "height", o.pos[1]))
            rel.append((oid, "position", tuple(round(v, 3) for v in o.pos)))
        if o.distance != float("inf"):
            rel.append((oid, "distance", round(o.distance, 2)))
        rel.append((oid, "contents", len(o.contains)))
        inner = innermost_parent(scene, oid, knowledge)
        if inner:
            rel.append((oid, "inReceptacle", inner))
        for c in o.controls:
            rel.append((oid, "controls", c))
    return rel


class FailureResolver:
    """Bounded search over A' with adaptive memory and a ranker's choice."""

    def __init__(self, sdt: Any, ranker: Proposer, act: Act, read_scene: Callable[[], SceneState],
                 max_iterations: int = 4, knowledge: Knowledge | None = None) -> None:
        self.sdt = sdt
        self.ranker = ranker
        self.act = act
        self.read_scene = read_scene
        self.max_iterations = max_iterations
        self.knowledge = knowledge or Knowledge.of(sdt)
        self.recovery = _recovery(self.knowledge)
        self.memory: dict[tuple, set[tuple]] = {}  # failure point → pairs tried there

    def resolve(self, instruction: str, triplet: Triplet, failed: ActionPair, error: str) -> FailureRecord:
        kind = classify(error, self.recovery)
        rec = FailureRecord(triplet.to_list(), failed.to_list(), error, kind)
        point = (failed.action, failed.object_id, failed.target_id, kind, len(self.memory))
        tried = self.memory.setdefault(point, set())  # this failure point's memory (a later recurrence is a new point)
        feedback: list[str] = []
        while rec.iterations < self.max_iterations:
            scene = self.read_scene()
            cands = [c for c in candidate_pairs(self.sdt, failed, scene, self.knowledge, kind)
                     if tuple(p.to_list().__repr__() for p in c) not in tried]
            rec.candidates = max(rec.candidates, len(cands))
            if not cands:
                break
            ids = [i for c in cands for p in c for i in (p.object_id, p.target_id) if i]
            rels = relations(scene, [failed.object_id or "", failed.target_id or ""] + ids, self.knowledge)
            fc = FailureContext(instruction, triplet, failed, error, kind,
                                tried=[[ActionPair(p[0], p[1] or None, p[2] or None) for p in a.pair] for a in rec.attempts],
                                feedback=list(feedback), facts=[f"{s} {p} {v}" for s, p, v in rels], relations=rels,
                                recovery=self.recovery)
            order = self.ranker.rank(fc, cands)
            pick = next((cands[i] for i in order if 0 <= i < len(cands)), cands[0])
            tried.add(tuple(p.to_list().__repr__() for p in pick))
            rec.iterations += 1
            outcome = self._run_pair(pick)
            rec.attempts.append(Attempt([p.to_list() for p in pick], outcome))
            if outcome == "resolved":
                rec.resolved = True
                rec.final = pick[-1].to_list()
                break
            feedback.append(f"{[p.to_list() for p in pick]}: {outcome}")
        return rec

    def _run_pair(self, pair: list[ActionPair]) -> str:
        prev: ActionPair | None = None
        for i, step in enumerate(pair):
            navigate = not (prev is not None and self.recovery.is_view_action(prev.action))  # a walk would undo the viewpoint
            ok, msg = self.act(step, "resolver", navigate)
            if not ok:
                return f"{'retry' if i == len(pair) - 1 else 'step'} failed: {msg}"
            prev = step
        return "resolved"
