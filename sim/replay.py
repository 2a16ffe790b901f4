"""Expert replay: ALFRED's own plans, executed in a 5.x backend with ALFRED's ThorEnv semantics.

For every trajectory the initial state is rebuilt on the 5.0.0 scene
(:func:`sim.alfred.initial_state.build_initial_state`) and the expert ``low_actions`` are
replayed:

* **Navigation.** ALFRED's MoveAhead/Rotate/Look steps were recorded on 2.1.0 geometry and do
  not transfer to 5.0.0 object placements, so they are skipped; before each interaction the
  agent goes to the target's interaction pose with the high-level ``GoToObject(objectId)``
  (the emulator teleports; the real adapter does GetInteractablePoses + TeleportFull).
* **Interactions** are sent in their 5.x form through :class:`sim.goals.ThorEnvLike`, which
  applies ALFRED's ``to_thor_api_exec`` conversions: PutObject 2.1.0
  ``(objectId=held, receptacleObjectId=R)`` → 5.x ``PutObject(objectId=R, forceAction=True,
  placeStationary=True)``; CloseObject with ``forceAction``; the knife check before SliceObject;
  and ThorEnv's clean/heat/cool bookkeeping with ``check_clean`` after a Faucet turns on.
* **Ids** are mapped with :class:`sim.alfred.initial_state.IdMapper`; slice ids
  (``…|AppleSliced_2``) are resolved against the pieces that exist after slicing.
* **Goal**: ALFRED's ``env/tasks.py`` check (the replay figure) and the state-based check.
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

from sim.alfred.ids import parse_object_id
from sim.alfred.initial_state import IdMapper, build_initial_state, teleport_action
from sim.alfred.tasks import AlfredTask
from sim.goals import AlfredActionError, GoalCheck, ThorEnvLike, check_goals

BackendFactory = Callable[[], Any]


def _default_backend() -> Any:
    from sim.emulator import Emulator  # imported lazily: the loader and goal checks need no emulator

    return Emulator()


@dataclass
class StepRecord:
    """One replayed interaction."""

    index: int
    action: str
    alfred_id: str | None
    thor_id: str | None
    success: bool
    error: str = ""


@dataclass
class ReplayResult:
    """The outcome of one trajectory's expert replay."""

    task: str
    task_type: str
    scene: str
    goal_reached: bool  # ALFRED's check (env/tasks.py + ThorEnv sets)
    alfred: GoalCheck | None = None
    state: GoalCheck | None = None
    failure: str = ""  # "" when the goal is reached
    reason: str = ""  # grouping key of the failure
    steps: list[StepRecord] = field(default_factory=list)
    id_mappings: list[dict[str, Any]] = field(default_factory=list)  # non-verbatim id resolutions
    seconds: float = 0.0

    def to_dict(self, with_steps: bool = False) -> dict[str, Any]:
        d: dict[str, Any] = {
            "task": self.task,
            "task_type": self.task_type,
            "scene": self.scene,
            "goal_reached": self.goal_reached,
            "alfred_check": self.alfred.to_dict() if self.alfred else None,
            "state_check": self.state.to_dict() if self.state else None,
            "failure": self.failure,
            "reason": self.reason,
            "interactions": len(self.steps),
            "id_mappings": self.id_mappings,
            "seconds": round(self.seconds, 4),
        }
        if with_steps:
            d["steps"] = [s.__dict__ for s in self.steps]
        return d


