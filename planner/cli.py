"""The ``sdt`` command line: one entry point that wires each package's subcommands.

Each package owns its subcommands and registers them here, so the dependency
direction stays ontology → sdt_kg → planner → sim:

* ``sdt_kg.cli``   — ``sdt query``, ``sdt check``, ``sdt onto validate|export|import``
* ``sim.cli``      — ``sdt replay``
* ``planner.plan_cli`` — ``sdt plan``
* ``planner.pddl_cli`` — ``sdt onto export --format pddl`` (a format added to sdt_kg's ``onto export``)
* ``planner.eval_cli`` — ``sdt eval``
* ``planner.serve_cli`` — ``sdt serve``
* ``planner.fidelity`` — ``sdt fidelity``
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
from dataclasses import dataclass
from typing import Any, Callable, NoReturn, Sequence

# Each module exposes register(subparsers, context: CliContext) -> None.
_SUBCOMMAND_MODULES: tuple[str, ...] = (
    "sdt_kg.cli",
    "sim.cli",
    "planner.plan_cli",
    "planner.pddl_cli",
    "planner.eval_cli",
    "planner.serve_cli",
    "planner.fidelity",
)


@dataclass(frozen=True)
class CliContext:
    """What the top-level CLI hands to each package's subcommands (keeps sdt_kg free of sim imports)."""

    scene_loader: Callable[[str], dict[str, Any]]  # scene name -> ai2thor-style metadata dict
    scene_names: Callable[[], list[str]]


def default_context() -> CliContext:
    from sim.scenes import list_scenes, load_scene_metadata

    return CliContext(scene_loader=load_scene_metadata, scene_names=list_scenes)


class OneLineParser(argparse.ArgumentParser):
    """argparse with a one-line usage error (exit 2); ``--help`` still prints the full usage."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Return the ``sdt`` argument parser with every available subcommand."""
    parser = OneLineParser(
        prog="sdt",
        description="Semantic Digital Twin planner for AI2-THOR: query, check, plan, evaluate, serve.",
        epilog="Errors print one line and exit 2; add --debug (anywhere on the line) or set SDT_DEBUG=1 "
               "for the traceback.",
    )
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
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


def one_line(exc: BaseException) -> str:
    """An exception as one line: its message with newlines folded, the class named where the message alone is unclear."""
    text = str(exc.args[0]) if isinstance(exc, KeyError) and len(exc.args) == 1 else str(exc)
    text = " | ".join(line.strip() for line in text.splitlines() if line.strip())
    if isinstance(exc, OSError) and exc.filename is not None:  # "out/x.json: Permission denied"
        what = exc.filename2 if exc.filename2 is not None else exc.filename  # a rename's target is the user's path
        return f"{what}: {exc.strerror or text}"
    if isinstance(exc, (ValueError, KeyError, LookupError, OSError)) or type(exc).__module__.split(".")[0] in (
            "sdt_kg", "planner", "sim"):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _split_debug(argv: Sequence[str]) -> tuple[list[str], bool]:
    # --debug is accepted anywhere on the line, so it can be appended to a failing command as is
    rest = [a for a in argv if a != "--debug"]
    return rest, len(rest) != len(argv) or os.environ.get("SDT_DEBUG", "") not in ("", "0")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``sdt`` CLI and return its exit code (2 with a one-line message on any error)."""
    argv, debug = _split_debug(sys.argv[1:] if argv is None else list(argv))
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("sdt: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI's contract: one line and exit 2, the trace only with --debug
        if debug:
            raise
        print(f"sdt {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
