"""Deterministic visibility model (documented in sim/emulator/README.md).

An object is *visible* when all of these hold:

1. it is not inside a closed must-be-open receptacle (Fridge, Cabinet, Drawer, …; §1.3);
   and it is not a sliced source: ``SliceObject.Slice()`` deactivates every child transform of
   the source, its colliders and visibility points included, "so we can continue to report
   back isSliced meta info without the object being active" (§2.5; ai2thor
   ``unity/Assets/Scripts/SliceObject.cs``), so nothing can see it any more;
2. it is not flagged ``occluded_when_standing`` while the agent stands (a bottle low in
   a fridge: only Crouch reveals it; LookDown alone does not, since the flag models a
   shelf in the line of sight, not a point outside the view);
3. one of its visibility points lies within ``visibility_distance`` (1.5 m) of the
   camera measured in x/z, as Unity's ``isSimObjVisible`` does (§3.1), and inside the
   90° view frustum given the agent's yaw and camera horizon (positive = down).

Visibility points: the AABB centre, its 8 corners, the box point nearest to the
camera, and the box points nearest to the view ray at 0.75 m and 1.25 m (so that a
long counter in front of the agent counts as seen). The held object is always visible.
``isInteractable`` equals ``visible`` (no glass/transparency model).
"""
from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sim.emulator.world import World

_SIGNS = np.array([[sx, sy, sz] for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)], dtype=float)


class VisibilityModel:
    """Vectorised per-step visibility over all objects; geometry arrays are cached per world version."""

    def __init__(self, visibility_distance: float = 1.5, fov_deg: float = 90.0) -> None:
        self.visibility_distance = visibility_distance
        self.fov_deg = fov_deg
        self._key: tuple[int, int] | None = None
        self._ids: list[str] = []
        self._index: dict[str, int] = {}
        self._c = np.zeros((0, 3))
        self._h = np.zeros((0, 3))

    def _arrays(self, world: World) -> None:
        key = (id(world), world.version)
        if key == self._key and len(self._ids) == len(world.objects):
            return
        self._ids = list(world.objects)
        self._index = {oid: i for i, oid in enumerate(self._ids)}
        rows = []  # one array from a list: assigning numpy rows one by one took twice as long
        for oid in self._ids:
            bb = world.objects[oid]["axisAlignedBoundingBox"]
            cc, ss = bb["center"], bb["size"]
            rows.append((cc["x"], cc["y"], cc["z"], ss["x"], ss["y"], ss["z"]))
        m = np.array(rows, dtype=float).reshape(-1, 6)
        self._c, self._h, self._key = m[:, :3].copy(), m[:, 3:] / 2, key

    def _in_view(self, world: World, c: np.ndarray, h: np.ndarray) -> list[bool]:
        """Rule 3 for the boxes (centres ``c``, half sizes ``h``): a visibility point within reach and in the frustum."""
        cam_d = world.camera_position()
        cam = np.array([cam_d["x"], cam_d["y"], cam_d["z"]])
        yaw, hor = math.radians(world.agent_yaw), math.radians(world.horizon)
        fwd = np.array([math.sin(yaw) * math.cos(hor), -math.sin(hor), math.cos(yaw) * math.cos(hor)])
        lo, hi = c - h, c + h
        pts = np.concatenate([
            c[:, None, :],
            c[:, None, :] + h[:, None, :] * _SIGNS[None, :, :],
            np.clip(cam, lo, hi)[:, None, :],
            np.clip(cam + fwd * 0.75, lo, hi)[:, None, :],
            np.clip(cam + fwd * 1.25, lo, hi)[:, None, :],
        ], axis=1)  # (N, 12, 3)
        d = pts - cam
        horiz = np.hypot(d[..., 0], d[..., 2])
        # camera frame: right r, up u, forward f (yaw about +y, then pitch down by horizon)
        sy, cy, sh, ch = math.sin(yaw), math.cos(yaw), math.sin(hor), math.cos(hor)
        lx = d[..., 0] * cy - d[..., 2] * sy
        lz = d[..., 0] * sy + d[..., 2] * cy
        zf = lz * ch - d[..., 1] * sh
        yu = lz * sh + d[..., 1] * ch
        t = math.tan(math.radians(self.fov_deg / 2)) + 1e-6
        ok = (horiz <= self.visibility_distance) & (zf > 1e-3) & (np.abs(lx) <= zf * t) & (np.abs(yu) <= zf * t)
        return ok.any(axis=1).tolist()  # Python bools: indexing a numpy array element by element is slower

    @staticmethod
    def _visible(world: World, oid: str, in_view: bool) -> bool:
        """Rules 1 and 2 and the held object, given rule 3's answer for ``oid``."""
        if oid == world.held:
            return True
        if world.objects[oid]["isSliced"]:  # §2.5: the deactivated source of its pieces
            return False
        if not in_view or (world.standing and world.is_occluded_when_standing(oid)):
            return False
        return world.enclosing_closed(oid) is None

    def sees(self, world: World, oid: str) -> bool:
        """Whether ``oid`` is visible: :meth:`compute`'s answer for one object, without computing the others'."""
        self._arrays(world)
        i = self._index[oid]
        return self._visible(world, oid, self._in_view(world, self._c[i:i + 1], self._h[i:i + 1])[0])

    def compute(self, world: World) -> tuple[dict[str, bool], dict[str, float]]:
        """Return (visible by id, distance by id); distance is 3-D agent→object position (§4.2)."""
        self._arrays(world)
        seen = self._in_view(world, self._c, self._h)
        ap = world.agent_position
        ax, ay, az = ap["x"], ap["y"], ap["z"]
        dist: dict[str, float] = {}
        objects = world.objects
        for oid in self._ids:
            p = objects[oid]["position"]
            dist[oid] = math.sqrt((p["x"] - ax) ** 2 + (p["y"] - ay) ** 2 + (p["z"] - az) ** 2)
        visible = dict.fromkeys(self._ids, False)  # out of view: not visible (rule 3), the held object aside
        for oid in itertools.compress(self._ids, seen):
            visible[oid] = self._visible(world, oid, True)
        if world.held in visible:
            visible[world.held] = True
        return visible, dist
