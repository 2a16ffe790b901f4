"""Helpers shared by the sdt_kg tests: edit ai2thor metadata the way a simulator step would."""
from __future__ import annotations

import copy
from typing import Any


def find(md: dict[str, Any], object_type: str) -> dict[str, Any]:
    """The first object of a type."""
    return next(o for o in md["objects"] if o["objectType"] == object_type)


def hold(md: dict[str, Any], object_id: str) -> dict[str, Any]:
    """A copy of ``md`` with the agent holding ``object_id`` (as PickupObject leaves it)."""
    md = copy.deepcopy(md)
    for o in md["objects"]:
        if o["objectId"] == object_id:
            o["isPickedUp"] = True
            o["parentReceptacles"] = None
        elif o.get("receptacleObjectIds") and object_id in o["receptacleObjectIds"]:
            o["receptacleObjectIds"] = [i for i in o["receptacleObjectIds"] if i != object_id]
    md["inventoryObjects"] = [{"objectId": object_id, "objectType": object_id.split("|")[0]}]
    return md


def set_state(md: dict[str, Any], object_id: str, **fields: Any) -> dict[str, Any]:
    """A copy of ``md`` with some fields of one object changed."""
    md = copy.deepcopy(md)
    for o in md["objects"]:
        if o["objectId"] == object_id:
            o.update(fields)
    return md