class _Resolver:
    """ALFRED id → id in the live world (static mapping + slices resolved at use time)."""

    def __init__(self, mapper: IdMapper) -> None:
        self.mapper = mapper

    def __call__(self, alfred_id: str, metadata: dict[str, Any]) -> tuple[str | None, str]:
        parsed = parse_object_id(alfred_id)
        if parsed is not None and parsed.is_slice:
            src = self.mapper.map(parsed.base_id)
            if src.thor_id is None:
                return None, f"unmapped slice source {parsed.base_id}: {src.reason}"
            want = f"{src.thor_id}|{parsed.suffix}"
            ids = [o["objectId"] for o in metadata["objects"]]
            if want in ids:
                return want, ""
            prefix = f"{src.thor_id}|{parsed.object_type}_"
            pieces = sorted((i for i in ids if i.startswith(prefix)), key=lambda i: int(i.rsplit("_", 1)[1]))
            if not pieces:
                return None, f"no {parsed.object_type} pieces of {src.thor_id} (not sliced?)"
            n = int(parsed.suffix.rsplit("_", 1)[1])  # type: ignore[union-attr]
            return min(pieces, key=lambda i: abs(int(i.rsplit("_", 1)[1]) - n)), ""
        m = self.mapper.map(alfred_id)
        return m.thor_id, ("" if m.thor_id else f"unmapped id {alfred_id}: {m.reason}")


def _error_class(msg: str) -> str:
    """Group error messages: drop ids and numbers."""
    import re

    msg = re.sub(r"[A-Za-z]+\|[^\s:,'\"]+", "<id>", msg)
    msg = re.sub(r"\b[A-Za-z]+_[0-9a-f]{6,8}\b", "<name>", msg)
    msg = msg.split(". trace:")[0]
    return msg.strip()[:120]


def replay_task(task: AlfredTask, backend_factory: BackendFactory | None = None, backend: Any = None) -> ReplayResult:
    """Replay one trajectory's expert plan and check its goal (see module docstring)."""
    t0 = time.perf_counter()
    state = build_initial_state(task)
    emu = backend if backend is not None else (backend_factory or _default_backend)()
    env = ThorEnvLike(emu)
    res = ReplayResult(task.key, task.task_type, task.floor_plan, False)
    ev = env.reset(state.metadata)
    ev = env.step(teleport_action(task.scene.init_action))
    mapper = IdMapper(state.metadata)
    resolve = _Resolver(mapper)

    def fail(step: StepRecord | None, failure: str, reason: str) -> ReplayResult:
        if step is not None:
            res.steps.append(step)
        res.failure, res.reason = failure, reason
        res.id_mappings = mapper.report()
        res.seconds = time.perf_counter() - t0
        md = env.last_event.metadata
        checks = check_goals(task, md, env.tracker)
        res.alfred, res.state = checks["alfred"], checks["state"]
        return res

    interactions = [a for a in task.low_actions if not a.is_navigation]
    for i, a in enumerate(interactions):
        alfred_id = a.target_id
        tid, why = resolve(alfred_id or "", env.last_event.metadata)
        step = StepRecord(i, a.action, alfred_id, tid, False)
        if tid is None:
            step.error = why
            return fail(step, f"{a.action} {alfred_id}: {why}", "unmapped id: " + why.split(":")[-1].strip())
        ev = env.step("GoToObject", objectId=tid)
        if not ev.metadata["lastActionSuccess"]:
            step.error = f"GoToObject: {ev.metadata['errorMessage']}"
            return fail(step, f"GoToObject {tid}: {ev.metadata['errorMessage']}", "GoToObject: " + _error_class(ev.metadata["errorMessage"]))
        try:
            ev = env.interact(a.action, tid)
        except (AlfredActionError, RuntimeError, ValueError) as exc:
            step.error = f"{type(exc).__name__}: {exc}"
            return fail(step, f"{a.action} {tid}: {step.error}", f"{a.action}: {type(exc).__name__}: {_error_class(str(exc))}")
        if not ev.metadata["lastActionSuccess"]:
            step.error = ev.metadata["errorMessage"]
            return fail(step, f"{a.action} {tid}: {step.error}", f"{a.action}: {_error_class(step.error)}")
        step.success = True
        res.steps.append(step)

    checks = check_goals(task, env.last_event.metadata, env.tracker)
    res.alfred, res.state = checks["alfred"], checks["state"]
    res.goal_reached = res.alfred.satisfied
    if not res.goal_reached:
        res.failure = f"expert plan ran to the end but ALFRED's goal check gives {res.alfred.conditions_met}/{res.alfred.conditions_total}"
        res.reason = f"goal unmet ({task.task_type})"
    res.id_mappings = mapper.report()
    res.seconds = time.perf_counter() - t0
    return res


