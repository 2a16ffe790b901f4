"""Exceptions of sdt_kg: every message names what was wrong and, where possible, close valid matches."""
from __future__ import annotations

import difflib
from typing import Iterable


class SDTError(Exception):
    """Base class of sdt_kg errors."""


class SDTQueryError(SDTError):
    """A SPARQL query could not be parsed or evaluated; carries the parser's message."""

    def __init__(self, query: str, message: str) -> None:
        self.query = query
        self.message = message
        first = " ".join(query.split())[:160]
        super().__init__(f"SPARQL error: {message}\n  in query: {first}")


class QueryTimeout(SDTQueryError):
    """A query ran past its time limit and was stopped (its connection closed, its worker freed)."""


class RemoteStoreError(SDTError):
    """A SPARQL server did not answer, or answered something that is not a complete result."""


class UnknownNameError(SDTError, KeyError):
    """An unknown object id, type, action or other name; lists close matches."""

    def __init__(self, kind: str, name: str, candidates: Iterable[str] = (), extra: str = "") -> None:
        self.kind = kind
        self.name = name
        cands = sorted(set(candidates))
        self.close_matches = close_matches(name, cands)
        hint = f" Did you mean: {', '.join(self.close_matches)}?" if self.close_matches else ""
        super().__init__(f"unknown {kind} {name!r}{extra}.{hint}")

    def __str__(self) -> str:  # KeyError would repr() the message
        return self.args[0]


class EditRefused(SDTError):
    """An ontology edit failed validation; the files were left untouched."""

    def __init__(self, message: str, report: str = "") -> None:
        self.report = report
        super().__init__(message + (f"\n{report}" if report else ""))


class InconsistentOntologyError(SDTError):
    """The reasoner found the ontology inconsistent or with unsatisfiable classes."""


def close_matches(name: str, candidates: Iterable[str], n: int = 5) -> list[str]:
    """Close matches of ``name`` among ``candidates``: difflib plus case-insensitive prefix/containment hits."""
    cands = list(candidates)
    low = name.lower()
    out = [c for c in cands if c.lower() == low]
    out += difflib.get_close_matches(name, cands, n=n, cutoff=0.6)
    lowmap: dict[str, str] = {}
    for c in cands:
        lowmap.setdefault(c.lower(), c)
    out += [lowmap[c] for c in difflib.get_close_matches(low, list(lowmap), n=n, cutoff=0.6)]
    if len(low) >= 3:
        out += [c for c in cands if c.lower().startswith(low) or (len(low) >= 4 and low in c.lower())]
    seen: list[str] = []
    for c in out:
        if c not in seen:
            seen.append(c)
    return seen[:n]
