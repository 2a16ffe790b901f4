"""Goal readers by name, behind one interface: ``read(instruction, knowledge, scene_types, steps) -> GoalParse``.

* ``offline`` (default): :class:`planner.goal.readers.offline.OfflineReader`, the SDT's labels and rules, with
  ALFRED's train annotations as the prior on what a text means (ALFRED's tasks, its annotators' words).
* ``offline-open``: the same reader with no ALFRED task prior (``prior="open"``): a user's own goal, read as the
  SDT's words say ("the salt shaker", "in the toaster", "a cold slice of tomato in a bowl"). An episode reads a
  free-text instruction with it, and an ALFRED task with ``offline``.
* ``claude``: :class:`planner.goal.readers.claude.ClaudeGoalReader`, Claude through forced tool use.
* your own: ``register_reader("mine", "my.module", "MyReader")`` or pass an instance.

Whatever a reader returns is validated by :func:`planner.goal.validate.validate_goal` in
:func:`planner.goal.reader.parse_goal` before any planner sees it.

``scene_types`` is a set of SDT class names; in an episode it is a
:class:`planner.goal.scene.SceneTypes`, which also says which receptacle types each type's
instances stand in (``scene_types.held_in("Knife")``). A reader that only needs the types can
treat it as a plain set.

>>> sorted(reader_names())
['claude', 'offline', 'offline-open']
>>> get_reader().name
'offline'
"""
from __future__ import annotations

import difflib
import importlib
from typing import Any, Iterable, Protocol, Sequence, runtime_checkable

DEFAULT_READER = "offline"
READERS: dict[str, tuple[str, str]] = {
    "offline": ("planner.goal.readers.offline", "OfflineReader"),
    "claude": ("planner.goal.readers.claude", "ClaudeGoalReader"),
    "offline-open": ("planner.goal.readers.offline", "OpenOfflineReader"),
}
_INSTANCES: dict[str, Any] = {}


@runtime_checkable
class GoalReader(Protocol):
    """What a goal reader provides."""

    name: str

    def read(self, instruction: str, knowledge: Any, scene_types: Iterable[str] | None = None,
             steps: Sequence[str] = ()) -> Any: ...


def register_reader(name: str, module: str, cls: str) -> None:
    """Make a user reader available by name (imported on first use)."""
    READERS[name] = (module, cls)
    _INSTANCES.pop(name, None)


def reader_names() -> list[str]:
    return list(READERS)


def require_reader(name: str) -> str:
    """``name`` when a reader is registered under it, else a ValueError naming the registered ones (nothing imported)."""
    if name not in READERS:
        close = difflib.get_close_matches(name, list(READERS), n=3)
        raise ValueError(f"unknown goal reader {name!r}: use one of {', '.join(READERS)}"
                         + (f" (did you mean {', '.join(close)}?)" if close else ""))
    return name


def get_reader(spec: "str | GoalReader | None" = None, **kwargs: Any) -> GoalReader:
    """A reader from a registered name (the offline one for None) or the instance itself.

    Readers without constructor arguments are shared (the offline reader keeps no state).
    """
    if spec is None:
        spec = DEFAULT_READER
    if not isinstance(spec, str):
        if not callable(getattr(spec, "read", None)):
            raise TypeError(f"a goal reader needs a read(instruction, knowledge, scene_types, steps) method; got {spec!r}")
        return spec
    require_reader(spec)
    if not kwargs and spec in _INSTANCES:
        return _INSTANCES[spec]
    module, cls = READERS[spec]
    inst = getattr(importlib.import_module(module), cls)(**kwargs)
    if not kwargs:
        _INSTANCES[spec] = inst
    return inst


__all__ = ["DEFAULT_READER", "GoalReader", "READERS", "get_reader", "reader_names", "register_reader"]
