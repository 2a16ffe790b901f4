"""Action dispatcher: validates names and arguments the way ai2thor 5.0.0's ActionDispatcher does (§3.1).

Dispatcher failures carry an ``errorCode`` (InvalidAction, MissingArguments,
InvalidArgument) and make ``Emulator.step`` raise ``ValueError``, as ``Controller.step`` does.
Actions that take a Unity ``ServerAction`` object (LookUp, SliceObject, CleanObject, …)
accept any field name, because Unity deserialises unknown JSON fields into that object
without complaint; they are marked ``permissive``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

# Keys the wire protocol adds to every action and Unity ignores (Controller.step / DynamicServerAction).
EXTRANEOUS = frozenset({
    "sequenceId", "action", "agentId", "renderImage", "renderImageSynthesis", "renderDepthImage",
    "renderInstanceSegmentation", "renderSemanticSegmentation", "renderNormalsImage", "renderFlowImage",
    "renderClassImage", "renderObjectImage",
})

B, F, I, S, V, A = "System.Boolean", "System.Single", "System.Int32", "System.String", "UnityEngine.Vector3", "System.Object"


@dataclass(frozen=True)
class Signature:
    """One callable form of an action: parameter → C# type, plus the required parameter alternatives."""

    params: dict[str, str]
    required: tuple[tuple[str, ...], ...] = ((),)  # any alternative fully present satisfies it
    permissive: bool = False
    overloads: tuple[str, ...] = field(default=())


_OBJ = {"objectId": S, "x": F, "y": F, "forceAction": B}
_OBJ_REQ = (("objectId",), ("x", "y"))
_MOVE = {"moveMagnitude": F, "objectId": S, "maxAgentsDistance": F, "forceAction": B, "manualInteract": B,
         "allowAgentsToIntersect": B, "fixedDeltaTime": F, "returnToStart": B, "disableRendering": B}
_ROT = {"degrees": F, "manualInteract": B, "forceAction": B, "fixedDeltaTime": F, "returnToStart": B,
        "disableRendering": B, "speed": F, "waitForFixedUpdate": B}
_OPEN = {**_OBJ, "openness": F, "returnToStart": B, "ignoreAgentInTransition": B, "stopAtNonStaticCol": B,
         "physicsInterval": F, "useGripper": B, "moveMagnitude": F, "simplifyPhysics": B}
_SERVER_ACTION = Signature({**_OBJ, "fillLiquid": S, "degrees": F, "manualInteract": B}, ((),), permissive=True)

SIGNATURES: dict[str, Signature] = {
    "PickupObject": Signature({**_OBJ, "manualInteract": B}, _OBJ_REQ),
    "PutObject": Signature({**_OBJ, "placeStationary": B, "randomSeed": I, "putNearXY": B}, _OBJ_REQ),
    "OpenObject": Signature(_OPEN, _OBJ_REQ),
    "CloseObject": Signature({k: v for k, v in _OPEN.items() if k != "openness"}, _OBJ_REQ),
    "ToggleObjectOn": Signature(dict(_OBJ), _OBJ_REQ),
    "ToggleObjectOff": Signature(dict(_OBJ), _OBJ_REQ),
    "SliceObject": _SERVER_ACTION,
    "BreakObject": _SERVER_ACTION,
    "DirtyObject": _SERVER_ACTION,
    "CleanObject": _SERVER_ACTION,
    "FillObjectWithLiquid": _SERVER_ACTION,
    "EmptyLiquidFromObject": _SERVER_ACTION,
    "UseUpObject": _SERVER_ACTION,
    "CookObject": _SERVER_ACTION,
    "DropHandObject": Signature({"forceAction": B, "autoSimulation": B}),
    "DropHeldObject": Signature({"forceAction": B, "autoSimulation": B}),
    "Crouch": Signature({"forceAction": B}),
    "Stand": Signature({"forceAction": B}),
    "LookUp": _SERVER_ACTION,
    "LookDown": _SERVER_ACTION,
    "MoveAhead": Signature(dict(_MOVE)),
    "MoveBack": Signature(dict(_MOVE)),
    "MoveLeft": Signature(dict(_MOVE)),
    "MoveRight": Signature(dict(_MOVE)),
    "RotateLeft": Signature(dict(_ROT)),
    "RotateRight": Signature(dict(_ROT)),
    "Teleport": Signature({"position": V, "rotation": V, "horizon": F, "standing": B, "forceAction": B,
                           "x": F, "y": F, "z": F}),
    "TeleportFull": Signature({"position": V, "rotation": V, "horizon": F, "standing": B, "forceAction": B,
                               "x": F, "y": F, "z": F},
                              (("position", "rotation", "horizon", "standing"),
                               ("x", "y", "z", "rotation", "horizon", "standing"))),
    "GetReachablePositions": Signature({"maxStepCount": I, "directionsRelativeAgent": B, "gridSize": F}),
    "GetInteractablePoses": Signature({"objectId": S, "positions": A, "rotations": A, "horizons": A,
                                       "standings": A, "maxDistance": F, "maxPoses": I}, (("objectId",),)),
    "GoToObject": Signature({"objectId": S, "forceAction": B}, (("objectId",),)),
    "Pass": Signature({}),
    "NoOp": Signature({}),
    "Done": Signature({}),
    "Initialize": Signature({}, ((),), permissive=True),
    "GetScenesInBuild": Signature({}),
}


