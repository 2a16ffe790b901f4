"""Proposers by name (UPF-style factory): ``get_proposer("symbolic")``, ``"claude"``, ``"scripted"``.

Each entry is ``(module, class)``, imported only when asked for, so the offline path never
imports the anthropic SDK.

>>> get_proposer("symbolic").name
'symbolic'
>>> sorted(proposer_names())
['claude', 'scripted', 'symbolic']
"""
from __future__ import annotations

import difflib
import importlib
from typing import Any

from planner.proposers.base import Proposer, ProposerError

PROPOSERS: dict[str, tuple[str, str]] = {
    "symbolic": ("planner.proposers.symbolic", "SymbolicProposer"),
    "claude": ("planner.proposers.claude", "ClaudeProposer"),
    "scripted": ("planner.proposers.scripted", "ScriptedProposer"),
}


def register_proposer(name: str, module: str, cls: str) -> None:
    """Make a user proposer available by name."""
    PROPOSERS[name] = (module, cls)


def proposer_names() -> list[str]:
    return list(PROPOSERS)


def get_proposer(spec: "str | Proposer", **kwargs: Any) -> Proposer:
    """A proposer instance from a name (or the instance itself)."""
    if isinstance(spec, Proposer):
        return spec
    if spec not in PROPOSERS:
        close = difflib.get_close_matches(str(spec), PROPOSERS, n=3)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ValueError(f"unknown proposer {spec!r}: known are {', '.join(PROPOSERS)}.{hint}")
    module, cls = PROPOSERS[spec]
    return getattr(importlib.import_module(module), cls)(**kwargs)


__all__ = ["Proposer", "ProposerError", "get_proposer", "proposer_names", "register_proposer", "PROPOSERS"]
