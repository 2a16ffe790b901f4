"""``sdt fidelity``: how well C_a predicts the world, measured by a seeded random walk.

For each scene the emulator is reset and the SDT loads its metadata; then ``steps`` random
actions are drawn (PickupObject, PutObject, OpenObject, CloseObject, ToggleObjectOn,
ToggleObjectOff, SliceObject, GoToObject, uniformly). Each is sent in the robot's call form:
the action's ``sdt:thorCallArguments`` from the ontology, preceded by a ``GoToObject`` when the
SDT says the object acted on (the receptacle, for PutObject) is not visible. ``sdt.check``
runs right before the step, the SDT is synced right after it, and the pair
(C_a verdict, world outcome) is recorded.

Arguments: with probability ``FOCUS`` the object is drawn among the scene objects whose
metadata has the capability the action needs (pickupable, receptacle, openable, toggleable,
sliceable), otherwise among all objects; PutObject's first argument is the held object (a
random pickupable when nothing is held), its target is drawn the same way.

A *capacity* failure ("No valid positions to place object found") is not a C_a matter (the
spawn-point search of §3.3 step 8 depends on free space, not on the ontology): it is counted
as its own class and left out of the agreement, and reported beside it.

Deterministic per seed: the generator is seeded with ``f"{seed}:{scene}"`` and every choice
is made over sorted id lists.

``--replay SPLIT`` instead replays ALFRED's expert plans (``sim.replay``) with the gate on and
ALFRED's policies switched on (``sdt:policyContext "alfred"``): every interaction is checked
by C_a right before it reaches the world; the report counts the expert steps C_a refuses that
succeed in the world, and the replay rate when a refusal stops the plan.
"""
from __future__ import annotations

import argparse
import json
import random
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import Any, Sequence

from planner.executor import Executor
from planner.types import ActionPair

ACTIONS: tuple[str, ...] = ("PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn",
                            "ToggleObjectOff", "SliceObject", "GoToObject")
# the metadata capability an action's argument needs (the focused draw); None = any object
CAPABILITY: dict[str, str | None] = {"PickupObject": "pickupable", "PutObject": "receptacle", "OpenObject": "openable",
                                     "CloseObject": "openable", "ToggleObjectOn": "toggleable",
                                     "ToggleObjectOff": "toggleable", "SliceObject": "sliceable", "GoToObject": None}
FOCUS = 0.7
CAPACITY_ERROR = "No valid positions to place object found"  # §3.3 step 8: not a C_a matter
DEFAULT_SCENES = ("FloorPlan1", "FloorPlan5", "FloorPlan201", "FloorPlan205", "FloorPlan301", "FloorPlan305",
                  "FloorPlan401", "FloorPlan405")


@dataclass
class Trial:
    """One random action: what C_a said and what the world did."""

    scene: str
    index: int
    action: str
    object_id: str | None
    target_id: str | None
    valid: bool
    no_op: bool
    success: bool
    explanation: str = ""
    error: str = ""

    @property
    def capacity(self) -> bool:
        return not self.success and CAPACITY_ERROR in self.error

    @property
    def agrees(self) -> bool:
        return self.valid == self.success

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "step": self.index, "action": self.action, "object": self.object_id,
                "target": self.target_id, "valid": self.valid, "no_op": self.no_op, "success": self.success,
                "explanation": self.explanation, "error": self.error}


