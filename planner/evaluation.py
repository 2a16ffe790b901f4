"""Evaluation: run suites of ALFRED tasks through :func:`planner.solve` and aggregate the paper's metrics.

The suites are the paper's 14 Table 1 tasks (``paper-table1``), the 345 clean/heat/cool
instructions of ALFRED valid_seen (``valid_seen-chc``) or any ALFRED ``json_2.1.0``
directory (a path). Each instruction runs once per setup of the paper's ablation
(``planner``: triplets only; ``resolver``: + failure resolver; ``replanner``: + failure
resolver and replanner) and, for the proposer-noise study, once per noise level P.
Noise is **emulated proposer error** (:class:`planner.proposers.noisy.NoisyProposer`), never an
LLM result; every record and aggregate built on it says so.

Results are a JSON-able dict (schema: docs/RESULTS_SCHEMA.md) with ``config``, ``summary``
and ``tasks``. They are deterministic for a given seed, whatever ``workers`` is: episodes are
seeded by the configuration only and sorted back into job order.

>>> cfg = EvalConfig(suite="paper-table1", setups=("replanner",), limit=1)
>>> [j.setup for j in build_jobs(cfg, load_suite(cfg))]
['replanner']
"""
from __future__ import annotations

import contextlib
import gc
import json
import math
import multiprocessing
import os
import platform
import statistics
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

NOISE_LABEL = "emulated proposer error"  # the only name noise results ever carry (never "LLM")
SUITES: tuple[str, ...] = ("paper-table1", "valid_seen-chc", "valid_seen")
SETUPS: tuple[str, ...] = ("planner", "resolver", "replanner")  # the paper's ablation, in order
SETUP_LABELS: dict[str, str] = {
    "planner": "Planner (triplets only)",
    "resolver": "+ Failure Resolver",
    "replanner": "+ Failure Resolver + Re-planner",
}
GOAL_MODES: tuple[str, ...] = ("nl", "oracle")
DEFAULT_TYPES: tuple[str, ...] = ("clean", "heat", "cool")  # the paper's task types
SCHEMA_VERSION = "1.0"
# Keys holding measured durations; stripped to compare two runs (determinism is modulo these).
TIMING_KEYS: frozenset[str] = frozenset({"wall_time", "timings", "elapsed_s", "wall_time_median", "wall_time_total",
                                         "stage_time_median", "started_at"})

SolveFn = Callable[..., Any]


class EvalError(ValueError):
    """A bad evaluation option (unknown suite, type, setup, fault, goal mode or noise level)."""


# ---------------------------------------------------------------------------- options


@dataclass(frozen=True)
class EvalConfig:
    """Every option of one evaluation run (recorded verbatim in the results' ``config``)."""

    suite: str = "paper-table1"
    types: tuple[str, ...] = DEFAULT_TYPES
    goal: str = "nl"
    faults: str = "none"
    seed: int = 0
    proposer: str = "symbolic"
    setups: tuple[str, ...] = SETUPS
    noise: tuple[float, ...] = ()
    workers: int = 1
    limit: int | None = None
    max_resolver_iterations: int = 4
    max_replans: int = 3
    steps: bool = True  # --goal nl also reads ALFRED's step-by-step high_descs
    reader: str = "offline"  # --goal nl: the registered goal reader (planner.goal.readers)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["types"], d["setups"], d["noise"] = list(self.types), list(self.setups), list(self.noise)
        return d


def _split(spec: str | Iterable[str]) -> list[str]:
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    return [s.strip() for s in items if s and s.strip()]


def parse_types(spec: str | Iterable[str]) -> tuple[str, ...]:
    """``"clean,heat,cool"`` (short or full ALFRED names, or ``all``) → validated short names."""
    from sim.alfred.tasks import TASK_TYPE_SHORT

    full_to_short = {v: k for k, v in TASK_TYPE_SHORT.items()}
    items = _split(spec)
    if items == ["all"]:
        return tuple(TASK_TYPE_SHORT)
    out: list[str] = []
    for t in items:
        short = t if t in TASK_TYPE_SHORT else full_to_short.get(t)
        if short is None:
            raise EvalError(f"unknown task type {t!r}: choose from {', '.join(TASK_TYPE_SHORT)} (or all)")
        if short not in out:
            out.append(short)
    if not out:
        raise EvalError("--types is empty: give e.g. clean,heat,cool")
    return tuple(out)


