"""Run a validated action on a SimBackend, then sync the SDT from the event's metadata.

The 5.x call is built from the ontology's arity: arity 0 takes no argument, arity 1 passes
``objectId=<object>``, arity 2 passes ``objectId=<target>`` (ai2thor 5.x ``PutObject``: the held
object is implicit), plus the action's ``sdt:thorCallArguments`` from the ontology (ALFRED's
call convention: PutObject with forceAction/placeStationary, CloseObject with forceAction).
Navigation (``GoToObject``) to the object acted on comes first when the SDT says it is not visible.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from planner.knowledge import Knowledge
from planner.types import ActionPair


@dataclass
class Outcome:
    """What one simulator step did."""

    success: bool
    error: str = ""
    seconds: float = 0.0


def thor_kwargs(pair: ActionPair, arity: int) -> dict[str, Any]:
    """The ai2thor 5.x keyword arguments for a grounded action.

    >>> thor_kwargs(ActionPair("PutObject", "Apple|1", "Fridge|2"), 2)
    {'objectId': 'Fridge|2'}
    >>> thor_kwargs(ActionPair("Crouch"), 0)
    {}
    """
    if arity <= 0:
        return {}
    if arity >= 2:
        return {"objectId": pair.target_id}
    return {"objectId": pair.object_id}


class Executor:
    """Steps a backend and keeps the SDT in sync with it."""

    def __init__(self, backend: Any, sdt: Any, knowledge: Knowledge | None = None) -> None:
        self.backend = backend
        self.sdt = sdt
        self.knowledge = knowledge or Knowledge.of(sdt)
        self.steps = 0
        self.sync_seconds = 0.0

    def call_arguments(self, action: str) -> dict[str, Any]:
        info = self.knowledge.actions().get(action)
        return dict(info.call_arguments) if info is not None else {}

    def arity(self, action: str) -> int:
        info = self.knowledge.actions().get(action)
        return info.arity if info is not None else 1  # an action the SDT does not know: the world will say what it needs

    def execute(self, pair: ActionPair) -> Outcome:
        """Run one action; a ValueError from the backend (invalid action/args) is a failed step."""
        t0 = time.perf_counter()
        self.steps += 1
        try:
            kwargs = {**self.call_arguments(pair.action), **thor_kwargs(pair, self.arity(pair.action))}
            event = self.backend.step(pair.action, **kwargs)
            md = event.metadata
            ok, err = bool(md.get("lastActionSuccess")), str(md.get("errorMessage") or "")
        except (ValueError, RuntimeError) as exc:
            ok, err = False, f"{type(exc).__name__}: {exc}"
        t1 = time.perf_counter()
        self.sync()
        self.sync_seconds += time.perf_counter() - t1
        return Outcome(ok, "" if ok else err, time.perf_counter() - t0)

    def sync(self) -> None:
        self.sdt.sync(self.backend.last_event.metadata)

    def navigation_target(self, pair: ActionPair) -> str | None:
        """The object to walk to before ``pair`` (its receptacle for arity-2 actions)."""
        ar = self.arity(pair.action)
        if ar <= 0 or pair.action == self.knowledge.navigation_action():
            return None
        return pair.target_id if ar >= 2 else pair.object_id
