"""``ThorBackend``: the real ``ai2thor.controller.Controller`` (5.0.0) behind the SimBackend protocol.

Every action goes to the controller unchanged, except the project's high-level navigation
action ``GoToObject(objectId=...)``, which a Unity build does not know. It becomes
``GetInteractablePoses(objectId=...)`` followed by ``TeleportFull`` to the best pose
(nearest to the object first), and a failure event when no pose can be reached.

>>> backend = ThorBackend(local_executable_path="/opt/thor/thor-Linux64-local", scene="FloorPlan1")  # doctest: +SKIP
>>> backend.step("GoToObject", objectId="Fridge|-02.10|+00.00|+01.07")                               # doctest: +SKIP
>>> backend.step("OpenObject", objectId="Fridge|-02.10|+00.00|+01.07")                               # doctest: +SKIP

``ThorBackend.standin()`` starts the same controller against the emulator-backed stand-in
program (``sim.thor_standin``), so the adapter can be exercised without Unity.
See docs/REAL_AI2THOR.md.
"""
from __future__ import annotations

import contextlib
import copy
import logging
import math
import os
import sys
from typing import Any, Iterator, Mapping

log = logging.getLogger(__name__)

GO_TO_OBJECT = "GoToObject"
# GoToObject keyword arguments that are handed on to GetInteractablePoses (fact sheet §3.13).
POSE_QUERY_KEYS: frozenset[str] = frozenset({"positions", "rotations", "horizons", "standings", "maxDistance", "maxPoses"})
# Placeholder DISPLAY for launches without X: ai2thor's Linux64 launch_env would otherwise put
# DISPLAY=None into the child environment, which subprocess.Popen rejects (fact sheet §4.5).
DISPLAY_PLACEHOLDER = ":0"