def parse_setups(spec: str | Iterable[str]) -> tuple[str, ...]:
    """``"planner,replanner"`` → validated setups in the paper's order (planner < resolver < replanner)."""
    items = _split(spec)
    bad = [s for s in items if s not in SETUPS]
    if bad:
        raise EvalError(f"unknown setup(s) {', '.join(map(repr, bad))}: choose from {', '.join(SETUPS)}")
    if not items:
        raise EvalError(f"--setups is empty: choose from {', '.join(SETUPS)}")
    return tuple(s for s in SETUPS if s in items)


def parse_noise(spec: str | Iterable[float] | None) -> tuple[float, ...]:
    """``"0.1"`` or ``"0,0.1,0.2"`` → sorted distinct probabilities in [0, 1]."""
    if spec is None or spec == "":
        return ()
    raw = _split(spec) if isinstance(spec, str) else list(spec)
    out: set[float] = set()
    for r in raw:
        try:
            p = float(r)
        except (TypeError, ValueError):
            raise EvalError(f"--noise {r!r} is not a number: give a probability P in [0, 1] or a list 0,0.1,0.2") from None
        if not 0.0 <= p <= 1.0 or math.isnan(p):
            raise EvalError(f"--noise {p} is outside [0, 1]")
        out.add(round(p, 6))
    return tuple(sorted(out))


def parse_fault_spec(spec: str) -> str:
    """Validate ``none|paper|all|<list>`` (ValueError naming the valid faults) and normalise it."""
    from sim.faults import parse_faults

    s = (spec or "none").strip()
    if s in ("none", "paper", "all"):
        return s
    try:
        return ",".join(parse_faults(s)) or "none"
    except ValueError as exc:
        raise EvalError(str(exc)) from None


def check_suite(suite: str) -> str:
    """A known suite name or an existing path; EvalError naming the choices otherwise."""
    if suite in SUITES or Path(suite).exists():
        return suite
    raise EvalError(f"unknown suite {suite!r}: choose {', '.join(SUITES)} or a path to an ALFRED json_2.1.0 "
                    f"split directory (no such path: {suite})")


def make_config(**kw: Any) -> EvalConfig:
    """An :class:`EvalConfig` from raw option values (strings as on the CLI), validated."""
    cfg: dict[str, Any] = {}
    if "suite" in kw:
        cfg["suite"] = check_suite(str(kw["suite"]))
    if kw.get("types") is not None:
        cfg["types"] = parse_types(kw["types"])
    if kw.get("goal") is not None:
        if kw["goal"] not in GOAL_MODES:
            raise EvalError(f"unknown goal mode {kw['goal']!r}: choose nl or oracle")
        cfg["goal"] = kw["goal"]
    if kw.get("faults") is not None:
        cfg["faults"] = parse_fault_spec(kw["faults"])
    if kw.get("setups") is not None:
        cfg["setups"] = parse_setups(kw["setups"])
    if kw.get("noise") is not None:
        cfg["noise"] = parse_noise(kw["noise"])
    for name in ("seed", "workers", "limit", "max_resolver_iterations", "max_replans"):
        if kw.get(name) is not None:
            try:
                cfg[name] = int(kw[name])
            except (TypeError, ValueError):
                raise EvalError(f"--{name.replace('_', '-')} must be an integer, got {kw[name]!r}") from None
    for name in ("max_resolver_iterations", "max_replans"):
        if cfg.get(name) is not None and cfg[name] < 0:
            raise EvalError(f"--{name.replace('_', '-')} must be 0 or more, got {cfg[name]}")
    if kw.get("proposer") is not None:
        from planner.proposers import proposer_names

        if str(kw["proposer"]) not in proposer_names():
            raise EvalError(f"unknown proposer {kw['proposer']!r}: choose one of {', '.join(proposer_names())}")
        cfg["proposer"] = str(kw["proposer"])
    if kw.get("steps") is not None:
        cfg["steps"] = bool(kw["steps"])
    if kw.get("reader") is not None:
        from planner.goal.readers import require_reader

        try:
            cfg["reader"] = require_reader(str(kw["reader"]))
        except ValueError as exc:
            raise EvalError(str(exc)) from None
    if cfg.get("workers", 1) < 1:
        raise EvalError("--workers must be at least 1")
    if cfg.get("limit") is not None and cfg["limit"] < 1:
        raise EvalError("--limit must be at least 1")
    return EvalConfig(**cfg)


# ---------------------------------------------------------------------------- suites and jobs


