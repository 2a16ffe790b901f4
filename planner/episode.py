"""One task, start to end: goal → relevant objects → propose → ground → gate → execute+sync → resolve → replan.

:class:`EpisodeRunner` chains the stages (each a separate module, testable alone) and
records everything in an :class:`Episode`, which serializes to JSON.
"""
from __future__ import annotations

import json
import time
import weakref
from collections import deque
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Collection, Iterator

from planner.context import build_context
from planner.executor import Executor
from planner.gate import Gate
from planner.goal import parse_goal
from planner.grounding import Grounder, GroundingError
from planner.knowledge import Knowledge, SceneState
from planner.proposers.base import Proposer, ProposerError
from planner.replanner import GoalStatus, check_goal, goal_candidates, states_holding
from planner.resolver import FailureRecord, FailureResolver, classify
from planner.types import ActionPair, Goal, PlanningContext, PlanProposal, Triplet, Usage

SETUPS = ("planner", "resolver", "replanner")  # the paper's ablation: triplets only; + resolver; + replanner


@dataclass
class StepRecord:
    """One step of the trace: what was proposed, grounded, validated and executed."""

    index: int
    phase: str  # plan | repair | resolver | replan | navigate
    proposed: list[Any] | None
    grounded: list[Any] | None = None
    validated: bool | None = None
    explanation: str = ""
    executed: bool = False
    success: bool | None = None
    error: str = ""


@dataclass
class ReplanRecord:
    iteration: int
    unmet: list[str]
    triplets: list[list[Any]]


@dataclass
class Episode:
    """The record of one task (JSON-serializable with :meth:`to_dict` / :meth:`to_json`)."""

    task: str
    instruction: str
    scene: str
    proposer: str
    setup: str
    goal: dict[str, Any] | None = None
    parsed_goal: dict[str, Any] | None = None
    oracle_goal: dict[str, Any] | None = None
    proposed: list[list[Any]] = field(default_factory=list)
    steps: list[StepRecord] = field(default_factory=list)
    failures: list[FailureRecord] = field(default_factory=list)
    replans: list[ReplanRecord] = field(default_factory=list)
    repairs: int = 0
    rejections: int = 0
    gate_checks: int = 0
    sim_steps: int = 0
    planner_goal: dict[str, Any] | None = None  # the planner's own (SDT) verdict on its goal
    checks: dict[str, Any] = field(default_factory=dict)  # sim-side goal checks: alfred, state
    success: bool = False
    goal_condition_rate: float = 0.0
    usage: Usage = field(default_factory=Usage)
    timings: dict[str, float] = field(default_factory=dict)
    wall_time: float = 0.0
    faults: list[dict[str, Any]] = field(default_factory=list)
    error: str = ""
    paper: dict[str, Any] = field(default_factory=dict)

    # the paper's Table 1 columns
    @property
    def no_failures(self) -> int:
        return len(self.failures)

    @property
    def iterations_per_failure(self) -> list[int]:
        return [f.iterations for f in self.failures]

    @property
    def replanner_iterations(self) -> int:
        return len(self.replans)

    def executed_rejected(self) -> list[StepRecord]:
        """Steps C_a refused that were executed anyway (always empty: the gate's invariant)."""
        return [s for s in self.steps if s.validated is False and s.executed]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["failures"] = [f.to_dict() for f in self.failures]
        d["no_failures"] = self.no_failures
        d["iterations_per_failure"] = self.iterations_per_failure
        d["replanner_iterations"] = self.replanner_iterations
        return d

    def to_json(self, **kw: Any) -> str:
        return json.dumps(self.to_dict(), default=str, **kw)


def _weak(method: Callable[..., Any]) -> Callable[..., Any]:
    """``method`` called through a weak reference to its object: the runner hands its own methods to its parts,
    and strong ones would make each episode a reference cycle that only the garbage collector frees."""
    ref, name = weakref.WeakMethod(method), method.__qualname__  # the name only: the method would hold the runner

    def call(*args: Any, **kwargs: Any) -> Any:
        bound = ref()
        if bound is None:
            raise RuntimeError(f"{name}: the episode runner it belongs to is gone")
        return bound(*args, **kwargs)

    return call