@dataclass
class FidelityReport:
    """All trials of one run, with the agreement figures."""

    scenes: list[str]
    steps: int
    seed: int
    trials: list[Trial] = field(default_factory=list)
    seconds: float = 0.0

    def _scored(self) -> list[Trial]:
        return [t for t in self.trials if not t.capacity]

    def per_action(self) -> dict[str, dict[str, Any]]:
        """action → confusion counts (valid/invalid × success/failure), agreement, capacity failures."""
        out: dict[str, dict[str, Any]] = {}
        for a in ACTIONS:
            ts = [t for t in self.trials if t.action == a]
            scored = [t for t in ts if not t.capacity]
            c = Counter((t.valid, t.success) for t in scored)
            n = len(scored)
            out[a] = {"n": n, "valid_success": c[(True, True)], "valid_failure": c[(True, False)],
                      "invalid_success": c[(False, True)], "invalid_failure": c[(False, False)],
                      "no_op": sum(t.no_op for t in ts), "capacity": sum(t.capacity for t in ts),
                      "agreement": (c[(True, True)] + c[(False, False)]) / n if n else None}
        return out

    def summary(self) -> dict[str, Any]:
        scored = self._scored()
        valid = [t for t in scored if t.valid]
        n, every = len(scored), self.trials
        valid_all = [t for t in every if t.valid]
        return {"scenes": self.scenes, "steps_per_scene": self.steps, "seed": self.seed, "trials": len(every),
                "scored": n, "capacity_failures": len(every) - n,
                "agreement": sum(t.agrees for t in scored) / n if n else None,
                "valid_then_success": sum(t.success for t in valid) / len(valid) if valid else None,
                # the same two figures with capacity failures counted as C_a errors
                "agreement_with_capacity": sum(t.agrees for t in every) / len(every) if every else None,
                "valid_then_success_with_capacity": (sum(t.success for t in valid_all) / len(valid_all)
                                                     if valid_all else None),
                "seconds": round(self.seconds, 2)}

    def examples(self, per_kind: int = 3) -> dict[str, list[dict[str, Any]]]:
        """Up to ``per_kind`` disagreements per (action, kind), grouped by explanation/error."""
        out: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for t in self.trials:
            if t.agrees or t.capacity:
                continue
            key = f"{t.action} {'valid→failure' if t.valid else 'invalid→success'}"
            if len(out[key]) < per_kind:
                out[key].append(t.to_dict())
        return dict(sorted(out.items()))

    def to_dict(self) -> dict[str, Any]:
        return {"summary": self.summary(), "per_action": self.per_action(), "examples": self.examples()}


def _pick(rng: random.Random, objs: list[dict[str, Any]], cap: str | None, exclude: str | None = None) -> str | None:
    pool = [o for o in objs if o["objectId"] != exclude]
    if cap is not None and rng.random() < FOCUS:
        focused = [o for o in pool if o.get(cap)]
        pool = focused or pool
    ids = sorted(o["objectId"] for o in pool)
    return rng.choice(ids) if ids else None


def _visible_in_sdt(sdt: Any, object_id: str) -> bool:
    box = sdt.scene()
    return bool(sdt.ask("ASK { ?o sdt:isVisible true }", {"o": box.iri(object_id)}))


def walk_scene(sdt: Any, backend: Any, scene: str, steps: int, seed: int) -> list[Trial]:
    """Run the random walk on one scene; the SDT follows the backend (load, then sync per step)."""
    rng = random.Random(f"{seed}:{scene}")
    ev = backend.reset(scene)
    sdt.load_scene(ev.metadata, graph=scene)
    ex = Executor(backend, sdt)
    out: list[Trial] = []
    for i in range(steps):
        action = rng.choice(ACTIONS)
        objs = backend.last_event.metadata["objects"]
        held = [x["objectId"] for x in backend.last_event.metadata.get("inventoryObjects") or []]
        if action == "PutObject":
            obj = held[0] if held else _pick(rng, objs, "pickupable")
            tgt = _pick(rng, objs, "receptacle", exclude=obj)
        else:
            obj, tgt = _pick(rng, objs, CAPABILITY[action]), None
        if obj is None or (action == "PutObject" and tgt is None):
            continue
        pair = ActionPair(action, obj, tgt)
        nav = ex.navigation_target(pair)
        if nav is not None and nav not in held and not _visible_in_sdt(sdt, nav):
            ex.execute(ActionPair("GoToObject", nav))
        r = sdt.check(action, obj, tgt, graph=scene)
        outcome = ex.execute(pair)
        out.append(Trial(scene, i, action, obj, tgt, bool(r.valid), bool(getattr(r, "no_op", False)), outcome.success,
                         str(r.explanation or getattr(r, "note", "") or ""), outcome.error.split(". trace:")[0]))
    sdt.drop_scene(scene)
    return out


