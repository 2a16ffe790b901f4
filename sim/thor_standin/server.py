"""The Unity side of ai2thor's protocol, answered by a SimBackend instead of a Unity build.

``StandinServer.handle`` turns one action dict (as ai2thor's Python ``Controller`` sends it)
into one per-agent metadata dict. The actions a Unity build answers itself before any world
logic (``GetScenesInBuild``, ``Reset``, ``Initialize``, ``ChangeResolution``, ...) are handled
here; every other action goes to the wrapped world (normally ``sim.emulator.Emulator``).
The transports that move these dicts over FIFOs or HTTP live in ``sim.thor_standin.transport``.
"""
from __future__ import annotations

import copy
import traceback
from typing import Any, Callable, Protocol

from sim.scenes import list_scenes

# Keys Unity's ActionDispatcher accepts on every action and never forwards as arguments
# (Unity DynamicServerAction.AllowedExtraneousParameters, plus the Python alias
# renderSemanticSegmentation that Controller.step adds next to renderClassImage).
EXTRANEOUS_KEYS: frozenset[str] = frozenset(
    {
        "sequenceId",
        "renderImage",
        "agentId",
        "renderObjectImage",
        "renderClassImage",
        "renderNormalsImage",
        "renderInstanceSegmentation",
        "renderSemanticSegmentation",
        "action",
    }
)

# Error codes for which ai2thor's Controller.step raises ValueError (fact sheet §3.1).
DISPATCH_ERROR_CODES: frozenset[str] = frozenset(
    {"InvalidAction", "MissingArguments", "AmbiguousAction", "InvalidArgument"}
)

# Initialize's actionReturn as observed on real ai2thor 5.0.0 (fact sheet §3.13).
CAMERA_PLANES: dict[str, float] = {"cameraNearPlane": 0.01, "cameraFarPlane": 20.0}
DEFAULT_SCENE = "FloorPlan1"


class World(Protocol):
    """What the stand-in needs from a world: the SimBackend protocol of ``docs/ARCHITECTURE.md``."""

    def reset(self, scene: str | dict) -> Any: ...

    def step(self, action: str | dict, **kwargs: Any) -> Any: ...


def classify_dispatch_error(exc: ValueError) -> str:
    """Map a world's ValueError to the errorCode Unity's ActionDispatcher would set (§3.1)."""
    for attr in ("error_code", "errorCode"):  # a world may say which code it means
        code = getattr(exc, attr, None)
        if isinstance(code, str) and code:
            return code
    message = str(exc)
    if message.startswith("Invalid action:"):
        return "InvalidAction"
    if "is missing the following arguments" in message:
        return "MissingArguments"
    if message.startswith("Ambiguous action"):
        return "AmbiguousAction"
    return "InvalidArgument"


def _metadata_of(event: Any) -> dict[str, Any]:
    """The per-agent metadata dict of a world's event (an Event, or already a dict)."""
    md = event.metadata if hasattr(event, "metadata") else event
    return dict(md)  # shallow copy: top-level keys are rewritten, the world's dict is left alone


