"""``planner.solve``: one task on one backend, returning an :class:`~planner.episode.Episode`.

The function lives here, in ``planner.solver``; the package exports it as ``planner.solve``.

>>> from planner import solve
>>> ep = solve("Put a chilled bottle of wine on the table", scene="FloorPlan17")
>>> ep.success, ep.goal["states"], ep.goal["destination_type"]
(True, ['Cold'], 'DiningTable')
>>> ep.executed_rejected()  # nothing C_a refused ever reached the simulator
[]
"""
from __future__ import annotations

import dataclasses
import functools
import gc
import time
from typing import Any, Iterable, Mapping

from planner.episode import Episode, EpisodeRunner
from planner.goal import goal_from_pddl
from planner.memo import remember
from planner.knowledge import Knowledge, scene_from_metadata
from planner.proposers import get_proposer
from planner.proposers.base import Proposer

EPISODE_GRAPH = "episode"


@functools.lru_cache(maxsize=4)
def default_sdt(backend: str = "oxigraph", reasoner: str = "hermit") -> Any:
    """The SDT shared by the episodes of a process (TBox and closure are loaded once)."""
    from sdt_kg import SDT

    sdt = SDT.load(backend=backend, reasoner=reasoner)
    settle_heap()
    return sdt


def settle_heap() -> None:
    """Move what is alive now (the SDT, parsed templates, caches) out of the garbage collector's scans.

    Every full collection walks all tracked objects, the SDT's ~90,000 among them, though they live as
    long as the process; forked workers also keep those pages shared instead of touching them.
    """
    gc.collect()
    gc.freeze()


def _is_alfred(task: Any) -> bool:
    return hasattr(task, "task") and hasattr(task, "repeat_idx") and hasattr(task.task, "pddl_params")


def _fault_names(faults: Any, task: Any) -> list[str]:
    from sim.faults import paper_faults, parse_faults

    if faults is None or faults == "none":
        return []
    if faults == "paper":
        pid = getattr(task, "paper_task_id", None)
        return paper_faults(pid) if pid else []
    return parse_faults(faults)


_INITIAL_STATES: dict[int, tuple[Any, Any]] = {}  # id(ALFRED task) → (the task, its initial state as built)
INITIAL_STATE_ENTRIES = 4


def initial_state(task: Any, *, copy: bool = True) -> Any:
    """``build_initial_state(task)``, rebuilt once for the episodes of one trajectory (its annotations, the dry
    run before its episode); each call gets its own copy (a copy is about a tenth of a build).

    ``copy=False`` returns the remembered state itself, for a caller that only reads it (hands its metadata
    to a backend's ``reset``, which copies what it keeps, as ``Controller.reset`` does).
    """
    from sim.alfred.initial_state import build_initial_state
    from sim.scenes import json_copy

    hit = _INITIAL_STATES.get(id(task))
    if hit is None or hit[0] is not task:  # the entry holds the task, so its id is its own
        hit = remember(_INITIAL_STATES, id(task), (task, build_initial_state(task)), INITIAL_STATE_ENTRIES)
    built = hit[1]
    if not copy:
        return built
    return dataclasses.replace(built, metadata=json_copy(built.metadata), agent_pose=json_copy(built.agent_pose),
                               **{f.name: list(getattr(built, f.name)) for f in dataclasses.fields(built)
                                  if isinstance(getattr(built, f.name), list)})


_DESTINATION_FAULTS = {"recep_small", "recep_full"}


def _planned_destination(runner: EpisodeRunner, destination_type: str | None) -> str | None:
    """The receptacle of ``destination_type`` that the offline planner's first plan, fault-free, last puts something into.

    ``runner`` stands on the fault-free scene; its plan is made and nothing is executed (a plan's search is
    remembered, so the episode that follows, from an equal state, is served the same one).
    """
    if not destination_type:
        return None
    from planner.proposers.base import ProposerError
    from planner.grounding import GroundingError

    try:
        triplets = runner.first_plan()
    except ProposerError:
        return None
    scene = runner.scene()
    for t in reversed(triplets):
        if not t.target:
            continue
        try:
            target = runner.grounder.resolve(t.target, t.action, "target", scene)
        except GroundingError:
            continue
        if destination_type in (target.split("|", 1)[0], target.rsplit("|", 1)[-1]):  # Sink|…|SinkBasin
            return target
    return None


