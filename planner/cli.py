"""The ``sdt`` command line: one entry point that wires each package's subcommands.

Each package owns its subcommands and registers them here, so the dependency
direction stays ontology → sdt_kg → planner → sim:

* ``sdt_kg.cli``   — ``sdt query``, ``sdt check``, ``sdt onto validate|export|import``
* ``sim.cli``      — ``sdt replay``
* ``planner.plan_cli`` — ``sdt plan``
* ``planner.eval_cli`` — ``sdt eval``
* ``planner.serve_cli`` — ``sdt serve``
"""
from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass
from typing import Any, Callable, Sequence

# Each module exposes register(subparsers, context: CliContext) -> None.
_SUBCOMMAND_MODULES: tuple[str, ...] = (
    "sdt_kg.cli",
    "sim.cli",
    "planner.plan_cli",
    "planner.eval_cli",
    "planner.serve_cli",
)


@dataclass(frozen=True)
class CliContext:
    """What the top-level CLI hands to each package's subcommands (keeps sdt_kg free of sim imports)."""

    scene_loader: Callable[[str], dict[str, Any]]  # scene name -> ai2thor-style metadata dict
    scene_names: Callable[[], list[str]]


def default_context() -> CliContext:
    from sim.scenes import list_scenes, load_scene_metadata

    return CliContext(scene_loader=load_scene_metadata, scene_names=list_scenes)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``sdt`` argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="sdt",
        description="Semantic Digital Twin planner for AI2-THOR: query, check, plan, evaluate, serve.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    context = default_context()
    for name in _SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:  # a real missing dependency inside the module
                raise
            continue
        module.register(sub, context)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``sdt`` CLI and return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