class DispatchError(Exception):
    """An action the dispatcher rejects: carries ai2thor's errorCode name and message."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def _ways(action: str, sig: Signature) -> str:
    params = ", ".join(f"{t} {n}" for n, t in sig.params.items())
    return f"{action}({params})"


def _convert(action: str, name: str, value: Any, ctype: str) -> Any:
    """Coerce like Newtonsoft.Json would; raise InvalidArgument on impossible conversions (§3.1)."""
    def bad() -> DispatchError:
        return DispatchError("InvalidArgument",
                             f"action: {action} has an invalid argument: {name} (=={value}). Cannot convert to: {ctype}")
    if value is None:
        return None
    if ctype == B:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        if isinstance(value, int):
            return bool(value)
        raise bad()
    if ctype in (F, I):
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise bad()
        try:
            num = float(value)
        except ValueError:
            raise bad() from None
        if ctype == I:
            if num != int(num):
                raise bad()
            return int(num)
        return num
    if ctype == S:
        if isinstance(value, (dict, list)):
            raise bad()
        return str(value)
    if ctype == V:
        if not isinstance(value, dict) or not set(value) <= {"x", "y", "z"}:
            raise bad()
        try:
            return {k: float(value.get(k, 0.0)) for k in ("x", "y", "z")}
        except (TypeError, ValueError):
            raise bad() from None
    return value


def validate(action: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Return the converted arguments of a valid call, or raise DispatchError exactly as Unity reports it."""
    sig = SIGNATURES.get(action)
    if sig is None:
        raise DispatchError("InvalidAction", f"Invalid action: {action}")
    given = {k: v for k, v in kwargs.items() if k not in EXTRANEOUS}
    if not sig.permissive:
        invalid = [k for k in given if k not in sig.params]
        if invalid:
            raise DispatchError(
                "InvalidArgument",
                f"\n\tAction: \"{action}\" called with invalid argument(s): {', '.join(repr(k) for k in invalid)}"
                f"\n\tExpected arguments: {', '.join(sig.params)}"
                f"\n\tYour arguments: {', '.join(given)}"
                f"\n\tValid ways to call \"{action}\" action:\n\t\t{_ways(action, sig)}",
            )
    if not any(all(r in given for r in alt) for alt in sig.required):
        alt = sig.required[0]
        missing = [r for r in alt if r not in given]
        raise DispatchError("MissingArguments",
                            f"action: {action} is missing the following arguments: {','.join(missing)}")
    out: dict[str, Any] = {}
    for k, v in given.items():
        ctype = sig.params.get(k)
        out[k] = _convert(action, k, v, ctype) if ctype else v
    return out