def load_suite(config: EvalConfig) -> list[Any]:
    """The instructions (``sim.alfred.AlfredInstruction``) of a suite, filtered by type, cut to ``limit``."""
    from sim.alfred.tasks import (TASK_TYPE_SHORT, iter_alfred_dir, iter_chc_instances, iter_instructions, iter_paper_tasks,
                                  load_compact_valid_seen)

    wanted = {TASK_TYPE_SHORT[t] for t in config.types}
    if config.suite == "paper-table1":
        items = [i for i in iter_paper_tasks() if i.task.task_type in wanted]
    elif config.suite == "valid_seen-chc":
        items = list(iter_chc_instances(config.types))
    elif config.suite == "valid_seen":  # all 251 vendored trajectories, every annotation
        items = list(iter_instructions(load_compact_valid_seen(), config.types))
    else:  # a real ALFRED directory: every annotation of every trajectory of the wanted types
        items = list(iter_instructions(iter_alfred_dir(config.suite), config.types))
    if not items:
        raise EvalError(f"suite {config.suite!r} has no instructions of types {', '.join(config.types)}")
    return items[: config.limit] if config.limit else items


@dataclass(frozen=True)
class Job:
    """One episode to run: an instruction of the suite under one setup and one noise level."""

    index: int
    item: int  # index into the suite's instruction list
    setup: str
    noise: float  # 0.0: the proposer as is; > 0: wrapped in NoisyProposer (emulated proposer error)


def noise_levels(config: EvalConfig) -> tuple[float, ...]:
    """The levels run: always the clean baseline 0.0, plus every requested P (a curve needs its origin)."""
    return tuple(sorted({0.0, *config.noise}))


def build_jobs(config: EvalConfig, items: Sequence[Any]) -> list[Job]:
    """Jobs in a fixed order (noise level, setup, instruction): the order of ``tasks`` in the results."""
    jobs: list[Job] = []
    for p in noise_levels(config):
        for setup in config.setups:
            for i in range(len(items)):
                jobs.append(Job(len(jobs), i, setup, p))
    return jobs


# ---------------------------------------------------------------------------- one episode


def make_proposer(config: EvalConfig, noise: float) -> Any:
    """A fresh proposer per episode (its usage counts belong to that episode), noise-wrapped when P > 0."""
    from planner.proposers import get_proposer

    inner = get_proposer(config.proposer)
    if noise <= 0:
        return inner
    from planner.proposers.noisy import NoisyProposer

    return NoisyProposer(inner, p=noise, seed=config.seed)


def _oracle_goal(item: Any) -> dict[str, Any] | None:
    """The ALFRED pddl_params goal in the planner's terms, to name goal-parse misses."""
    try:
        from planner.goal import goal_from_pddl
        from planner.knowledge import Knowledge
        from planner.solver import default_sdt

        return goal_from_pddl(item.task.pddl_params, item.task.task_type, Knowledge.of(default_sdt())).to_dict()
    except AttributeError:  # an item without an ALFRED task (a test fake): group by the episode's own data
        return None


def failure_reason(ep: Mapping[str, Any], oracle: Mapping[str, Any] | None, success: bool) -> tuple[str | None, str]:
    """(group, detail) of why an episode failed; (None, "") on success. Groups are coarse, for counting."""
    if success:
        return None, ""
    if ep.get("error"):
        return "proposer error", str(ep["error"])[:200]
    goal = ep.get("goal")
    if oracle is not None:
        from planner.goal import compare_goals
        from planner.types import Goal

        diffs = compare_goals(Goal.from_dict(goal) if goal else None, Goal.from_dict(dict(oracle)))
        if diffs:
            kind = diffs[0].split(" ")[0]  # "object X≠Y" → "object"; "missing state ..." → "missing"
            names = {"object": "wrong object type", "missing": "missing state", "extra": "extra state",
                     "destination": "wrong destination", "no": "no goal"}
            return f"goal parse: {names.get(kind, kind)}", "; ".join(diffs)
    pg = ep.get("planner_goal") or {}
    failures = ep.get("failures") or []
    unresolved = [f for f in failures if not f.get("resolved")]
    if pg.get("satisfied"):
        return "planner's goal met, ALFRED's check not", "; ".join((ep.get("checks", {}).get("state", {}) or {}).get("details", []))[:200]
    if unresolved:
        f = unresolved[0]
        return f"unresolved execution failure: {f.get('kind', 'other')}", str(f.get("error", ""))[:200]
    steps = ep.get("steps") or []
    failed_exec = [s for s in steps if s.get("executed") and s.get("success") is False]
    if failed_exec:
        from planner.resolver import classify

        s = failed_exec[0]
        return f"execution failure (no resolver): {classify(str(s.get('error', '')))}", str(s.get("error", ""))[:200]
    if any(str(s.get("error", "")).startswith("grounding") for s in steps):
        s = next(s for s in steps if str(s.get("error", "")).startswith("grounding"))
        return "grounding failed", str(s.get("error", ""))[:200]
    if any(s.get("validated") is False for s in steps):
        s = next(s for s in steps if s.get("validated") is False)
        return "gate rejection not repaired", str(s.get("explanation", ""))[:200]
    unmet = ", ".join(pg.get("unmet") or [])
    return "goal unmet at end of plan", unmet[:200]


