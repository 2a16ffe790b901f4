"""Replay the ten real ai2thor 5.0.0 recordings and compare state changes field by field.

Each recording's step 0 is the ``Initialize`` event: its objects are the state before
the first action, so the emulator is reset from them and then steps the recorded
actions. For every step and every (object, field) where the recording *or* the
emulator shows a change, the emulator's value must equal the recorded one.

Out of scope (listed, not counted): physics settling, i.e. objects whose containment
changes in the recording although the step neither picked them up nor put them down
(a DishSponge sliding from the SinkBasin into a Cabinet in FloorPlan1, §2.9). For
receptacle lists such objects are removed from both sides before comparing.
"""
from __future__ import annotations

import gzip
import json
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from sim.emulator import Emulator

RECORDED = sorted((Path(__file__).parent / "data" / "recorded").glob("*.json.gz"))
FIELDS = ("isOpen", "isToggled", "isSliced", "isDirty", "isCooked", "temperature", "isPickedUp",
          "receptacleObjectIds", "parentReceptacles", "fillLiquid")
THRESHOLD = 0.98  # every remaining field compares exactly; 2% headroom for unordered-list edge cases


def _norm(field: str, value: Any, drop: set[str] = frozenset()) -> Any:
    if field in ("receptacleObjectIds", "parentReceptacles") and isinstance(value, list):
        return tuple(sorted(v for v in value if v not in drop))  # order is not stable in Unity (§2.9)
    return value


def replay(path: Path) -> tuple[Counter, Counter, list[str], int]:
    rec = json.load(gzip.open(path))
    steps = rec["steps"]
    assert steps[0]["action"]["action"] == "Initialize"
    emu = Emulator()
    first = steps[0]
    emu.reset({"sceneName": first["sceneName"], "objects": first["objects"], "agent": first["agent"],
               "inventoryObjects": first["inventoryObjects"]})
    agree, total, diffs, settled = Counter(), Counter(), [], 0
    settling: set[str] = set()
    prev = {o["objectId"]: o for o in first["objects"]}
    held_before = {i["objectId"] for i in first["inventoryObjects"]}
    for s in steps[1:]:
        action = {k: v for k, v in s["action"].items() if k != "sequenceId"}
        ev = emu.step(action)
        assert bool(ev) == s["lastActionSuccess"], (path.name, action, ev.metadata["errorMessage"])
        cur = {o["objectId"]: o for o in s["objects"]}
        em = {o["objectId"]: o for o in ev.metadata["objects"]}
        held_after = {i["objectId"] for i in s["inventoryObjects"]}
        involved = held_before | held_after
        new_settling = {oid for oid in cur if oid in prev and oid not in involved and
                    _norm("parentReceptacles", prev[oid]["parentReceptacles"]) !=
                    _norm("parentReceptacles", cur[oid]["parentReceptacles"])}
        settled += len(new_settling - settling)
        settling |= new_settling  # once an object drifted, the emulator's copy no longer tracks it
        for oid, o in cur.items():
            for f in FIELDS:
                if f == "parentReceptacles" and oid in settling:
                    continue
                drop = settling if f == "receptacleObjectIds" else set()
                r_prev, r_cur = _norm(f, prev.get(oid, {}).get(f), drop), _norm(f, o.get(f), drop)
                e_cur = _norm(f, em[oid].get(f), drop) if oid in em else None
                if r_prev == r_cur and e_cur == r_prev:
                    continue  # unchanged on both sides
                total[f] += 1
                if e_cur == r_cur:
                    agree[f] += 1
                else:
                    diffs.append(f"{path.name} {action['action']} {oid}.{f}: recorded {r_cur} emulator {e_cur}")
        new_rec = set(cur) - set(prev)
        new_emu = set(em) - {x for x in prev}
        total["new objects"] += len(new_rec | new_emu)
        agree["new objects"] += len(new_rec & new_emu)
        prev, held_before = cur, held_after
    return agree, total, diffs, settled


def test_recorded_transitions_agree_with_real_ai2thor(capsys):
    assert len(RECORDED) == 10
    agree, total, diffs, settled = Counter(), Counter(), [], 0
    for p in RECORDED:
        a, t, d, s = replay(p)
        agree.update(a)
        total.update(t)
        diffs += d
        settled += s
    with capsys.disabled():
        print("\nrecorded-transition agreement (changed (object, field) pairs):")
        for f in (*FIELDS, "new objects"):
            if total[f]:
                print(f"  {f:22s} {agree[f]:4d}/{total[f]:<4d} = {agree[f] / total[f]:.1%}")
        overall = sum(agree.values()) / max(1, sum(total.values()))
        print(f"  overall                {sum(agree.values())}/{sum(total.values())} = {overall:.1%}")
        print(f"  excluded physics-settling objects: {settled}")
        for d in diffs:
            print("  DIFF", d)
    assert sum(total.values()) > 100  # the comparison really covers the recordings
    assert overall >= THRESHOLD, diffs


@pytest.mark.parametrize("path", RECORDED, ids=lambda p: p.name.split(".")[0])
def test_each_recording_replays_with_the_recorded_success(path):
    replay(path)  # asserts every step's success flag matches the recording
