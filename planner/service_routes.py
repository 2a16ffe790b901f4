"""``POST /plan``: the planner behind the SDT service (added by ``sdt serve``).

The route runs :func:`planner.solver.solve` in the embedded emulator. Planning uses its own
SDT (same ontology directory and reasoner as the served one, an embedded store holding
only the episode), because the planner reads the whole default graph of its SDT and must
not see the served scenes. One plan runs at a time; queries keep being answered meanwhile.
"""
from __future__ import annotations

import json
import threading
from typing import Any

from fastapi import APIRouter, Request
from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = ["PlanRequest", "PlanResponse", "plan_router"]


class PlanRequest(BaseModel):
    """One task: free text on a scene, an ALFRED task, or one of the paper's Table-1 tasks."""

    instruction: str | None = Field(None, description="natural-language task (needs scene)",
                                    examples=["Put a chilled bottle of wine on the table"])
    scene: str | None = Field(None, description="FloorPlan for a free-text task", examples=["FloorPlan17"])
    paper_task: int | None = Field(None, ge=1, description="the paper's Table-1 task number (1-14)")
    alfred_task: str | None = Field(None, description="ALFRED valid_seen task key <task>/<trial> or trial id")
    repeat_idx: int = Field(0, ge=0, description="annotation index of an ALFRED task")
    proposer: str = Field("symbolic", description="symbolic | scripted | claude (needs a key) | noisy:P[:NAME] "
                                                  "(the CLI's --proposer syntax, planner.proposers.parse_proposer_spec)")
    faults: str | list[str] | None = Field(None, description="fault names, a comma list, 'paper' or null")
    setup: str = Field("replanner", description="planner | resolver | replanner (the paper's ablation)")
    goal: str = Field("nl", description="nl (parse the instruction) | oracle (ALFRED pddl_params)")
    reader: str | None = Field(None, description="the goal reader for goal nl: offline | offline-open | claude | a registered "
                                                 "name; null reads an ALFRED task with offline and an instruction with offline-open")
    seed: int = 0
    max_steps: int = Field(120, ge=1, le=1000)

    @field_validator("instruction")
    @classmethod
    def _not_blank(cls, v: str | None) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("the instruction is empty; say what the robot should do")
        if v is not None and len(v) > 2000:
            raise ValueError("the instruction is longer than 2000 characters")
        return v

    @field_validator("scene")
    @classmethod
    def _scene_name(cls, v: str | None) -> str | None:
        if v is not None and not v.replace("_", "").replace("-", "").isalnum():
            raise ValueError("a scene name is letters, digits, '_' or '-' (e.g. FloorPlan17)")
        return v


class PlanResponse(BaseModel):
    """The Episode JSON (``docs/RESULTS_SCHEMA.md``); the main fields are listed, the rest pass through."""

    model_config = ConfigDict(extra="allow")

    instruction: str | None = None
    scene: str | None = None
    success: bool
    goal_condition_rate: float
    proposed: list[list[Any]] = []
    steps: list[dict[str, Any]] = []
    failures: list[dict[str, Any]] = []
    replans: list[dict[str, Any]] = []
    gate_checks: int = 0
    sim_steps: int = 0
    no_failures: int = 0
    iterations_per_failure: list[int] = []
    replanner_iterations: int = 0
    wall_time: float = 0.0
    error: str = ""


def _task(req: PlanRequest) -> tuple[Any, dict[str, Any]]:
    """The solve() task argument and keyword arguments for a request (ValueError/KeyError on bad names)."""
    from planner.episode import SETUPS

    if req.setup not in SETUPS:
        raise ValueError(f"unknown setup {req.setup!r}: use one of {', '.join(SETUPS)}")
    if req.goal not in ("nl", "oracle"):
        raise ValueError(f"unknown goal mode {req.goal!r}: use nl or oracle")
    if req.reader is not None:
        from planner.goal.readers import require_reader

        require_reader(req.reader)
    given = [x for x in (req.instruction, req.paper_task, req.alfred_task) if x is not None]
    if len(given) != 1:
        raise ValueError("give exactly one of 'instruction' (with 'scene'), 'paper_task' or 'alfred_task'")
    if req.paper_task is not None:
        from sim.alfred.tasks import iter_paper_tasks

        tasks = {t.paper_task_id: t for t in iter_paper_tasks()}
        if req.paper_task not in tasks:
            raise KeyError(f"unknown paper task {req.paper_task}: the paper's Table 1 has tasks {min(tasks)}-{max(tasks)}")
        return tasks[req.paper_task], {}
    if req.alfred_task is not None:
        from sim.alfred.tasks import AlfredInstruction, find_task

        t = find_task(req.alfred_task)
        t.annotation(req.repeat_idx)  # IndexError names the valid range
        return AlfredInstruction(t, req.repeat_idx), {}
    if not req.scene:
        raise ValueError("a free-text 'instruction' needs a 'scene' (e.g. FloorPlan17)")
    from sim.scenes import normalize_scene_name

    return req.instruction, {"scene": normalize_scene_name(req.scene)}


def plan_router(context: Any = None) -> APIRouter:
    """The ``/plan`` route (``context`` is the CLI context; the scenes come from the vendored data)."""
    router = APIRouter(tags=["planner"])
    lock = threading.Lock()  # the emulator and the planning SDT serve one episode at a time
    cache: dict[str, Any] = {}

    def planning_sdt(served: Any) -> Any:
        if "sdt" not in cache:
            from sdt_kg import SDT

            cache["sdt"] = SDT.load(backend="oxigraph", reasoner=served.reasoner, ontology_dir=served.ontology_dir)
        return cache["sdt"]

    @router.post("/plan", summary="Run the planner on a task and return its Episode JSON", response_model=PlanResponse)
    def plan(req: PlanRequest, request: Request) -> dict[str, Any]:
        from sdt_kg.errors import SDTError
        from sdt_kg.service import ServiceError

        try:
            from planner.solver import solve  # the function (the package attribute may be the module)
            from planner.proposers import get_proposer
            from planner.proposers.base import ProposerError
        except ImportError as exc:  # a partial install without the planner's dependencies
            raise ServiceError(501, f"planning is not available in this installation: {exc}") from exc
        try:
            task, kwargs = _task(req)
            proposer = get_proposer(req.proposer, seed=req.seed)  # noisy:P[:NAME] is seeded like the CLI's
        except ProposerError as exc:  # e.g. an LLM proposer without its API key
            raise ServiceError(422, f"proposer {req.proposer!r} is not usable here: {exc}") from exc
        except (ValueError, KeyError, IndexError) as exc:
            raise ServiceError(422, str(exc).strip("'\"")) from exc
        with lock:
            try:
                ep = solve(task, proposer=proposer, faults=req.faults, setup=req.setup, goal=req.goal, seed=req.seed,
                           sdt=planning_sdt(request.app.state.sdt), max_steps=req.max_steps, ann=req.repeat_idx,
                           reader=req.reader, **kwargs)
            except (ValueError, KeyError) as exc:  # e.g. an unknown fault name
                raise ServiceError(422, str(exc).strip("'\"")) from exc
            except ProposerError as exc:
                raise ServiceError(422, f"proposer {req.proposer!r} failed: {exc}") from exc
            except SDTError:
                raise
        return json.loads(ep.to_json())

    return router