class StandinServer:
    """Answers ai2thor actions the way a Unity build does, from a wrapped SimBackend world."""

    def __init__(self, world: World, width: int = 300, height: int = 300) -> None:
        self.world = world
        self.width = int(width)
        self.height = int(height)
        self.init_params: dict[str, Any] = {}
        self._metadata = _metadata_of(world.reset(DEFAULT_SCENE))  # Unity starts with a scene loaded
        self._handlers: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
            "GetScenesInBuild": self._get_scenes_in_build,
            "Reset": self._reset,
            "Initialize": self._initialize,
            "ChangeResolution": self._change_resolution,
            "ChangeQuality": self._no_op,
            "CreateHouse": self._create_house,
        }

    # ----------------------------------------------------------------- public
    @property
    def metadata(self) -> dict[str, Any]:
        """The last per-agent metadata sent (the initial one before any action)."""
        return self._finish(dict(self._metadata))

    def handle(self, action: dict[str, Any]) -> dict[str, Any]:
        """Run one action dict and return the per-agent metadata Unity would send back."""
        name = action.get("action")
        handler = self._handlers.get(name) if isinstance(name, str) else None
        try:
            if handler is not None:
                md = handler(action)
            else:
                kwargs = {k: v for k, v in action.items() if k not in EXTRANEOUS_KEYS}
                md = _metadata_of(self.world.step(name, **kwargs))
        except ValueError as exc:  # the dispatcher's refusals: Controller.step re-raises them
            md = self._world_failure(str(exc)) or self._failure(name, str(exc), classify_dispatch_error(exc))
        except Exception as exc:  # an action that throws: Unity reports it, it does not crash
            message = f"{type(exc).__name__}: {exc}. trace: {traceback.format_exc()}"
            md = self._failure(name, message, "UnhandledException")
        self._metadata = md
        return self._finish(dict(md))

    # ---------------------------------------------------------------- helpers
    def _finish(self, md: dict[str, Any]) -> dict[str, Any]:
        """Apply what Unity itself owns: resolution, agent id, camera list."""
        md["screenWidth"] = self.width
        md["screenHeight"] = self.height
        md.setdefault("agentId", 0)
        if md.get("thirdPartyCameras") is None:
            md["thirdPartyCameras"] = []
        md.setdefault("errorCode", None)
        return md

    def _result(
        self,
        action: str,
        success: bool = True,
        message: str = "",
        code: str | None = None,
        action_return: Any = None,
    ) -> dict[str, Any]:
        md = dict(self._metadata)
        md.update(
            lastAction=action,
            lastActionSuccess=success,
            errorMessage=message,
            errorCode=code,
            actionReturn=action_return,
        )
        return md

    def _world_failure(self, message: str) -> dict[str, Any] | None:
        """The world's own failure metadata for the refusal just raised, if it recorded one."""
        event = getattr(self.world, "last_event", None)
        try:
            md = _metadata_of(event) if event is not None else None
        except RuntimeError:  # a world that has no event yet
            return None
        if md and md.get("lastActionSuccess") is False and md.get("errorMessage") == message \
                and md.get("errorCode") in DISPATCH_ERROR_CODES:
            return md
        return None

    def _failure(self, action: Any, message: str, code: str | None = None) -> dict[str, Any]:
        return self._result(str(action), success=False, message=message, code=code)

    # --------------------------------------------------------------- handlers
    def _get_scenes_in_build(self, action: dict[str, Any]) -> dict[str, Any]:
        return self._result("GetScenesInBuild", action_return=[f"{s}_physics" for s in list_scenes()])

    def _reset(self, action: dict[str, Any]) -> dict[str, Any]:
        scene = action.get("sceneName")
        if scene == "Procedural":  # Controller.reset(dict) sends CreateHouse next
            return self._result("Reset")
        md = _metadata_of(self.world.reset(str(scene)))
        md.update(lastAction="Reset", lastActionSuccess=True, errorMessage="", errorCode=None, actionReturn=None)
        return md

    def _initialize(self, action: dict[str, Any]) -> dict[str, Any]:
        params = {k: v for k, v in action.items() if k not in EXTRANEOUS_KEYS}
        try:  # the world may implement Initialize (gridSize, visibilityDistance, ...) itself
            md = _metadata_of(self.world.step("Initialize", **params))
        except ValueError as exc:
            if classify_dispatch_error(exc) != "InvalidAction":
                raise
            md = self._result("Initialize")  # a world without Initialize: accept and remember
        self.init_params.update(params)
        if md.get("lastActionSuccess", True):
            md["actionReturn"] = dict(CAMERA_PLANES)
        return md

    def _change_resolution(self, action: dict[str, Any]) -> dict[str, Any]:
        missing = [k for k in ("x", "y") if k not in action]
        if missing:
            raise ValueError(
                f"action: ChangeResolution is missing the following arguments: {','.join(missing)}"
            )
        x, y = int(action["x"]), int(action["y"])
        if x <= 0 or y <= 0:
            return self._failure("ChangeResolution", f"Invalid resolution: {x}x{y}")
        self.width, self.height = x, y
        return self._result("ChangeResolution")

    def _no_op(self, action: dict[str, Any]) -> dict[str, Any]:
        return self._result(str(action["action"]))

    def _create_house(self, action: dict[str, Any]) -> dict[str, Any]:
        house = action.get("house")
        if not isinstance(house, dict) or "objects" not in house or "rooms" in house:
            # a real ProcTHOR house needs Unity; the stand-in only restores recorded metadata
            return self._failure(
                "CreateHouse",
                "The ai2thor stand-in cannot build ProcTHOR houses; pass a recorded metadata dict "
                "({'sceneName': ..., 'objects': [...]}) instead.",
            )
        md = _metadata_of(self.world.reset(copy.deepcopy(house)))
        md.update(lastAction="CreateHouse", lastActionSuccess=True, errorMessage="", errorCode=None, actionReturn=None)
        return md