def _check(ep: Mapping[str, Any], name: str) -> tuple[bool, float]:
    c = (ep.get("checks") or {}).get(name) or {}
    total = int(c.get("conditions_total") or 0)
    return bool(c.get("satisfied")), (int(c.get("conditions_met") or 0) / total if total else 0.0)


def episode_metrics(ep: Mapping[str, Any]) -> dict[str, Any]:
    """The per-task numbers the tables print, read from an Episode dict."""
    ok_a, gc_a = _check(ep, "alfred")
    ok_s, gc_s = _check(ep, "state")
    if not (ep.get("checks") or {}).get("alfred"):  # a non-ALFRED episode: its own success/fraction
        ok_a, gc_a = bool(ep.get("success")), float(ep.get("goal_condition_rate") or 0.0)
    failures = ep.get("failures") or []
    ipf = ep.get("iterations_per_failure")
    if ipf is None:
        ipf = [int(f.get("iterations", 0)) for f in failures]
    usage = ep.get("usage") or {}
    return {
        "success": ok_a,  # ALFRED's own goal check (the paper's "Success")
        "goal_condition_rate": gc_a,
        "state_success": ok_s,  # the world-state check (exact types, real states, real containment)
        "state_goal_condition_rate": gc_s,
        "no_failures": int(ep.get("no_failures", len(failures))),
        "iterations_per_failure": list(ipf),
        "resolved_failures": sum(1 for f in failures if f.get("resolved")),
        "replanner_iterations": int(ep.get("replanner_iterations", len(ep.get("replans") or []))),
        "gate_rejections": int(ep.get("rejections", 0)),
        "gate_checks": int(ep.get("gate_checks", 0)),
        "repairs": int(ep.get("repairs", 0)),
        "sim_steps": int(ep.get("sim_steps", 0)),
        "llm_calls": int(usage.get("calls", 0)),
        "input_tokens": int(usage.get("input_tokens", 0)),
        "output_tokens": int(usage.get("output_tokens", 0)),
        "wall_time": float(ep.get("wall_time", 0.0)),
    }


def _paper_numbers(item: Any) -> dict[str, Any] | None:
    """The paper's Table 1 numbers for this instruction (from paper_table1_tasks.json), unprefixed."""
    paper = getattr(item, "paper", None)
    if not paper:
        return None
    out = {k.removeprefix("paper_"): v for k, v in paper.items()}
    out["source"] = "paper Table 1 (reported, not measured here)"
    return out


