"""Access to the vendored ai2thor 5.0.0 initial scene metadata (all 120 iTHOR scenes).

Source: recorded from real ai2thor 5.0.0 by Kajiih/rl_ai2thor (MIT); see ``sim/data/README.md``.

>>> "FloorPlan1" in list_scenes()
True
>>> md = load_scene_metadata("FloorPlan1")
>>> md["sceneName"], len(md["objects"]) > 50
('FloorPlan1', True)
"""
from __future__ import annotations

import copy
import difflib
import functools
import gzip
import json
import marshal
import re
from pathlib import Path
from typing import Any

SCENE_DIR = Path(__file__).resolve().parent / "data" / "scenes"
_SCENE_RE = re.compile(r"^FloorPlan(\d+)(?:_physics)?$")


def list_scenes() -> list[str]:
    """Return the names of all vendored scenes, in numeric order."""
    names = [p.name[: -len(".json.gz")] for p in SCENE_DIR.glob("FloorPlan*.json.gz")]
    return sorted(names, key=lambda n: int(_SCENE_RE.match(n).group(1)))  # type: ignore[union-attr]


def normalize_scene_name(name: str) -> str:
    """``FloorPlan1_physics`` → ``FloorPlan1``; raise ValueError naming close matches for unknown scenes."""
    m = _SCENE_RE.match(str(name).strip())
    if m:
        canonical = f"FloorPlan{int(m.group(1))}"
        if (SCENE_DIR / f"{canonical}.json.gz").exists():
            return canonical
    close = difflib.get_close_matches(str(name), list_scenes(), n=5)
    hint = f" Did you mean {', '.join(close)}?" if close else ""
    raise ValueError(
        f"unknown scene {name!r}: valid scenes are FloorPlan1-30, 201-230, 301-330, 401-430.{hint}"
    )


@functools.lru_cache(maxsize=None)
def _load_raw(name: str) -> dict[str, Any]:
    with gzip.open(SCENE_DIR / f"{name}.json.gz", "rt", encoding="utf-8") as fh:
        return json.load(fh)


def json_copy(value: Any) -> Any:
    """A deep copy of JSON-shaped data (dicts, lists, scalars), several times faster than ``copy.deepcopy``.

    Anything else is handed to ``copy.deepcopy``; unlike it, a list or dict reached twice is copied twice
    (JSON data has no shared parts).

    >>> md = {"objects": [{"position": {"x": 1.0}, "receptacleObjectIds": None, "visible": True}]}
    >>> c = json_copy(md)
    >>> c == md and c["objects"][0]["position"] is not md["objects"][0]["position"]
    True
    """
    if type(value) is dict or type(value) is list:
        try:  # marshal's C round trip copies plain containers of scalars about 1.5x as fast as the walk below
            return marshal.loads(marshal.dumps(value))
        except ValueError:  # a subclass or another type inside: walk it
            pass
    return _json_copy(value)


def _json_copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: v if v is None or type(v) in _SCALARS else _json_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [v if v is None or type(v) in _SCALARS else _json_copy(v) for v in value]
    if value is None or type(value) in _SCALARS:
        return value
    return copy.deepcopy(value)


_SCALARS = frozenset({str, int, float, bool})


def scene_objects_raw(name: str) -> list[dict[str, Any]]:
    """The vendored objects of a canonical scene name, shared and read-only (copy before changing them)."""
    return _load_raw(name)["objects"]


def load_scene_metadata(name: str) -> dict[str, Any]:
    """Return ``{"sceneName": name, "objects": [...]}`` for a scene (a fresh deep copy each call)."""
    canonical = normalize_scene_name(name)
    raw = _load_raw(canonical)
    return {"sceneName": canonical, "ai2thor_version": raw.get("ai2thor_version"), "objects": json_copy(raw["objects"])}
