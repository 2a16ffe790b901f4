"""``Event``: the per-step result, API-compatible with ``ai2thor.server.Event`` (without images).

It deliberately does not import ai2thor, so the emulator runs where ai2thor is absent.
Only the metadata surface is provided; image attributes are ``None``/empty.
"""
from __future__ import annotations

import warnings
from typing import Any


class MetadataWrapper(dict):
    """``dict`` that maps the deprecated ``reachablePositions``/``hand`` keys like ai2thor 5.0.0 does."""

    def __getitem__(self, key: str) -> Any:
        if key == "reachablePositions":
            if dict.get(self, "lastAction") == "GetReachablePositions":
                # ai2thor remaps the deprecated alias to actionReturn (§3.12).
                warnings.warn('event.metadata["reachablePositions"] is deprecated; use "actionReturn".', stacklevel=2)
                key = "actionReturn"
            else:
                raise IndexError(
                    "You are trying to access event.metadata['reachablePositions'] without first "
                    "calling controller.step(action='GetReachablePositions'). Also, the key "
                    "'reachablePositions' is deprecated in favor of event.metadata['actionReturn']."
                )
        elif key == "hand" and "hand" not in self:
            key = "heldObjectPose"
        return dict.__getitem__(self, key)


class Event:
    """One step's result: ``metadata`` (the per-agent ai2thor 5.0.0 dict) plus convenience accessors."""

    def __init__(self, metadata: dict[str, Any]) -> None:
        self.metadata: MetadataWrapper = metadata if isinstance(metadata, MetadataWrapper) else MetadataWrapper(metadata)
        self.screen_width: int = metadata.get("screenWidth", 300)
        self.screen_height: int = metadata.get("screenHeight", 300)
        # Image products exist on ai2thor's Event; the emulator renders nothing.
        self.frame = None
        self.depth_frame = None
        self.normals_frame = None
        self.flow_frame = None
        self.instance_segmentation_frame = None
        self.semantic_segmentation_frame = None
        self.instance_detections2D = None
        self.instance_masks: dict[str, Any] = {}
        self.class_masks: dict[str, Any] = {}
        self.class_detections2D: dict[str, Any] = {}
        self.color_to_object_id: dict[tuple[int, ...], str] = {}
        self.object_id_to_color: dict[str, tuple[int, ...]] = {}
        self.third_party_camera_frames: list[Any] = []
        self._by_id: dict[str, dict[str, Any]] | None = None

    @property
    def events(self) -> list["Event"]:
        """ai2thor's MultiAgentEvent-like surface: this event alone (built on access: a stored ``[self]`` made every
        event a reference cycle, kept with its metadata until the garbage collector ran)."""
        return [self]

    def __bool__(self) -> bool:
        return bool(self.metadata["lastActionSuccess"])

    def __repr__(self) -> str:
        ret = str(self.metadata.get("actionReturn"))
        ret = ret[:100] + "..." if len(ret) > 100 else ret
        err = str(self.metadata.get("errorMessage")).replace("\n", " ")
        return (f"<sim.event.Event lastAction={self.metadata.get('lastAction')!r} "
                f"lastActionSuccess={self.metadata.get('lastActionSuccess')} errorMessage={err!r} actionReturn={ret}>")

    @property
    def pose(self) -> tuple[int, int, int, int]:
        """(x mm, z mm, yaw millideg, horizon millideg), as ai2thor's Event.pose."""
        a = self.metadata["agent"]
        return (round(a["position"]["x"] * 1000), round(a["position"]["z"] * 1000),
                round(a["rotation"]["y"] * 1000), round(a["cameraHorizon"] * 1000))

    @property
    def pose_discrete(self) -> tuple[int, int, int, int]:
        """Grid pose with step 0.25 and rotation // 90, as ai2thor's Event.pose_discrete."""
        a = self.metadata["agent"]
        return (int(a["position"]["x"] / 0.25), int(a["position"]["z"] / 0.25),
                int(a["rotation"]["y"] / 90.0), int(round(a["cameraHorizon"])))

    def get_object(self, object_id: str) -> dict[str, Any] | None:
        """The object's metadata entry, or None (indexed lazily: events are often inspected many times)."""
        if self._by_id is None:
            self._by_id = {o["objectId"]: o for o in self.metadata["objects"]}
        return self._by_id.get(object_id)

    def objects_by_type(self, object_type: str) -> list[dict[str, Any]]:
        """All object entries whose objectType equals ``object_type``."""
        return [o for o in self.metadata["objects"] if o["objectType"] == object_type]