def run_fidelity(scenes: Sequence[str], steps: int, seed: int, sdt: Any = None, backend: Any = None) -> FidelityReport:
    """The random walk over ``scenes`` (see the module docstring)."""
    from sdt_kg import SDT
    from sim.emulator import Emulator

    t0 = time.perf_counter()
    sdt = sdt if sdt is not None else SDT.load()
    backend = backend if backend is not None else Emulator()
    rep = FidelityReport(list(scenes), steps, seed)
    for s in scenes:
        rep.trials.extend(walk_scene(sdt, backend, s, steps, seed))
    rep.seconds = time.perf_counter() - t0
    return rep


GATED = frozenset(ACTIONS)


class GatedBackend:
    """A backend wrapper that asks C_a before every gated action and syncs the SDT after every step."""

    def __init__(self, backend: Any, sdt: Any, graph: str = "replay") -> None:
        self.backend, self.sdt, self.graph = backend, sdt, graph
        self.verdicts: list[tuple[str, str | None, str | None, Any, bool, str]] = []

    def __getattr__(self, name: str) -> Any:  # the emulator's other API (used by ALFRED's bookkeeping)
        return getattr(self.backend, name)

    @property
    def last_event(self) -> Any:
        return self.backend.last_event

    def reset(self, scene: Any) -> Any:
        ev = self.backend.reset(scene)
        self.sdt.load_scene(ev.metadata, graph=self.graph)
        return ev

    def step(self, action: Any, **kwargs: Any) -> Any:
        name = action.get("action") if isinstance(action, dict) else action
        verdict = None
        obj = tgt = None
        if name in GATED:
            md = self.backend.last_event.metadata
            held = [x["objectId"] for x in md.get("inventoryObjects") or []]
            obj, tgt = (held[0] if held else None, kwargs.get("objectId")) if name == "PutObject" else (kwargs.get("objectId"), None)
            if obj is not None:
                verdict = self.sdt.check(name, obj, tgt, graph=self.graph)
        ev = self.backend.step(action, **kwargs)
        self.sdt.sync(ev.metadata, graph=self.graph)
        if verdict is not None:
            self.verdicts.append((name, obj, tgt, verdict, bool(ev.metadata["lastActionSuccess"]),
                                  str(ev.metadata.get("errorMessage") or "").split(". trace:")[0]))
        return ev

    def stop(self) -> None:
        self.backend.stop()


def gated_replay(split: str = "valid_seen", alfred_dir: str | None = None, limit: int | None = None,
                 sdt: Any = None) -> dict[str, Any]:
    """ALFRED's expert plans with the gate on (see the module docstring)."""
    from sdt_kg import SDT
    from sdt_kg.conditions import policies_of
    from sim.alfred.tasks import load_tasks
    from sim.emulator import Emulator
    from sim.replay import replay_task

    t0 = time.perf_counter()
    sdt = sdt if sdt is not None else SDT.load()
    sdt.policies = policies_of(sdt.actions, "alfred")
    tasks = load_tasks(split, alfred_dir)[:limit]
    steps = refused_ok = refused_fail = valid_fail = reached = reached_gated = 0
    refusals: list[dict[str, Any]] = []
    for t in tasks:
        gb = GatedBackend(Emulator(), sdt)
        r = replay_task(t, backend=gb)
        blocked = False
        for name, obj, tgt, v, ok, err in gb.verdicts:
            steps += 1
            if not v.valid:
                blocked = True
                refused_ok += ok
                refused_fail += not ok
            elif not ok:
                valid_fail += 1
            if v.valid != ok and len(refusals) < 20:
                refusals.append({"task": t.key, "action": name, "object": obj, "target": tgt, "valid": v.valid,
                                 "explanation": v.explanation, "error": err})
        reached += r.goal_reached
        reached_gated += r.goal_reached and not blocked
        sdt.drop_scene(gb.graph)
    n = len(tasks)
    return {"split": split, "trajectories": n, "checked_steps": steps,
            "refused_steps_that_succeed": refused_ok, "refused_steps_that_fail": refused_fail,
            "valid_steps_that_fail": valid_fail, "goal_reached": reached,
            "goal_reached_with_gate": reached_gated,
            "rate_with_gate": round(reached_gated / n, 4) if n else None,
            "refusals": refusals, "seconds": round(time.perf_counter() - t0, 2)}


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f}%"


