"""The initial state of an ALFRED trajectory rebuilt on the 5.0.0 scene, and the id mapping."""
from __future__ import annotations

from collections import Counter

import pytest

from sim.alfred.ids import make_object_id, thor_type
from sim.alfred.initial_state import IdMapper, agent_pose_from_init_action, build_initial_state, teleport_action
from sim.alfred.tasks import find_task, iter_paper_tasks, load_compact_valid_seen


def _by_id(md: dict) -> dict:
    return {o["objectId"]: o for o in md["objects"]}


def test_every_pose_becomes_an_object_with_alfreds_id_and_position() -> None:
    t = find_task("pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17")
    st = build_initial_state(t)
    objs = _by_id(st.metadata)
    for p in t.scene.object_poses:
        oid = make_object_id(thor_type(p["objectName"].split("_")[0]), p["position"])  # Glassbottle → Bottle
        assert oid in objs
        assert objs[oid]["position"] == pytest.approx(p["position"])


def test_duplicated_alfred_names_share_one_5_0_0_name() -> None:
    t = load_compact_valid_seen()[0]  # AlarmClock scene: Mug_291e6e8a appears twice
    st = build_initial_state(t)
    mugs = [o for o in st.metadata["objects"] if o["objectType"] == "Mug"]
    assert len(mugs) == sum(p["objectName"].startswith("Mug_") for p in t.scene.object_poses) == 3
    assert len({m["name"] for m in mugs}) == 1


def test_5_0_0_instances_of_posed_types_are_replaced_not_kept() -> None:
    t = find_task("pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17")
    st = build_initial_state(t)
    n_posed = Counter(thor_type(p["objectName"].split("_")[0]) for p in t.scene.object_poses)
    n_have = Counter(o["objectType"] for o in st.metadata["objects"])
    for typ, n in n_posed.items():
        assert n_have[typ] == n
    assert "WineBottle|-01.38|+00.76|+02.20" in st.removed  # the 5.0.0 bottle


def test_containment_is_consistent_both_ways() -> None:
    st = build_initial_state(find_task("pick_clean_then_place_in_recep-ButterKnife-None-Drawer-30"))
    objs = _by_id(st.metadata)
    posed = {p.object_id for p in st.placed}
    assert posed
    for o in objs.values():
        for p in (o.get("parentReceptacles") or []) if o["objectId"] in posed else []:
            assert o["objectId"] in objs[p]["receptacleObjectIds"]
        for c in o.get("receptacleObjectIds") or []:
            if c in posed:
                assert o["objectId"] in (objs[c]["parentReceptacles"] or [])


def test_objects_go_where_alfreds_expert_found_them() -> None:
    """The expert opens a receptacle right before picking from it; everything else it picks up
    lies on an open surface. Measured over all 251 trajectories (toilets excepted: their lid is
    openable, the tank top is not a container)."""
    agree = total = 0
    for t in load_compact_valid_seen():
        st = build_initial_state(t)
        objs, mapper = _by_id(st.metadata), IdMapper(st.metadata)
        seen, prev = set(), None
        for a in t.low_actions:
            if a.is_navigation:
                continue
            if a.action == "PickupObject" and a.object_id not in seen and a.object_id in objs:
                seen.add(a.object_id)
                parent = (objs[a.object_id]["parentReceptacles"] or [None])[0]
                pobj = objs.get(parent) if parent else None
                if prev is not None and prev.action == "OpenObject":
                    ok = parent == mapper.map(prev.object_id).thor_id
                else:
                    ok = not (pobj and pobj["openable"] and pobj["objectType"] != "Toilet")
                agree += ok
                total += 1
            prev = a
    assert total > 300
    assert agree / total >= 0.95, f"{agree}/{total}"