@dataclass
class ReplayReport:
    """All trajectories of a split."""

    split: str
    results: list[ReplayResult]
    seconds: float

    @property
    def summary(self) -> dict[str, Any]:
        n = len(self.results)
        ok = sum(r.goal_reached for r in self.results)
        state_ok = sum(bool(r.state and r.state.satisfied) for r in self.results)
        by_type: dict[str, list[int]] = {}
        for r in self.results:
            by_type.setdefault(r.task_type, [0, 0])
            by_type[r.task_type][0] += int(r.goal_reached)
            by_type[r.task_type][1] += 1
        gc = [r.alfred.fraction for r in self.results if r.alfred]
        return {
            "split": self.split,
            "trajectories": n,
            "goal_reached": ok,
            "rate": round(ok / n, 4) if n else 0.0,
            "state_goal_reached": state_ok,
            "state_rate": round(state_ok / n, 4) if n else 0.0,
            "goal_condition_rate": round(sum(gc) / len(gc), 4) if gc else 0.0,
            "by_task_type": {k: {"goal_reached": v[0], "trajectories": v[1]} for k, v in sorted(by_type.items())},
            "failure_reasons": dict(Counter(r.reason for r in self.results if not r.goal_reached).most_common()),
            "seconds": round(self.seconds, 2),
        }

    @property
    def failures(self) -> list[dict[str, Any]]:
        return [
            {"task": r.task, "task_type": r.task_type, "scene": r.scene, "reason": r.reason, "failure": r.failure}
            for r in self.results
            if not r.goal_reached
        ]

    def to_dict(self, with_results: bool = False) -> dict[str, Any]:
        d: dict[str, Any] = {"summary": self.summary, "failures": self.failures}
        if with_results:
            d["results"] = [r.to_dict() for r in self.results]
        return d


def replay_tasks(
    tasks: Sequence[AlfredTask] | Iterable[AlfredTask],
    split: str = "valid_seen",
    backend_factory: BackendFactory | None = None,
    progress: Callable[[int, int, ReplayResult], None] | None = None,
) -> ReplayReport:
    """Replay many trajectories (one fresh backend each) and collect the report."""
    tasks = list(tasks)
    t0 = time.perf_counter()
    results: list[ReplayResult] = []
    for i, t in enumerate(tasks):
        try:
            r = replay_task(t, backend_factory)
        except Exception as exc:  # a crash is a finding, reported per trajectory
            r = ReplayResult(t.key, t.task_type, t.floor_plan, False, failure=f"{type(exc).__name__}: {exc}", reason=f"crash: {type(exc).__name__}")
        results.append(r)
        if progress:
            progress(i + 1, len(tasks), r)
    return ReplayReport(split, results, time.perf_counter() - t0)


def format_report(report: ReplayReport) -> str:
    """The readable report: the figure, per-type rates, grouped reasons, every failure."""
    s = report.summary
    lines = [
        f"ALFRED expert replay on {s['split']}: {s['goal_reached']}/{s['trajectories']} trajectories reach the goal "
        f"({100 * s['rate']:.1f}%, ALFRED's check); state-based check {s['state_goal_reached']}/{s['trajectories']} "
        f"({100 * s['state_rate']:.1f}%); {s['seconds']:.1f} s",
        "",
        "by task type:",
    ]
    for k, v in s["by_task_type"].items():
        lines.append(f"  {k:<36} {v['goal_reached']:>3}/{v['trajectories']:<3}")
    if report.failures:
        lines += ["", "failure reasons:"]
        for reason, n in s["failure_reasons"].items():
            lines.append(f"  {n:>3}  {reason}")
        lines += ["", "failures:"]
        for f in report.failures:
            lines.append(f"  {f['task']}\n      {f['failure']}")
    return "\n".join(lines)