class EpisodeRunner:
    """Runs the loop on an SDT already loaded with the scene and a backend in the same state."""

    def __init__(self, sdt: Any, backend: Any, proposer: Proposer, instruction: str, *, setup: str = "replanner",
                 oracle_goal: Goal | None = None, max_resolver_iterations: int = 4, max_replans: int = 3,
                 max_repairs: int = 3, max_steps: int = 120, examples: list[dict[str, Any]] | None = None,
                 episode: Episode | None = None, produced_states: Any = None, engine: str = "gbfs",
                 steps: Any = (), reader: Any = None) -> None:
        if setup not in SETUPS:
            raise ValueError(f"unknown setup {setup!r}: choose one of {', '.join(SETUPS)}")
        self.sdt = sdt
        self.knowledge = Knowledge.of(sdt)
        self.proposer = proposer
        self.instruction = instruction
        self.setup = setup
        self.oracle_goal = oracle_goal
        self.max_replans = max_replans
        self.max_repairs = max_repairs
        self.max_steps = max_steps
        self.examples = examples
        self.gate = Gate(sdt)
        from planner.model.planner import SearchPlanner

        self.steps = list(steps)  # step-by-step descriptions the goal reader may use (ALFRED's high_descs)
        self.reader = reader  # the goal reader (a registered name or an instance); None: the default, offline
        self.produced_states = produced_states  # None: the goal's own states must be brought about (see run)
        self.planner = SearchPlanner(sdt, engine=engine)
        self.executor = Executor(backend, sdt, self.knowledge)
        self.grounder = Grounder(self.knowledge, tracked=_weak(self._tracked))
        self.resolver = FailureResolver(sdt, proposer, _weak(self._act), _weak(self.scene), max_resolver_iterations, self.knowledge)
        self.ep = episode or Episode("", instruction, "", proposer.name, setup)
        self.ep.setup = setup
        self.done: list[Triplet] = []
        self._scene: SceneState | None = None
        self._scene_at = -1
        self.goal: Goal | None = None
        self.reached: dict[str, set[str]] = {}  # objectId → goal states it has held during the episode
        self.ep_parsed: Goal | None = None  # the reading of the instruction (none with an oracle goal)
        self._parse_notes: list[str] = []

    def _tracked(self) -> Collection[str]:
        """The objectIds of the planner's last task (the grounder prefers them among equally usable instances)."""
        task = self.planner.task
        return task.ids.values() if task is not None else ()

    # -- stage helpers ------------------------------------------------------------------
    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.ep.timings[name] = self.ep.timings.get(name, 0.0) + time.perf_counter() - t0

    def scene(self) -> SceneState:
        """The SDT's scene, re-read only after the world changed."""
        if self._scene is None or self._scene_at != self.executor.steps:
            self._scene = SceneState.read(self.sdt)
            self._scene_at = self.executor.steps
        return self._scene

    def context(self) -> PlanningContext:
        with self.stage("context"):
            ctx = build_context(self.sdt, self.instruction, self.scene(), self.oracle_goal,
                                self.ep_parsed, examples=self.examples,
                                views=getattr(self.proposer, "reads_scene_views", True))
        ctx.planner = self.planner
        return ctx

    def _record(self, phase: str, proposed: Triplet | None, pair: ActionPair | None) -> StepRecord:
        rec = StepRecord(len(self.ep.steps), phase, proposed.to_list() if proposed else None, pair.to_list() if pair else None)
        self.ep.steps.append(rec)
        return rec

    def _act(self, pair: ActionPair, phase: str, navigate: bool = True, proposed: Triplet | None = None) -> tuple[bool, str]:
        """Navigate if needed, gate, execute, sync: the only path to the simulator."""
        nav, walk = self.executor.navigation_target(pair), self.knowledge.navigation_action()
        if navigate and nav and walk:
            o = self.scene().objects.get(nav)
            if o is not None and not o.visible:
                self._step(ActionPair(walk, nav), "navigate", None)
        return self._step(pair, phase, proposed)

    def _step(self, pair: ActionPair, phase: str, proposed: Triplet | None) -> tuple[bool, str]:
        rec = self._record(phase, proposed, pair)
        with self.stage("gate"):
            v = self.gate.check(pair)
        rec.validated, rec.explanation = v.valid, v.explanation
        if not v.valid:
            return False, f"rejected by C_a: {v.explanation}"
        if v.no_op:  # C_a: the world would do it and change nothing (e.g. open an open fridge): skip it
            rec.explanation, rec.success = v.note, True
            self.grounder.commit(pair, self.scene())
            return True, ""
        before = self.scene()  # types do not change with a step: bind from the state read before it
        atoms = self.planner.current_atoms((pair.object_id, pair.target_id))
        with self.stage("execute"):
            out = self.executor.execute(pair)
        rec.executed, rec.success, rec.error = True, out.success, out.error
        if not out.success and classify(out.error, self.resolver.recovery) in self.resolver.recovery.persistent:
            # e.g. no room in this drawer: plans from now on use another, until something is taken out of it
            held = before.objects.get(pair.target_id) if pair.target_id else None
            self.planner.forbid(pair, held.contains if held is not None else None)
        if out.success:
            self.grounder.commit(pair, before)
            self.planner.observe_step(pair, atoms)  # what the world's rules produced, as the model predicts
            self._observe()
            if self.planner.bans_on_contents:
                now = self.scene()
                self.planner.release(lambda rid: now.objects[rid].contains if rid in now.objects else ())
        return out.success, out.error

    # -- the loop -------------------------------------------------------------------------
    def run(self) -> Episode:
        t0 = time.perf_counter()
        ep = self.ep
        try:
            proposal = self._propose()
            self._observe()
            ep.goal = proposal.goal.to_dict()
            ep.proposed = [t.to_list() for t in proposal.triplets]
            self.run_triplets(proposal.triplets, "plan")
            if self.setup == "replanner":
                seen: set[tuple[Any, ...]] = set()
                for it in range(1, self.max_replans + 1):
                    status = self.goal_status()
                    if status.satisfied or len(self.ep.steps) >= self.max_steps:
                        break
                    ctx = self.context()
                    with self.stage("replan"):
                        extra = self.proposer.replan(ctx, self.goal, status.unmet, list(self.done))
                        if not extra:  # the search completes any proposer's plan from the current state
                            extra = self._search_plan()
                    key = (tuple(t.to_list().__repr__() for t in extra), self.planner.current_atoms())
                    if key in seen:  # the same plan from the same state would fail the same way
                        ep.replans.append(ReplanRecord(it, status.unmet + ["stopped: the replanner would repeat an identical plan"
                                                                           " from an identical state"], []))
                        break
                    seen.add(key)
                    ep.replans.append(ReplanRecord(it, status.unmet, [t.to_list() for t in extra]))
                    if not extra:
                        break
                    self.run_triplets(extra, "replan")
        except ProposerError as exc:
            ep.error = f"proposer: {exc}"
            parse_notes = self._parse_notes
            if self.ep_parsed is None and self.oracle_goal is None and parse_notes:
                ep.error += f" ({'; '.join(parse_notes)})"
        finally:
            if self.goal is not None:
                ep.planner_goal = self.goal_status().to_dict()
                if not ep.planner_goal["satisfied"] and not ep.error:  # an unmet goal always says why
                    ep.error = ("goal not reached: " + "; ".join(ep.planner_goal["unmet"][:2]) + self._refused_note()
                                + (f"; last failure: {ep.failures[-1].error[:120]}" if ep.failures else ""))
            ep.rejections, ep.gate_checks, ep.sim_steps = self.gate.rejections, self.gate.checks, self.executor.steps
            ep.usage = self.proposer.usage
            ep.wall_time = time.perf_counter() - t0
        return ep

    def _propose(self) -> PlanProposal:
        """Read the goal (unless an oracle goal is given), and ask the proposer for the first plan."""
        ep = self.ep
        self._parse_notes = []
        if self.oracle_goal is None:  # a given goal is not read from the words again
            with self.stage("goal"):
                parsed = parse_goal(self.instruction, self.knowledge, self.scene().goal_scene(), steps=self.steps,
                                    reader=self.reader)
            self._parse_notes = parsed.notes
            self.ep_parsed = parsed.goal
            ep.parsed_goal = parsed.goal.to_dict() if parsed.goal else None
        ep.oracle_goal = self.oracle_goal.to_dict() if self.oracle_goal else None
        self._set_produced(self.oracle_goal or self.ep_parsed)
        ctx = self.context()
        with self.stage("propose"):
            proposal = self.proposer.propose(ctx)
        self.goal = proposal.goal
        self._set_produced(self.goal)
        return proposal

    def first_plan(self) -> list[Triplet]:
        """The proposer's first plan from the current state, without acting: what a fault-free run sets out to do.

        (``planner.solver`` aims the paper's small drawer at the receptacle the robot reaches for.) Raises
        :class:`ProposerError` where :meth:`run` would record it.
        """
        return list(self._propose().triplets)

    def _refused_note(self) -> str:
        """"; the world refused for good: …" naming the steps the planner dropped, or nothing."""
        refused = ", ".join(f"{a}({', '.join(ids)})" for a, ids in sorted(self.planner.forbidden))
        return f"; the world refused for good: {refused}" if refused else ""

    def _observe(self) -> None:
        """Remember which goal states each goal instance has reached (a later step may undo one)."""
        if self.goal is None or not self.goal.states:
            return
        scene = self.scene()
        for o in goal_candidates(self.goal, scene, self.knowledge):
            now = states_holding(o, self.goal.states, self.knowledge)
            if now:
                self.reached.setdefault(o.object_id, set()).update(now)

    def _set_produced(self, goal: Goal | None) -> None:
        if goal is None:
            return
        if self.produced_states is None:
            self.planner.produced = frozenset()
        elif self.produced_states == "goal":  # ALFRED's reading: the task's states are brought about in the episode
            # by a rule ("heated in the microwave"); a state an action sets directly (a lamp switched on) has no rule's mark
            self.planner.produced = frozenset(s for s in goal.states if not self.knowledge.transforms(s)
                                              and self.knowledge.rules_producing(s, goal.object_type))
        else:
            self.planner.produced = frozenset(self.produced_states)

    def _search_plan(self) -> list[Triplet]:
        from planner.model.search import SearchFailed
        from planner.goal.language import GoalError

        try:
            return self.planner.plan(self.goal).triplets  # type: ignore[arg-type]
        except (SearchFailed, GoalError) as exc:
            self.ep.error = self.ep.error or f"planner: {exc}{self._refused_note()}"
            return []

    def goal_status(self) -> GoalStatus:
        assert self.goal is not None
        from planner.goal.language import GoalError

        try:
            ok = self.planner.satisfied(self.goal)
        except GoalError as exc:
            return GoalStatus(False, [], [f"goal: {exc}"])
        if not self.goal.is_simple():
            return GoalStatus(ok, [str(self.goal)] if ok else [], [] if ok else [f"goal {self.goal}: not yet true"])
        st = self._simple_status()  # the words of each condition; the verdict is the model's
        return GoalStatus(ok, st.met, [] if ok else (st.unmet or [f"goal {self.goal}: not yet true"]), st.object_id)

    def _simple_status(self) -> GoalStatus:
        assert self.goal is not None
        prefer = self.grounder.bindings.get(self.knowledge.slices_into(self.goal.object_type) or "") or self.grounder.bindings.get(self.goal.object_type)
        return check_goal(self.goal, self.scene(), self.knowledge, prefer, self.reached)

    def run_triplets(self, triplets: list[Triplet], phase: str) -> None:
        queue: deque[tuple[Triplet, int, str]] = deque((t, 0, phase) for t in triplets)
        while queue and len(self.ep.steps) < self.max_steps:
            t, depth, ph = queue.popleft()
            with self.stage("ground"):
                try:
                    pair = self.grounder.ground(t, self.scene())
                except GroundingError as exc:
                    rec = self._record(ph, t, None)
                    rec.error = f"grounding: {exc}"
                    self._repair(queue, t, str(exc), depth)
                    continue
            ok, msg = self._act(pair, ph, True, t)
            if ok:
                self.done.append(Triplet(pair.action, pair.object_id, pair.target_id))
                continue
            if self.ep.steps[-1].validated is False:  # the reasoner refused it (the world never saw it): repair the plan
                self._repair(queue, Triplet(pair.action, pair.object_id, pair.target_id), msg, depth)
                continue
            if self.setup not in ("resolver", "replanner"):  # triplets only: the failure stands, unresolved
                fr = FailureRecord(t.to_list(), pair.to_list(), msg, classify(msg, self.resolver.recovery))
                if not any(f.grounded == fr.grounded and f.kind == fr.kind for f in self.ep.failures):
                    self.ep.failures.append(fr)  # a repair retrying the same step is the same failure case
                continue
            with self.stage("resolve"):
                fr = self.resolver.resolve(self.instruction, t, pair, msg)
            self.ep.failures.append(fr)
            if fr.resolved and fr.final:
                final = ActionPair(fr.final[0], fr.final[1] or None, fr.final[2] or None)
                for oid in (final.object_id, final.target_id):
                    if oid:
                        self.grounder.rebind(oid, self.scene())
                self.done.append(Triplet(final.action, final.object_id, final.target_id))

    def _repair(self, queue: deque, rejected: Triplet, explanation: str, depth: int) -> None:
        if depth >= self.max_repairs:
            return
        ctx = self.context()
        with self.stage("repair"):
            fix = self.proposer.repair(ctx, rejected, explanation, list(self.done))
        self.ep.repairs += 1
        helpers = [self.proposer, getattr(self.proposer, "inner", None), getattr(self.proposer, "fallback", None)]
        if fix and any(getattr(p, "plans_from_state", False) for p in helpers):
            queue.clear()  # a whole new plan from the current state replaces the rest of the old one
        for t in reversed(fix):
            queue.appendleft((t, depth + 1, "repair"))
