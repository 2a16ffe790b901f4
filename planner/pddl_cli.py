"""``sdt onto export --format pddl``: the SDT's planning task for one scene and goal, as PDDL files.

The ``onto export`` subcommand belongs to ``sdt_kg``; sdt_kg never imports the planner, so the planner
adds the format here (``sdt_kg.cli.add_export_format``)::

    sdt onto export --format pddl --alfred pick_heat_then_place_in_recep-Apple-None-DiningTable-26/trial_T20190907_060234_011675 -o out/heat
    sdt onto export --format pddl --scene FloorPlan1 --goal '{"object_type": "Apple", "states": ["Cold"], "destination_type": "CounterTop"}' -o out/cold-apple
    fast-downward.py --alias lama-first out/heat/domain.pddl out/heat/problem.pddl --translate-options --invariant-generation-max-candidates 0
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

PDDL_HELP = (
    "pddl (the planner's format): the ground planning task of one scene and goal, as -o DIR/domain.pddl and "
    "DIR/problem.pddl. Give --alfred TASK_KEY (its scene, its oracle goal, ALFRED's rules), or --scene S with --goal "
    "GOAL, GOAL being the goal language's JSON, inline or @FILE: "
    "'{\"object_type\": \"Apple\", \"states\": [\"Cold\"], \"destination_type\": \"CounterTop\"}' or "
    "'{\"objects\": {\"o\": \"Apple\", \"r\": \"Fridge\"}, \"conditions\": [{\"kind\": \"in\", \"object\": \"o\", "
    "\"receptacle\": \"r\"}]}' (kinds: state, in, held, near). "
    "The task is ground (0-ary predicates, one action per action and objects). For Fast Downward on these files add "
    "--translate-options --invariant-generation-max-candidates 0 (invariant synthesis is slow on ground tasks). "
    "Exit 0 written, 1 the SDT cannot state the goal in this scene or no plan can reach it, 2 bad input."
)


def register(subparsers: Any, context: Any) -> None:
    try:
        from sdt_kg.cli import add_export_format
    except ImportError:  # an sdt_kg without export formats from other packages
        return

    def configure(parser: argparse.ArgumentParser) -> None:
        g = parser.add_argument_group("--format pddl", PDDL_HELP)
        g.add_argument("--scene", help="FloorPlan name whose ABox is the initial state (with --goal)")
        g.add_argument("--goal", help="goal language JSON, inline or @FILE (with --scene)")
        g.add_argument("--alfred", metavar="TASK_KEY", help="ALFRED task key <task>/<trial> (or a unique prefix)")

    add_export_format("pddl", lambda args: export_pddl(args, context), configure)


def _fail(msg: object, code: int = 2) -> int:
    print(f"sdt onto export: error: {msg}", file=sys.stderr)
    return code


def _read_goal(text: str) -> Any:
    from planner.goal.language import Goal, GoalError

    if text.startswith("@"):
        text = Path(text[1:]).read_text()
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GoalError(f"--goal is not JSON ({exc.msg} at char {exc.pos}); expected the goal language's JSON, "
                        "e.g. '{\"object_type\": \"Apple\", \"states\": [\"Cold\"], \"destination_type\": \"CounterTop\"}'") from None
    return Goal.from_dict(data)


def export_pddl(args: argparse.Namespace, context: Any) -> int:
    """Write ``domain.pddl`` and ``problem.pddl`` for the task ``args`` name (see :data:`PDDL_HELP`)."""
    from planner.goal.language import GoalError
    from planner.model.compile import UnstateableGoal

    if args.output is None:
        return _fail("--format pddl needs -o DIR (the folder for domain.pddl and problem.pddl)")
    if bool(args.alfred) == bool(args.goal or args.scene):
        return _fail("--format pddl needs either --alfred TASK_KEY, or --scene S with --goal GOAL")
    if not args.alfred and not (args.goal and args.scene):
        return _fail("--format pddl needs both --scene S and --goal GOAL (or --alfred TASK_KEY)")
    try:
        task, name = _task(args, context)
    except UnstateableGoal as exc:
        return _fail(exc, 1)
    except (GoalError, LookupError, ValueError, FileNotFoundError) as exc:
        return _fail(exc)
    from planner.model.search import SearchFailed
    from planner.model.up import write_pddl

    try:
        domain, problem = write_pddl(task, args.output, name)
    except SearchFailed as exc:  # nothing to hand a planner: say so rather than write an unsolvable problem
        return _fail(exc, 1)
    print(f"wrote {domain.resolve()} and {problem.resolve()} ({len(task.actions)} ground actions, "
          f"{len(task.ids)} objects)", file=sys.stderr)
    return 0


def _task(args: argparse.Namespace, context: Any) -> tuple[Any, str]:
    from sdt_kg import SDT
    from sdt_kg.conditions import policies_of

    from planner.knowledge import Knowledge
    from planner.model.compile import compile_task

    goal = None if args.alfred else _read_goal(args.goal)  # bad input fails before the ontology loads
    sdt = SDT.load(ontology_dir=args.dir) if args.dir else SDT.load()
    if args.alfred:
        from planner.goal.oracle import goal_from_pddl
        from sim.alfred.initial_state import build_initial_state
        from sim.alfred.tasks import find_task

        t = find_task(args.alfred)
        knowledge = Knowledge.of(sdt)
        sdt.load_scene(build_initial_state(t).metadata)
        goal = goal_from_pddl(t.pddl_params, t.task_type, knowledge)
        policies = policies_of(sdt.actions, "alfred")  # ALFRED's task layer, as `sdt plan --alfred` plans
        produced = frozenset(s for s in goal.states if not knowledge.transforms(s))  # ALFRED's reading of the states
        return compile_task(sdt, goal, policies=policies, produced=produced), f"{t.task_type}_{t.scene.floor_plan}"
    sdt.load_scene(context.scene_loader(args.scene))
    return compile_task(sdt, goal), f"{args.scene}"
