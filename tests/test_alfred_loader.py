"""ALFRED task loading: real traj_data.json files, the compact valid_seen set, the paper's 14 tasks."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from sim.alfred.ids import fmt_coord, make_object_id, parse_object_id
from sim.alfred.tasks import (
    find_task,
    iter_alfred_dir,
    iter_chc_instances,
    iter_paper_tasks,
    load_compact_valid_seen,
    load_tasks,
    load_traj_file,
)

RAW = Path(__file__).parent / "data" / "alfred_raw"
RAW_FILES = sorted(RAW.glob("*traj_data.json"))


def _expected_key(path: Path) -> str:
    # files are named <split>__<task>__<trial>__traj_data.json
    _, task, trial, _ = path.name.split("__")
    return f"{task}/{trial}"


def test_three_raw_traj_files_load_with_their_alfred_keys() -> None:
    assert len(RAW_FILES) == 3
    for f in RAW_FILES:
        t = load_traj_file(f)
        assert t.key == _expected_key(f)  # rebuilt from task_type/pddl_params/scene_num + task_id
        assert t.annotations and all(a.task_desc for a in t.annotations)
        assert [a.repeat_idx for a in t.annotations] == list(range(len(t.annotations)))
        raw = json.loads(f.read_text())
        assert len(t.low_actions) == len(raw["plan"]["low_actions"])


def test_raw_putobject_keeps_the_2_1_0_held_and_receptacle_ids() -> None:
    t = load_traj_file(RAW_FILES[0])  # SoapBar → BathtubBasin (clean)
    puts = [a for a in t.low_actions if a.action == "PutObject"]
    assert puts[0].object_id == "SoapBar|-02.20|+00.81|+00.34"
    assert puts[0].receptacle_object_id == "Sink|-02.54|+00.66|+00.25|SinkBasin"
    assert puts[0].target_id == puts[0].receptacle_object_id  # the 5.x target is the receptacle


def test_raw_and_compact_records_of_the_same_trajectory_agree() -> None:
    compact = {t.key: t for t in load_compact_valid_seen()}
    for f in RAW_FILES:
        raw = load_traj_file(f)
        c = compact[raw.key]
        assert [(a.action, a.object_id, a.receptacle_object_id) for a in raw.low_actions] == [
            (a.action, a.object_id, a.receptacle_object_id) for a in c.low_actions
        ]
        assert raw.scene.object_poses == c.scene.object_poses
        assert [a.task_desc for a in raw.annotations] == [a.task_desc for a in c.annotations]


def test_alfred_directory_layout_gives_split_and_key(tmp_path: Path) -> None:
    for f in RAW_FILES:
        key = _expected_key(f)
        d = tmp_path / "json_2.1.0" / "valid_seen" / key
        d.mkdir(parents=True)
        shutil.copy(f, d / "traj_data.json")
    tasks = load_tasks("valid_seen", tmp_path / "json_2.1.0")
    assert sorted(t.key for t in tasks) == sorted(_expected_key(f) for f in RAW_FILES)
    assert {t.split for t in tasks} == {"valid_seen"}
    assert len(list(iter_alfred_dir(tmp_path / "json_2.1.0" / "valid_seen"))) == 3


def test_missing_directory_and_unvendored_split_fail_clearly(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="ALFRED data not found"):
        list(iter_alfred_dir(tmp_path / "nope"))
    with pytest.raises(ValueError, match="--alfred-dir"):
        load_tasks("valid_unseen")


def test_compact_valid_seen_has_251_trajectories_and_820_annotations() -> None:
    tasks = load_compact_valid_seen()
    assert len(tasks) == 251
    assert len({t.key for t in tasks}) == 251
    assert sum(len(t.annotations) for t in tasks) == 820
    assert {t.task_type for t in tasks} == {
        "pick_and_place_simple", "pick_two_obj_and_place", "look_at_obj_in_light", "pick_clean_then_place_in_recep",
        "pick_heat_then_place_in_recep", "pick_cool_then_place_in_recep", "pick_and_place_with_movable_recep",
    }


def test_paper_tasks_are_the_14_with_exact_annotations_and_numbers() -> None:
    rows = json.loads((Path(__file__).parents[1] / "sim" / "data" / "alfred" / "paper_table1_tasks.json").read_text())
    paper = list(iter_paper_tasks())
    assert [p.paper_task_id for p in paper] == list(range(1, 15))
    for p, row in zip(paper, rows):
        assert p.task.key == row["task"]
        assert p.repeat_idx == row["repeat_idx"]
        assert p.paper["paper_no_failure"] == row["paper_no_failure"]
    assert paper[2].instruction == "Place a rinsed knife inside a drawer."
    assert paper[8].task.pddl_params["object_target"] == "WineBottle"


def test_chc_manifest_gives_345_instructions_filterable_by_type() -> None:
    all_ = list(iter_chc_instances())
    assert len(all_) == 345
    cool = list(iter_chc_instances(["cool"]))
    assert cool and all(i.task.task_type == "pick_cool_then_place_in_recep" for i in cool)
    assert len(cool) < len(all_)


def test_find_task_by_prefix_and_unknown_key() -> None:
    t = find_task("pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17")
    assert t.floor_plan == "FloorPlan17"
    with pytest.raises(KeyError, match="unknown ALFRED task"):
        find_task("no-such-task")


@pytest.mark.parametrize(
    "value,text",
    [(-1.06499982, "-01.07"), (0.595, "+00.60"), (-0.004, "00.00"), (0.0, "+00.00"), (2.451, "+02.45"), (-4.295, "-04.30")],
)
def test_fmt_coord_matches_unity_float_formatting(value: float, text: str) -> None:
    assert fmt_coord(value) == text


def test_pose_derived_ids_match_every_expert_pickup_of_a_posed_object() -> None:
    """§4.1: ALFRED objectIds come from the poses (every non-slice pickup id of a posed type)."""
    missing = []
    for t in load_compact_valid_seen():
        ids = {make_object_id(p["objectName"].split("_")[0], p["position"]) for p in t.scene.object_poses}
        types = {p["objectName"].split("_")[0] for p in t.scene.object_poses}
        for a in t.low_actions:
            if a.action == "PickupObject" and "Sliced" not in a.object_id and a.object_id.split("|")[0] in types:
                if a.object_id not in ids:
                    missing.append(a.object_id)
    assert missing == []


def test_parse_object_id_handles_children_and_slices() -> None:
    p = parse_object_id("Apple|-00.35|+01.12|+03.85|AppleSliced_2")
    assert p is not None and p.is_slice and p.object_type == "AppleSliced" and p.base_id == "Apple|-00.35|+01.12|+03.85"
    assert parse_object_id("not an id") is None