def _action_name_and_args(action: str | Mapping[str, Any], kwargs: Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    """Accept both ``step("OpenObject", objectId=...)`` and ``step({"action": "OpenObject", ...})``."""
    if isinstance(action, Mapping):
        args = {k: v for k, v in action.items() if k != "action"}
        args.update(kwargs)
        return str(action.get("action")), args
    return str(action), dict(kwargs)


def _pose_rank(pose: Mapping[str, Any], target: Mapping[str, float] | None, agent: Mapping[str, float]) -> tuple[float, ...]:
    """Sort key for interactable poses: nearest the object, standing, facing it, level gaze, nearest the agent."""
    def xz_dist(p: Mapping[str, Any], q: Mapping[str, float]) -> float:
        return math.hypot(float(p["x"]) - float(q["x"]), float(p["z"]) - float(q["z"]))

    facing = 0.0
    if target is not None:  # yaw error to the bearing of the object (ai2thor yaw: 0 = +z, 90 = +x)
        bearing = math.degrees(math.atan2(float(target["x"]) - float(pose["x"]), float(target["z"]) - float(pose["z"])))
        facing = abs((_rotation_dict(pose.get("rotation", 0.0))["y"] - bearing + 180.0) % 360.0 - 180.0)
    return (
        round(xz_dist(pose, target), 6) if target is not None else 0.0,
        0.0 if pose.get("standing", True) else 1.0,  # standing is the default pose, crouching the fallback
        round(facing, 6),
        abs(float(pose.get("horizon", 0.0))),
        round(xz_dist(pose, agent), 6),
    )


def _rotation_dict(rotation: Any) -> dict[str, float]:
    """GetInteractablePoses gives a yaw (float); 5.x TeleportFull wants a Vector3."""
    if isinstance(rotation, Mapping):
        return {"x": float(rotation.get("x", 0.0)), "y": float(rotation.get("y", 0.0)), "z": float(rotation.get("z", 0.0))}
    return {"x": 0.0, "y": float(rotation), "z": 0.0}


def _relabel(event: Any, **fields: Any) -> Any:
    """A shallow copy of an ai2thor Event whose metadata has ``fields`` replaced (frames are kept)."""
    new = copy.copy(event)
    metadata = type(event.metadata)(event.metadata)  # MetadataWrapper stays a MetadataWrapper
    metadata.update(fields)
    new.metadata = metadata
    return new


def _x_display_missing(width: int, height: int) -> bool:
    """True when ai2thor's Linux64 launch would find no DISPLAY (and so pass None to Popen)."""
    if sys.platform != "linux" or os.environ.get("DISPLAY"):
        return False
    from ai2thor.platform import Linux64

    return Linux64._select_x_display(width, height) is None  # the same search ai2thor's launch_env runs


@contextlib.contextmanager
def _environ(**values: str | None) -> Iterator[None]:
    """Set environment variables for the launch of a child process, then restore them."""
    saved = {k: os.environ.get(k) for k in values}
    try:
        for k, v in values.items():
            if v is not None:
                os.environ[k] = v
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class ThorBackend:
    """SimBackend over ``ai2thor.controller.Controller``; events are real ``ai2thor.server.Event``s."""

    def __init__(
        self,
        controller: Any | None = None,
        *,
        local_executable_path: str | None = None,
        platform: Any | None = None,
        scene: str | None = None,
        width: int = 300,
        height: int = 300,
        x_display: str | None = None,
        headless: bool = False,
        visibility_distance: float = 1.5,
        grid_size: float = 0.25,
        max_teleport_tries: int = 8,
        **controller_kwargs: Any,
    ) -> None:
        """Wrap ``controller``, or build one from Controller keyword arguments.

        ``visibility_distance`` and ``grid_size`` become the Initialize parameters
        ``visibilityDistance``/``gridSize``; any other keyword (``quality``, ``snapToGrid``,
        ``renderDepthImage``, ``server_class``, ``gpu_device``, ...) goes to the Controller as is.
        """
        self.max_teleport_tries = int(max_teleport_tries)
        self._stopped = False
        if controller is None:
            from ai2thor.controller import Controller  # imported lazily: the emulator path never needs it

            if local_executable_path and x_display is None and _x_display_missing(width, height):
                # ExternalBuild always takes the Linux64 platform, whose launch needs some DISPLAY string;
                # a CloudRendering build (or the stand-in) ignores it.
                log.info("no X display found; passing DISPLAY=%s so ai2thor can launch %s", DISPLAY_PLACEHOLDER, local_executable_path)
                x_display = DISPLAY_PLACEHOLDER
            kwargs: dict[str, Any] = dict(controller_kwargs)
            kwargs.setdefault("visibilityDistance", visibility_distance)
            kwargs.setdefault("gridSize", grid_size)
            if local_executable_path is not None:
                kwargs["local_executable_path"] = str(local_executable_path)
            if platform is not None:
                kwargs["platform"] = platform
            controller = Controller(scene=scene, width=width, height=height, x_display=x_display, headless=headless, **kwargs)
        elif scene is not None:
            controller.reset(scene)
        self.controller = controller
        self._last_event = controller.last_event

    # ------------------------------------------------------------ constructors
    @classmethod
    def standin(
        cls,
        scene: str | None = "FloorPlan1",
        *,
        world: str | None = None,
        launcher_dir: str | os.PathLike[str] | None = None,
        server_start_timeout: float = 60.0,
        server_timeout: float = 60.0,
        **kwargs: Any,
    ) -> "ThorBackend":
        """A ThorBackend whose Controller launches the emulator-backed stand-in instead of Unity.

        ``world`` is a ``"module:Factory"`` spec for the stand-in's world (default
        ``sim.emulator:Emulator``). The real ai2thor package runs unchanged on the Python side.
        """
        from sim.thor_standin import write_launcher

        launcher = write_launcher(launcher_dir)
        kwargs.setdefault("x_display", DISPLAY_PLACEHOLDER)  # the stand-in ignores DISPLAY
        with _environ(AI2THOR_STANDIN_WORLD=world):
            return cls(
                local_executable_path=str(launcher),
                scene=scene,
                server_start_timeout=server_start_timeout,
                server_timeout=server_timeout,
                **kwargs,
            )

    # --------------------------------------------------------------- protocol
    @property
    def last_event(self) -> Any:
        """The event returned by the latest reset/step."""
        return self._last_event

    def reset(self, scene: str | dict[str, Any]) -> Any:
        """Load ``"FloorPlanN"``/``"FloorPlanN_physics"``, a ProcTHOR house, or a recorded metadata dict.

        A metadata dict (``{"sceneName": ..., "objects": [...]}``) travels as ``CreateHouse``,
        which only the stand-in understands; a Unity build refuses it and this raises RuntimeError.
        """
        event = self.controller.reset(scene)
        if isinstance(scene, dict) and not event.metadata.get("lastActionSuccess", False):
            raise RuntimeError(
                "this ai2thor build cannot reset to a metadata dict: "
                f"{event.metadata.get('errorMessage') or 'CreateHouse failed'}"
            )
        self._last_event = event
        return event

    def step(self, action: str | dict[str, Any], **kwargs: Any) -> Any:
        """Run one action; ``GoToObject`` is translated, all else goes to ``Controller.step`` unchanged.

        Invalid actions or arguments raise ValueError from ai2thor's own ``Controller.step``.
        """
        name, args = _action_name_and_args(action, kwargs)
        if name == GO_TO_OBJECT:
            event = self._go_to_object(args)
        else:
            event = self.controller.step(action, **kwargs)
        self._last_event = event
        return event

    def stop(self) -> None:
        """Stop the controller (and the build it launched); safe to call twice."""
        if self._stopped:
            return
        self._stopped = True
        self.controller.stop()

    def __enter__(self) -> "ThorBackend":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    # ------------------------------------------------------------ translation
    def _go_to_object(self, args: dict[str, Any]) -> Any:
        """GoToObject(objectId) → GetInteractablePoses + TeleportFull to the best reachable pose."""
        if "objectId" not in args:
            raise ValueError(f"action: {GO_TO_OBJECT} is missing the following arguments: objectId")
        unknown = sorted(set(args) - POSE_QUERY_KEYS - {"objectId"})
        if unknown:
            raise ValueError(
                f"\n\tAction: \"{GO_TO_OBJECT}\" called with invalid argument(s): {', '.join(repr(u) for u in unknown)}"
                f"\n\tExpected arguments: objectId, {', '.join(sorted(POSE_QUERY_KEYS))}"
            )
        object_id = args["objectId"]
        query = {k: v for k, v in args.items() if k in POSE_QUERY_KEYS}
        poses_event = self.controller.step(action="GetInteractablePoses", objectId=object_id, **query)
        if not poses_event.metadata["lastActionSuccess"]:
            return self._failure(poses_event, poses_event.metadata.get("errorMessage") or f"GetInteractablePoses failed for {object_id}")
        poses = list(poses_event.metadata.get("actionReturn") or [])
        if not poses:
            return self._failure(poses_event, f"No interactable pose found for object {object_id}.")
        target = next((o["position"] for o in poses_event.metadata["objects"] if o["objectId"] == object_id), None)
        agent = poses_event.metadata["agent"]["position"]
        poses.sort(key=lambda p: _pose_rank(p, target, agent))
        last = poses_event
        for pose in poses[: self.max_teleport_tries]:
            last = self.controller.step(
                action="TeleportFull",
                position={"x": float(pose["x"]), "y": float(pose["y"]), "z": float(pose["z"])},
                rotation=_rotation_dict(pose.get("rotation", 0.0)),
                horizon=float(pose.get("horizon", 0.0)),
                standing=bool(pose.get("standing", True)),
            )
            if last.metadata["lastActionSuccess"]:
                return _relabel(last, lastAction=GO_TO_OBJECT, actionReturn=dict(pose))
        tried = min(len(poses), self.max_teleport_tries)
        return self._failure(
            last,
            f"Could not teleport to any of the {tried} nearest interactable poses of {object_id}: "
            f"{last.metadata.get('errorMessage', '')}",
        )

    def _failure(self, event: Any, message: str) -> Any:
        """A GoToObject failure event built on the controller's latest event (the pose is unchanged)."""
        return _relabel(event, lastAction=GO_TO_OBJECT, lastActionSuccess=False, errorMessage=message, errorCode=None, actionReturn=None)


__all__ = ["ThorBackend", "GO_TO_OBJECT", "POSE_QUERY_KEYS"]