def solve(task: Any, backend: Any = None, proposer: str | Proposer = "symbolic", faults: str | Iterable[str] | None = None,
          max_resolver_iterations: int = 4, max_replans: int = 3, setup: str = "replanner", *, scene: str | Mapping[str, Any] | None = None,
          goal: str = "nl", seed: int = 0, sdt: Any = None, ann: int | None = None, examples: list[dict[str, Any]] | None = None,
          max_steps: int = 120, fault_context: Any = None, steps: bool = True, reader: Any = None) -> Episode:
    """Solve a task and return its Episode.

    ``task``: a natural-language instruction (then ``scene`` names the FloorPlan or gives a
    metadata dict), an ALFRED instruction (``sim.alfred.AlfredInstruction``), or an ALFRED task
    (``AlfredTask``, with ``ann`` the annotation index). ``goal="oracle"`` gives the proposer the
    ALFRED ``pddl_params`` goal; ``steps`` lets the goal reader use an ALFRED annotation's step-by-step
    descriptions too. ``reader``: the goal reader for ``goal="nl"`` (a registered name or an instance, see
    :mod:`planner.goal.readers`); None reads an ALFRED task's words with ``offline`` (ALFRED's annotators wrote
    them) and a free-text instruction with ``offline-open`` (a user's words, read as the SDT's labels say). ``faults``: names, a comma list, ``"paper"`` (the preset of a
    paper task) or None. ``setup``: ``planner`` (triplets only), ``resolver`` (+ failure
    resolver) or ``replanner`` (+ failure resolver and replanner).
    """
    from sim.emulator import Emulator
    from sim.faults import FaultContext, apply_faults
    from sdt_kg.conditions import policies_of

    t0 = time.perf_counter()
    sdt = sdt if sdt is not None else default_sdt()
    knowledge = Knowledge.of(sdt)
    prop = get_proposer(proposer)
    emu = backend if backend is not None else Emulator()
    alfred = None
    if not _is_alfred(task) and hasattr(task, "pddl_params"):  # an AlfredTask plus an annotation index
        from sim.alfred.tasks import AlfredInstruction

        task = AlfredInstruction(task, int(ann or 0))
    if _is_alfred(task):
        from sim.alfred.initial_state import teleport_action
        from sim.goals import ThorEnvLike

        alfred = task
        instruction = task.instruction
        sdt.policies = policies_of(getattr(sdt, "actions", {}), "alfred")  # ALFRED's task layer adds its rules (the knife for SliceObject)
        state = initial_state(task.task, copy=False)  # read only: reset copies the metadata it keeps
        env = ThorEnvLike(emu)
        env.reset(state.metadata)
        env.step(teleport_action(task.task.scene.init_action))
        fctx = FaultContext.from_task(task.task)
        scene_name = task.task.floor_plan
        key = task.key
        oracle = goal_from_pddl(task.task.pddl_params, task.task.task_type, knowledge) if goal == "oracle" else None
    else:
        instruction = str(task)
        sdt.policies = frozenset()  # the raw 5.x world: no task-layer policies
        if scene is None:
            raise ValueError("a natural-language task needs scene= (e.g. 'FloorPlan17' or a metadata dict)")
        env = emu
        env.reset(scene)
        scene_name = scene if isinstance(scene, str) else str(scene.get("sceneName", "scene"))
        key = instruction
        oracle = None
        fctx = None
    if reader is None:  # whose words: ALFRED's annotators', or a user's
        reader = "offline" if alfred is not None else "offline-open"
    ep = Episode(key, instruction, scene_name, prop.name, setup)
    if alfred is not None and getattr(alfred, "paper", None):
        ep.paper = dict(alfred.paper)
    names = _fault_names(faults, alfred)
    steps_told = list(getattr(alfred.annotation, "high_descs", ()) or ()) if alfred is not None and steps else ()

    def runner_for(episode: Episode, proposer_: Proposer) -> EpisodeRunner:
        return EpisodeRunner(sdt, env, proposer_, instruction, setup=setup, oracle_goal=oracle,
                             max_resolver_iterations=max_resolver_iterations, max_replans=max_replans,
                             examples=examples, max_steps=max_steps, episode=episode,
                             produced_states="goal" if alfred is not None else None, steps=steps_told, reader=reader)

    if fault_context is not None:  # aim the faults at given instances (e.g. the drawer a test expects)
        fctx = fault_context
    elif fctx is not None and set(names) & _DESTINATION_FAULTS:
        # the paper's small drawer is the one the robot reaches for: aim the fault at the receptacle the offline
        # planner's fault-free plan puts the object in (ALFRED's own choice may differ)
        sdt.load_scene(env.last_event.metadata, graph=EPISODE_GRAPH)
        chosen = _planned_destination(runner_for(Episode(key, instruction, scene_name, "symbolic", setup),
                                                 get_proposer("symbolic")), fctx.destination_type)
        if chosen:
            fctx = dataclasses.replace(fctx, destination_ids=[chosen])
    if not names or fctx is None:  # with faults aimed already, the scene is built once, after them
        sdt.load_scene(env.last_event.metadata, graph=EPISODE_GRAPH)
    if names:
        if fctx is None:  # free text: aim the faults at the parsed goal's objects
            from planner.goal import parse_goal
            from planner.knowledge import SceneState

            g = parse_goal(instruction, knowledge, SceneState.read(sdt).goal_scene(), reader=reader).goal
            fctx = FaultContext(target_type=g.object_type if g else None, destination_type=g.destination_type if g else None)
        records = apply_faults(emu, names, fctx, seed=seed)
        ep.faults = [r.to_dict() for r in records]
        env.step("Pass")
        sdt.load_scene(env.last_event.metadata, graph=EPISODE_GRAPH)
    runner = runner_for(ep, prop)
    runner.run()
    md = env.last_event.metadata
    if alfred is not None:
        from sim.goals import check_goals

        checks = check_goals(alfred.task, md, env.tracker)
        ep.checks = {k: v.to_dict() for k, v in checks.items()}
        ep.success = checks["alfred"].satisfied
        ep.goal_condition_rate = checks["alfred"].fraction
    elif runner.goal is not None:
        from planner.goal.check import check_goal_state

        st = check_goal_state(runner.goal, scene_from_metadata(md), knowledge)
        ep.checks = {"state": {"check": "state", "satisfied": st.satisfied, "conditions_met": len(st.met),
                               "conditions_total": len(st.met) + len(st.unmet), "details": st.met + st.unmet}}
        ep.success = st.satisfied
        ep.goal_condition_rate = st.fraction
    ep.wall_time = time.perf_counter() - t0
    return ep