def run_job(config: EvalConfig, item: Any, job: Job, solve_fn: SolveFn | None = None) -> dict[str, Any]:
    """Run one episode and return its record (``tasks[i]`` of the results)."""
    if solve_fn is None:
        from planner.solver import solve as solve_fn
    proposer = make_proposer(config, job.noise)
    t0 = time.perf_counter()
    try:
        collected: dict[str, float] = {}
        with collection_deferred(collected):
            ep_obj = solve_fn(item, proposer=proposer, faults=config.faults, setup=job.setup, goal=config.goal,
                              seed=config.seed, max_resolver_iterations=config.max_resolver_iterations,
                              max_replans=config.max_replans, steps=config.steps,
                              # the default reader is solve()'s own: a solve_fn that predates the option still runs
                              **({"reader": config.reader} if config.reader != EvalConfig.reader else {}))
        ep = ep_obj.to_dict() if hasattr(ep_obj, "to_dict") else dict(ep_obj)
        if "wall_time" in ep:  # the episode's garbage, collected after it, is still the episode's time
            ep["wall_time"] = float(ep["wall_time"]) + collected.get("seconds", 0.0)
        crash = ""
    except Exception as exc:  # one broken episode must not lose the others' results; it counts as failed
        ep = {"error": f"{type(exc).__name__}: {exc}", "wall_time": time.perf_counter() - t0}
        crash = ep["error"]
    ep = json.loads(json.dumps(ep, default=str))  # plain JSON types, identical in every process
    metrics = episode_metrics(ep)
    reason, detail = failure_reason(ep, _oracle_goal(item) if not crash else None, metrics["success"])
    if crash:
        reason, detail = "episode crashed", crash[:200]
    ann = item.annotation
    noisy = job.noise > 0
    return {
        "index": job.index,
        "setup": job.setup,
        "noise": job.noise,
        "proposer_error": NOISE_LABEL if noisy else None,
        "key": item.key,
        "task": item.task.key,
        "repeat_idx": item.repeat_idx,
        "paper_task_id": getattr(item, "paper_task_id", None),
        "task_type": item.task.task_type,
        "floor_plan": item.task.floor_plan,
        "annotation": {"repeat_idx": ann.repeat_idx, "task_desc": ann.task_desc, "high_descs": list(ann.high_descs)},
        "instruction": item.instruction,
        "faults_requested": config.faults,
        "faults": ep.get("faults") or [],
        "metrics": metrics,
        "failure_reason": reason,
        "failure_detail": detail,
        "paper": _paper_numbers(item),
        "noise_changes": [c.to_dict() for c in getattr(proposer, "changes", [])] if noisy else None,
        "episode": ep,
    }


# ---------------------------------------------------------------------------- workers

_WORKER: dict[str, Any] = {}
EPISODE_GC_THRESHOLD = 1_000_000  # net allocations before a young collection inside an episode (see collection_deferred)
#: gc.set_threshold in an evaluation process (see _preload): the episode threshold between episodes too, so that the
#: collector runs inside an episode or after one (and is counted there), never unseen between two
EVAL_GC_THRESHOLDS = (EPISODE_GC_THRESHOLD, 10, 50)
EPISODES_PER_COLLECTION = 8  # young generations collected after every 8th episode (see collection_deferred)
_COLLECTION = {"episodes": 0}  # episodes run since the last collection after one, in this process


@contextlib.contextmanager
def collection_deferred(timing: dict[str, float] | None = None) -> Iterator[None]:
    """Run the block (an episode) with no young collection inside it, and collect after every few such blocks.

    An episode's objects die with it (refcounting frees them: the runner and the emulator hold no reference
    cycles, so an episode leaves no cyclic garbage behind), but each collection scans every object still alive
    that it has not scanned before: a 10,000-allocation threshold gave some 16 young and one or two older
    collections per 14 paper episodes, about 7 % of their median and 20 % of their p95; one collection after
    every episode still cost 2-5 ms of it, to scan the scene and caches the next episode replaces. The young
    generations are collected after every :data:`EPISODES_PER_COLLECTION`-th block, and in a block whose
    allocations pass :data:`EPISODE_GC_THRESHOLD`; a process that turned collection off keeps it off.
    ``timing["seconds"]`` gets the time the collection afterwards took (:func:`run_job` adds it to the
    episode's). Evaluation processes keep the episode threshold between episodes too (:data:`EVAL_GC_THRESHOLDS`).
    """
    old = gc.get_threshold()
    if not gc.isenabled() or old[0] == 0:
        yield
        return
    gc.set_threshold(max(old[0], EPISODE_GC_THRESHOLD), *old[1:])
    try:
        yield
    finally:
        _COLLECTION["episodes"] += 1
        if _COLLECTION["episodes"] >= EPISODES_PER_COLLECTION:
            _COLLECTION["episodes"] = 0
            t0 = time.perf_counter()
            gc.collect(1)
            if timing is not None:
                timing["seconds"] = time.perf_counter() - t0
        gc.set_threshold(*old)


