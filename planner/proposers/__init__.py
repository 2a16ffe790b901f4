"""Proposers by name (UPF-style factory): ``get_proposer("symbolic")``, ``"claude"``, ``"scripted"``.

Each entry is ``(module, class)``, imported only when asked for, so the offline path never
imports the anthropic SDK.

>>> get_proposer("symbolic").name
'symbolic'
>>> sorted(proposer_names())
['claude', 'scripted', 'symbolic']

One spec syntax, shared by the CLI (``--proposer``) and the service (``POST /plan``):
``NAME`` or ``noisy:P[:NAME]`` (NAME wrapped in a seeded NoisyProposer, emulated proposer error):

>>> parse_proposer_spec("noisy:0.2")
ProposerSpec(name='symbolic', noise=0.2)
>>> get_proposer("noisy:0.1:symbolic").name
'noisy'
"""
from __future__ import annotations

import difflib
import importlib
import os
from dataclasses import dataclass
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


# Environment a proposer needs, checked before its module is imported (the SDK import is slow).
PROPOSER_ENV: dict[str, str] = {"claude": "ANTHROPIC_API_KEY"}
NOISY_PREFIX = "noisy"


def proposer_names() -> list[str]:
    return list(PROPOSERS)


@dataclass(frozen=True)
class ProposerSpec:
    """A parsed ``--proposer`` / ``/plan`` spec: a registered name, optionally wrapped in noise P > 0."""

    name: str
    noise: float = 0.0


def parse_proposer_spec(spec: str) -> ProposerSpec:
    """``NAME`` or ``noisy:P[:NAME]`` (NAME defaults to symbolic) -> ProposerSpec; ValueError naming the syntax."""
    text = str(spec).strip()
    syntax = f"use one of {', '.join(PROPOSERS)}, or {NOISY_PREFIX}:P[:NAME] with P in [0, 1]"
    if text.split(":", 1)[0] != NOISY_PREFIX:
        if text not in PROPOSERS:
            close = difflib.get_close_matches(text, list(PROPOSERS) + [NOISY_PREFIX], n=3)
            hint = f" Did you mean {', '.join(close)}?" if close else ""
            raise ValueError(f"unknown proposer {text!r}: {syntax}.{hint}")
        return ProposerSpec(text)
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise ValueError(f"malformed proposer spec {text!r}: {syntax} (e.g. noisy:0.2 or noisy:0.2:claude)")
    try:
        p = float(parts[1])
    except ValueError:
        raise ValueError(f"malformed proposer spec {text!r}: P={parts[1]!r} is not a number; {syntax}") from None
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"proposer spec {text!r}: P={p:g} is outside [0, 1]")
    inner = parts[2] if len(parts) == 3 else "symbolic"
    if inner not in PROPOSERS:
        raise ValueError(f"proposer spec {text!r}: unknown inner proposer {inner!r}; use one of {', '.join(PROPOSERS)}")
    return ProposerSpec(inner, p)


def check_proposer_env(name: str, **kwargs: Any) -> None:
    """ProposerError if ``name`` needs an environment variable that is unset (without importing its module)."""
    env = PROPOSER_ENV.get(parse_proposer_spec(name).name)
    if env and not (kwargs.get("api_key") or kwargs.get("client") or os.environ.get(env)):
        raise ProposerError(f"{env} is not set: the {parse_proposer_spec(name).name} proposer needs an Anthropic API "
                            f"key. Export {env}=..., or run offline with --proposer symbolic.")


def get_proposer(spec: "str | Proposer", *, seed: int = 0, **kwargs: Any) -> Proposer:
    """A proposer instance from a spec (``NAME`` or ``noisy:P[:NAME]``, see parse_proposer_spec) or the instance itself."""
    if isinstance(spec, Proposer):
        return spec
    parsed = parse_proposer_spec(spec)
    check_proposer_env(parsed.name, **kwargs)
    module, cls = PROPOSERS[parsed.name]
    inner = getattr(importlib.import_module(module), cls)(**kwargs)
    if parsed.noise <= 0 and str(spec).split(":", 1)[0] != NOISY_PREFIX:
        return inner
    from planner.proposers.noisy import NoisyProposer

    return NoisyProposer(inner, p=parsed.noise, seed=seed)


__all__ = ["PROPOSERS", "Proposer", "ProposerError", "ProposerSpec", "check_proposer_env", "get_proposer",
           "parse_proposer_spec", "proposer_names", "register_proposer"]