def test_paper_task_9_bottle_starts_on_the_dining_table() -> None:
    ins = next(i for i in iter_paper_tasks() if i.paper_task_id == 9)
    st = build_initial_state(ins.task)
    bottle = st.object("WineBottle|+01.45|+00.89|+02.69")
    assert bottle["parentReceptacles"][0].startswith("DiningTable|")
    assert bottle["parentReceptacles"][-1].startswith("Floor|")


def test_toggles_set_the_lamp_off() -> None:
    t = load_compact_valid_seen()[0]
    assert t.scene.object_toggles == ({"isOn": False, "objectType": "DeskLamp"},)
    st = build_initial_state(t)
    lamps = [o for o in st.metadata["objects"] if o["objectType"] == "DeskLamp"]
    assert lamps and all(o["isToggled"] is False for o in lamps)
    assert st.toggled == [o["objectId"] for o in lamps]


def test_dirty_and_empty_dirties_every_dirtyable_and_empties_every_fillable() -> None:
    t = find_task("pick_clean_then_place_in_recep-ButterKnife-None-Drawer-30")
    assert t.scene.dirty_and_empty
    st = build_initial_state(t)
    dirtyable = [o for o in st.metadata["objects"] if o["dirtyable"]]
    fillable = [o for o in st.metadata["objects"] if o["canFillWithLiquid"]]
    assert dirtyable and all(o["isDirty"] for o in dirtyable)
    assert fillable and all(not o["isFilledWithLiquid"] and o["fillLiquid"] is None for o in fillable)


def test_without_dirty_and_empty_the_scene_states_are_kept() -> None:
    t = find_task("pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17")
    assert not t.scene.dirty_and_empty
    st = build_initial_state(t)
    assert st.dirtied == [] and st.emptied == []


def test_init_action_becomes_a_5x_teleport_and_the_agent_entry() -> None:
    ia = {"action": "TeleportFull", "horizon": 30, "rotateOnTeleport": True, "rotation": 90, "x": 0.25, "y": 0.9009992, "z": 1.0}
    pose = agent_pose_from_init_action(ia)
    assert pose == {"position": {"x": 0.25, "y": 0.9009992, "z": 1.0}, "rotation": {"x": 0.0, "y": 90.0, "z": 0.0}, "horizon": 30.0, "standing": True}
    act = teleport_action(ia)
    assert act["action"] == "TeleportFull" and "rotateOnTeleport" not in act and act["standing"] is True
    st = build_initial_state(load_compact_valid_seen()[0])
    assert st.metadata["agent"]["position"] == pose["position"]
    assert st.metadata["agent"]["cameraHorizon"] == 30.0


def test_id_mapper_resolves_verbatim_near_and_reports_unmapped() -> None:
    st = build_initial_state(find_task("pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17"))
    m = IdMapper(st.metadata)
    assert m.map("Fridge|-01.30|+00.01|+00.99").method == "verbatim"
    near = m.map("DiningTable|-01.21|+00.78|+02.46")  # ALFRED's id carries the table-top height
    assert near.thor_id == "DiningTable|-01.18|+00.01|+02.41" and near.method == "near"
    assert m.map("Cart|-03.21|+00.00|+00.15").method == "unmapped"
    assert "no Cart" in m.map("Cart|-03.21|+00.00|+00.15").reason


def test_id_mapping_covers_all_but_the_missing_objects_of_valid_seen() -> None:
    methods: Counter = Counter()
    unmapped = []
    for t in load_compact_valid_seen():
        m = IdMapper(build_initial_state(t).metadata)
        for a in t.low_actions:
            for oid in (a.object_id, a.receptacle_object_id):
                if oid and "Sliced_" not in oid:
                    r = m.map(oid)
                    methods[r.method] += 1
                    if r.thor_id is None:
                        unmapped.append((t.floor_plan, oid.split("|")[0]))
    assert sorted(set(unmapped)) == [("FloorPlan305", "Dresser"), ("FloorPlan401", "Cart")]
    assert methods["verbatim"] > methods["near"] > methods["far"]