def format_report(rep: FidelityReport) -> str:
    """The agreement table, the confusion matrix per action and examples of disagreements."""
    s = rep.summary()
    lines = [f"C_a fidelity: {len(rep.scenes)} scenes × {rep.steps} random actions, seed {rep.seed} "
             f"({s['trials']} actions, {s['seconds']} s)", "",
             f"{'action':<16} {'n':>5} {'agree':>7}   {'V→ok':>5} {'V→fail':>6} {'I→ok':>5} {'I→fail':>6} "
             f"{'no-op':>5} {'capacity':>8}"]
    for a, d in rep.per_action().items():
        lines.append(f"{a:<16} {d['n']:>5} {_pct(d['agreement']):>7}   {d['valid_success']:>5} {d['valid_failure']:>6} "
                     f"{d['invalid_success']:>5} {d['invalid_failure']:>6} {d['no_op']:>5} {d['capacity']:>8}")
    lines += ["", f"overall agreement {_pct(s['agreement'])} over {s['scored']} actions; "
                  f"valid → success {_pct(s['valid_then_success'])}; "
                  f"{s['capacity_failures']} capacity failures ('{CAPACITY_ERROR}') counted apart",
              f"with capacity failures counted as C_a errors: agreement {_pct(s['agreement_with_capacity'])}, "
              f"valid → success {_pct(s['valid_then_success_with_capacity'])}"]
    ex = rep.examples()
    if ex:
        lines += ["", "disagreements (examples):"]
        for k, ts in ex.items():
            lines.append(f"  {k}:")
            for t in ts:
                why = t["explanation"] if not t["valid"] else t["error"]
                lines.append(f"    {t['scene']} #{t['step']} {t['object']} {t['target'] or ''}: {why[:140]}")
    return "\n".join(lines)


def register(subparsers: Any, context: Any = None) -> None:
    """Add ``fidelity`` to the ``sdt`` CLI (called by planner/cli.py)."""
    p = subparsers.add_parser("fidelity", help="measure how well C_a predicts the emulated world (random walk)",
                              description=__doc__.split("\n\n")[1] if __doc__ else None)
    p.add_argument("--scenes", default=",".join(DEFAULT_SCENES), help="comma-separated scene names")
    p.add_argument("--steps", type=int, default=300, help="random actions per scene (default 300)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object {summary, per_action, examples}")
    p.add_argument("--replay", metavar="SPLIT", default=None,
                   help="instead: replay ALFRED's expert plans of SPLIT (e.g. valid_seen) with the gate on")
    p.add_argument("--limit", type=int, default=None, help="with --replay: only the first N trajectories")
    p.set_defaults(func=run_cli)


def run_cli(args: argparse.Namespace) -> int:
    if args.replay:
        try:
            out = gated_replay(args.replay, limit=args.limit)
        except (ValueError, KeyError, FileNotFoundError) as exc:
            print(f"sdt fidelity: {exc}", file=sys.stderr)
            return 2
        if args.json:
            print(json.dumps(out, indent=2))
        else:
            print(f"expert replay on {out['split']} with the gate on: {out['goal_reached_with_gate']}/{out['trajectories']} "
                  f"reach the goal ({_pct(out['rate_with_gate'])}; {out['goal_reached']} without the gate); "
                  f"{out['checked_steps']} steps checked: {out['refused_steps_that_succeed']} refused that succeed in the "
                  f"world, {out['refused_steps_that_fail']} refused that fail, {out['valid_steps_that_fail']} valid that "
                  f"fail ({out['seconds']} s)")
            for r in out["refusals"]:
                why = r["explanation"] if not r["valid"] else "valid, but: " + r["error"]
                print(f"  {r['task']}: {r['action']} {r['object']} {r['target'] or ''}: {why[:140]}")
        return 0
    scenes = [s.strip() for s in str(args.scenes).split(",") if s.strip()]
    if not scenes or args.steps < 1:
        print("sdt fidelity: give at least one scene (--scenes FloorPlan1,...) and --steps >= 1", file=sys.stderr)
        return 2
    try:
        rep = run_fidelity(scenes, args.steps, args.seed)
    except ValueError as exc:  # an unknown scene name
        print(f"sdt fidelity: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(rep.to_dict(), indent=2) if args.json else format_report(rep))
    return 0
