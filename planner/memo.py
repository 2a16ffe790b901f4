"""Bounded process-wide memories of work an episode may ask again (a grounding, a search, an initial state).

>>> seen: dict = {}
>>> for k in "abc":
...     remember(seen, k, k.upper(), entries=2)
'A'
'B'
'C'
>>> seen
{'b': 'B', 'c': 'C'}
"""
from __future__ import annotations

from typing import Any, TypeVar

V = TypeVar("V")


def remember(memory: dict[Any, Any], key: Any, value: V, entries: int) -> V:
    """Keep ``value`` under ``key`` as the newest of at most ``entries`` (the oldest goes first); return it."""
    if entries <= 0:
        return value
    memory.pop(key, None)  # an entry made again is the newest
    while len(memory) >= entries:
        del memory[next(iter(memory))]
    memory[key] = value
    return value
