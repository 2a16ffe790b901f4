"""The one interface every world backend implements (see docs/ARCHITECTURE.md, "sim protocol").

Both the embedded emulator (``sim.emulator.Emulator``) and the real-ai2thor adapter
satisfy it, so the planner never knows which world it acts in.
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from sim.event import Event


@runtime_checkable
class SimBackend(Protocol):
    """A world that can be reset to a scene and stepped with ai2thor 5.0.0 actions."""

    def reset(self, scene: str | dict[str, Any]) -> Event:
        """Load ``"FloorPlanN"`` (or ``FloorPlanN_physics``) or a metadata dict; return the first event."""
        ...

    def step(self, action: str | dict[str, Any], **kwargs: Any) -> Event:
        """Run one action; raise ``ValueError`` for invalid action names or arguments, as Controller.step does."""
        ...

    @property
    def last_event(self) -> Event:
        """The event returned by the latest reset/step."""
        ...

    def stop(self) -> None:
        """Release the backend's resources."""
        ...