def _preload() -> None:
    """What every episode needs once per process: the SDT (a snapshot load), its parsed action templates and
    TBox index, the goal reader's lexicon and vendored files, the modules an episode imports, and the resolver's
    networkx."""
    import sdt_kg.action_graph  # noqa: F401 - imports networkx (~0.5 s), else paid at a worker's first failure
    import planner.goal.validate  # noqa: F401 - what an episode imports on first use, else paid by the first episode
    import planner.model.planner  # noqa: F401
    import planner.model.search  # noqa: F401
    import planner.proposers.symbolic  # noqa: F401
    import sim.goals  # noqa: F401
    from planner.goal.readers import offline
    from planner.goal.reader import Lexicon
    from planner.knowledge import Knowledge
    from planner.model.compile import warm_up
    from planner.solver import default_sdt, settle_heap

    sdt = default_sdt()
    warm_up(sdt)
    knowledge = Knowledge.of(sdt)
    knowledge.rules()
    knowledge.state_semantics()
    Lexicon.of(knowledge)
    offline.warm_up()  # the goal reader's vendored files (each JSON file read once), not the first episode's
    settle_heap()
    # an episode allocates a few hundred thousand short-lived objects: with the default threshold (700) the
    # collector ran some 60 times an episode, a fifth of its time; episodes keep no garbage between them
    gc.set_threshold(*EVAL_GC_THRESHOLDS)
    _COLLECTION["episodes"] = 0


def _worker_init(config: EvalConfig, items: Sequence[Any], solve_fn: SolveFn | None, preload: bool) -> None:
    _WORKER.update(config=config, items=items, solve_fn=solve_fn)
    if preload:  # spawn start: load the SDT once per worker, not per episode
        _preload()


def _worker_run(jobs: Sequence[Job]) -> list[dict[str, Any]]:
    return [run_job(_WORKER["config"], _WORKER["items"][job.item], job, _WORKER["solve_fn"]) for job in jobs]


def _batches(items: Sequence[Any], jobs: Sequence[Job]) -> list[list[Job]]:
    """Consecutive jobs of one trajectory (its annotations) in one batch: one worker then reuses the
    trajectory's ground actions instead of each worker grounding it again."""
    out: list[list[Job]] = []
    last = None
    for job in jobs:
        task = getattr(items[job.item], "task", None)
        key = (getattr(task, "key", None) or id(items[job.item]), job.setup, job.noise)
        if out and key == last and len(out[-1]) < 8:
            out[-1].append(job)
        else:
            out.append([job])
        last = key
    return out


def run_jobs(config: EvalConfig, items: Sequence[Any], jobs: Sequence[Job], solve_fn: SolveFn | None = None,
             progress: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run every job, in ``config.workers`` processes when > 1; records come back in job order."""
    records: list[dict[str, Any] | None] = [None] * len(jobs)
    if config.workers <= 1 or len(jobs) <= 1:
        if solve_fn is None:  # the once-per-process load is not the first episode's time
            try:
                _preload()
            except Exception:  # noqa: BLE001 - a load that fails is reported by each episode, as without the preload
                pass
        for job in jobs:
            records[job.index] = rec = run_job(config, items[job.item], job, solve_fn)
            if progress:
                progress(rec)
        return [r for r in records if r is not None]
    fork = "fork" in multiprocessing.get_all_start_methods() and sys.platform.startswith("linux")
    if fork and solve_fn is None:  # load the SDT here once; forked workers share it copy-on-write
        _preload()
    ctx = multiprocessing.get_context("fork" if fork else "spawn")
    with ProcessPoolExecutor(max_workers=config.workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(config, list(items), solve_fn, not fork and solve_fn is None)) as pool:
        futures = [pool.submit(_worker_run, batch) for batch in _batches(items, jobs)]
        for fut in as_completed(futures):
            for rec in fut.result():
                records[rec["index"]] = rec
                if progress:
                    progress(rec)
    return [r for r in records if r is not None]


# ---------------------------------------------------------------------------- aggregation


def _median(xs: Sequence[float]) -> float:
    return float(statistics.median(xs)) if xs else 0.0


def aggregate(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success and goal-condition rates by both goal checks, and the paper's counts, over some episodes."""
    n = len(records)
    m = [r["metrics"] for r in records]
    ok = sum(1 for x in m if x["success"])
    ok_s = sum(1 for x in m if x["state_success"])
    ipf = [i for x in m for i in x["iterations_per_failure"]]
    stages: dict[str, list[float]] = {}
    for r in records:
        for k, v in ((r.get("episode") or {}).get("timings") or {}).items():
            stages.setdefault(k, []).append(float(v))
    reasons = Counter(r["failure_reason"] for r in records if r.get("failure_reason"))
    return {
        "tasks": n,
        "succeeded": ok,
        "success_rate": ok / n if n else 0.0,
        "goal_condition_rate": sum(x["goal_condition_rate"] for x in m) / n if n else 0.0,
        "state_check": {
            "succeeded": ok_s,
            "success_rate": ok_s / n if n else 0.0,
            "goal_condition_rate": sum(x["state_goal_condition_rate"] for x in m) / n if n else 0.0,
        },
        "failures": sum(x["no_failures"] for x in m),
        "resolved_failures": sum(x["resolved_failures"] for x in m),
        "mean_iterations_per_failure": sum(ipf) / len(ipf) if ipf else 0.0,
        "replanner_iterations": sum(x["replanner_iterations"] for x in m),
        "gate_rejections": sum(x["gate_rejections"] for x in m),
        "llm_calls": sum(x["llm_calls"] for x in m),
        "input_tokens": sum(x["input_tokens"] for x in m),
        "output_tokens": sum(x["output_tokens"] for x in m),
        "wall_time_median": _median([x["wall_time"] for x in m]),
        "wall_time_total": sum(x["wall_time"] for x in m),
        "stage_time_median": {k: _median(v) for k, v in sorted(stages.items())},
        "failure_reasons": dict(sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))),
    }


def _paper_aggregate(records: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """The paper's own Table 1 totals for the instructions run (read from the data, labelled as reported)."""
    seen: dict[str, Mapping[str, Any]] = {}
    for r in records:
        if r.get("paper"):
            seen.setdefault(r["key"], r["paper"])
    if not seen:
        return None
    rows = list(seen.values())
    ok = sum(1 for p in rows if p.get("success"))
    return {
        "source": "paper Table 1 (reported, not measured here)",
        "tasks": len(rows),
        "succeeded": ok,
        "success_rate": ok / len(rows),
        "failures": sum(int(p.get("no_failure", 0)) for p in rows),
        "replanner_iterations": sum(int(p.get("replanner_iteration", 0)) for p in rows),
    }


def summarize(config: EvalConfig, records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``summary``: the primary (most complete) setup's rates at top level, each setup under ``setups``,
    the ablation deltas, the noise study (labelled emulated proposer error) and the paper's totals."""
    clean = [r for r in records if r["noise"] == 0.0]
    setups = {s: aggregate([r for r in clean if r["setup"] == s]) for s in config.setups}
    primary = config.setups[-1]
    top = setups[primary]
    ablation = []
    prev: float | None = None
    for s in config.setups:
        a = setups[s]
        ablation.append({"setup": s, "label": SETUP_LABELS[s], "success_rate": a["success_rate"],
                         "goal_condition_rate": a["goal_condition_rate"],
                         "state_success_rate": a["state_check"]["success_rate"],
                         "delta_success_rate": None if prev is None else a["success_rate"] - prev})
        prev = a["success_rate"]
    summary: dict[str, Any] = {
        "tasks": top["tasks"],
        "episodes": len(records),
        "primary_setup": primary,
        "succeeded": top["succeeded"],
        "success_rate": top["success_rate"],
        "goal_condition_rate": top["goal_condition_rate"],
        "state_check": top["state_check"],
        "setups": setups,
        "ablation": ablation,
        "noise_study": None,
        "paper": _paper_aggregate(clean),
        "by_type": {t: aggregate([r for r in clean if r["setup"] == primary and r.get("task_type") == t])
                    for t in sorted({r.get("task_type") for r in clean if r.get("task_type")})},
    }
    if config.noise:
        levels = noise_levels(config)
        summary["noise_study"] = {
            "label": NOISE_LABEL,
            "note": "P is the per-triplet probability with which NoisyProposer drops, swaps or corrupts a "
                    "triplet of the offline proposer; an emulation of an imperfect LLM, not an LLM result",
            "levels": list(levels),
            "by_level": {f"{p:g}": {s: aggregate([r for r in records if r["noise"] == p and r["setup"] == s])
                                    for s in config.setups} for p in levels},
        }
    return summary


def versions() -> dict[str, str]:
    """Versions that can change results: Python, this package, and the libraries on the path."""
    out = {"python": platform.python_version()}
    from importlib import metadata

    for pkg in ("sdt-planner", "rdflib", "pyoxigraph", "owlready2", "networkx", "anthropic", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def evaluate(config: EvalConfig, solve_fn: SolveFn | None = None,
             progress: Callable[[int, dict[str, Any] | None], None] | None = None) -> dict[str, Any]:
    """Run a whole evaluation and return the results dict (docs/RESULTS_SCHEMA.md).

    ``progress(total, record)`` is called once with ``record=None`` before the first episode,
    then after each episode.
    """
    t0 = time.perf_counter()
    items = load_suite(config)
    jobs = build_jobs(config, items)
    if progress:
        progress(len(jobs), None)
    records = run_jobs(config, items, jobs, solve_fn, (lambda r: progress(len(jobs), r)) if progress else None)
    cfg = config.to_dict()
    cfg["noise_levels_run"] = list(noise_levels(config))
    cfg["noise_label"] = NOISE_LABEL if config.noise else None
    cfg["versions"] = versions()
    return {
        "schema_version": SCHEMA_VERSION,
        "config": cfg,
        "summary": summarize(config, records),
        "tasks": records,
        "run": {"elapsed_s": time.perf_counter() - t0, "cpu_count": os.cpu_count()},
    }


def without_timings(obj: Any) -> Any:
    """A copy without measured durations (and the worker count): what must be equal across runs."""
    if isinstance(obj, dict):
        return {k: without_timings(v) for k, v in obj.items() if k not in TIMING_KEYS and k not in ("run", "workers")}
    if isinstance(obj, list):
        return [without_timings(v) for v in obj]
    return obj


def write_json(results: Mapping[str, Any], path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(results, indent=1, default=str) + "\n", encoding="utf-8")
    return p


# ---------------------------------------------------------------------------- the figure


def figure_run_label(cfg: Mapping[str, Any], tasks: int | None = None) -> str:
    """What every figure's title says about its run: suite, goal mode, faults and proposer."""
    n = f", {tasks} tasks" if tasks is not None else ""
    return f"suite {cfg['suite']}{n}, goal {cfg['goal']}, faults {cfg['faults']}, proposer {cfg['proposer']}"


def plot_results(results: Mapping[str, Any], path: str | Path) -> Path:
    """The paper's ablation figure (task success and goal-condition rate per setup) and, with a noise
    study, success against P for each setup, labelled emulated proposer error."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display on a server or in CI
    import matplotlib.pyplot as plt

    summary = results["summary"]
    cfg = results["config"]
    setups = [a["setup"] for a in summary["ablation"]]
    noise = summary.get("noise_study")
    ncols = 2 if noise else 1
    fig, axes = plt.subplots(1, ncols, figsize=(6.4 * ncols, 4.6), squeeze=False)
    ax = axes[0][0]
    x = list(range(len(setups)))
    w = 0.38
    task_sr = [100 * summary["setups"][s]["success_rate"] for s in setups]
    gc = [100 * summary["setups"][s]["goal_condition_rate"] for s in setups]
    b1 = ax.bar([i - w / 2 for i in x], gc, w, label="goal-condition (subgoal) rate", color="#7aa6c2")
    b2 = ax.bar([i + w / 2 for i in x], task_sr, w, label="task success", color="#2f5d7c")
    for bars in (b1, b2):
        for b in bars:
            ax.annotate(f"{b.get_height():.0f}%", (b.get_x() + b.get_width() / 2, b.get_height()),
                        ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, [SETUP_LABELS[s].replace(" + ", "\n+ ") for s in setups], fontsize=8)
    ax.set_ylim(0, 110)
    ax.set_ylabel("% of episodes (ALFRED goal check)")
    n = summary["tasks"]
    run_label = figure_run_label(cfg, n)
    ax.set_title(f"Task success with and without Failure Resolver and Re-planner\n{run_label}", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    if noise:
        ax2 = axes[0][1]
        levels = noise["levels"]
        for s in setups:
            ys = [100 * noise["by_level"][f"{p:g}"][s]["success_rate"] for p in levels]
            ax2.plot(levels, ys, marker="o", label=SETUP_LABELS[s])
        ax2.set_xlabel(f"P: probability of {NOISE_LABEL} per triplet")
        ax2.set_ylabel("task success (%)")
        ax2.set_ylim(-5, 105)
        ax2.set_title(f"Task success vs {NOISE_LABEL} (NoisyProposer emulation; not an LLM result)\n{run_label}",
                      fontsize=9)
        ax2.legend(fontsize=8)
        ax2.grid(alpha=0.3)
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p


__all__ = [
    "DEFAULT_TYPES", "EvalConfig", "EvalError", "GOAL_MODES", "Job", "NOISE_LABEL", "SETUPS", "SETUP_LABELS", "SUITES",
    "aggregate", "build_jobs", "check_suite", "episode_metrics", "evaluate", "failure_reason", "load_suite",
    "make_config", "make_proposer", "noise_levels", "parse_fault_spec", "parse_noise", "parse_setups", "parse_types",
    "plot_results", "run_job", "run_jobs", "summarize", "versions", "without_timings", "write_json",
]
