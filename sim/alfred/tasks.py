"""Loading ALFRED tasks: real ``traj_data.json`` files and the vendored compact valid_seen set.

One type, :class:`AlfredTask`, covers both sources. A task is keyed ``"<task>/<trial>"``
exactly like ALFRED's split files (``pick_cool_then_place_in_recep-WineBottle-None-DiningTable-17/
trial_T20190908_024426_412044``); an instruction is a task plus a ``repeat_idx`` into its
annotations.

>>> tasks = load_compact_valid_seen()
>>> len(tasks), tasks[0].split
(251, 'valid_seen')
>>> paper = list(iter_paper_tasks())
>>> paper[8].paper_task_id, paper[8].annotation.task_desc
(9, 'Set a chilled bottle of wine on the table.')
"""
from __future__ import annotations

import functools
import gzip
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

DATA_DIR = Path(__file__).resolve().parent.parent / "data" / "alfred"
COMPACT_VALID_SEEN = DATA_DIR / "alfred_valid_seen_compact.json.gz"
CHC_MANIFEST = DATA_DIR / "alfred_valid_seen_chc_manifest.json"
PAPER_TASKS = DATA_DIR / "paper_table1_tasks.json"
SPLIT_FILE = DATA_DIR / "oct21_valid_seen_split.json"

TASK_TYPES: tuple[str, ...] = (
    "pick_and_place_simple",
    "pick_two_obj_and_place",
    "look_at_obj_in_light",
    "pick_clean_then_place_in_recep",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_and_place_with_movable_recep",
)
# Short names used on CLIs (``--types clean,heat,cool``).
TASK_TYPE_SHORT: dict[str, str] = {
    "simple": "pick_and_place_simple",
    "two": "pick_two_obj_and_place",
    "look": "look_at_obj_in_light",
    "clean": "pick_clean_then_place_in_recep",
    "heat": "pick_heat_then_place_in_recep",
    "cool": "pick_cool_then_place_in_recep",
    "movable": "pick_and_place_with_movable_recep",
}


@dataclass(frozen=True)
class Annotation:
    """One human instruction for a trajectory (``turk_annotations.anns[repeat_idx]``)."""

    repeat_idx: int
    task_desc: str
    high_descs: tuple[str, ...] = ()


@dataclass(frozen=True)
class LowAction:
    """One expert low-level action, in ALFRED's 2.1.0 form.

    ``action`` is ALFRED's discrete name (``MoveAhead_25``, ``LookDown_15``, ``PickupObject``…);
    for PutObject ``object_id`` is the held object and ``receptacle_object_id`` the receptacle.
    """

    high_idx: int
    action: str
    object_id: str | None = None
    receptacle_object_id: str | None = None

    @property
    def is_navigation(self) -> bool:
        return self.object_id is None

    @property
    def target_id(self) -> str | None:
        """The object the action is applied to in 5.x terms (the receptacle for PutObject)."""
        return self.receptacle_object_id if self.action == "PutObject" else self.object_id


@dataclass(frozen=True)
class SceneInit:
    """``traj_data['scene']``: what ALFRED restores before the first step."""

    floor_plan: str
    object_poses: tuple[Mapping[str, Any], ...]
    object_toggles: tuple[Mapping[str, Any], ...]
    dirty_and_empty: bool
    init_action: Mapping[str, Any]
    scene_num: int | None = None
    random_seed: int | None = None


@dataclass(frozen=True)
class AlfredTask:
    """One ALFRED trajectory with its annotations and expert plan."""

    key: str  # "<task>/<trial>"
    split: str | None
    task_type: str
    pddl_params: Mapping[str, Any]
    scene: SceneInit
    annotations: tuple[Annotation, ...]
    high_pddl: tuple[Mapping[str, Any], ...]
    low_actions: tuple[LowAction, ...]
    source: str = ""  # file path, or "compact" for the vendored set

    @property
    def task_name(self) -> str:
        return self.key.split("/")[0]

    @property
    def trial_id(self) -> str:
        return self.key.split("/")[-1]

    @property
    def floor_plan(self) -> str:
        return self.scene.floor_plan

    def annotation(self, repeat_idx: int) -> Annotation:
        """The annotation with this ``repeat_idx``; IndexError naming the valid range otherwise."""
        if not 0 <= repeat_idx < len(self.annotations):
            raise IndexError(f"{self.key}: repeat_idx {repeat_idx} out of range 0..{len(self.annotations) - 1}")
        return self.annotations[repeat_idx]

    def to_traj_dict(self) -> dict[str, Any]:
        """The fields ALFRED's ``env/tasks.py`` reads (``task_type``, ``pddl_params``, ``plan``)."""
        return {
            "task_type": self.task_type,
            "pddl_params": dict(self.pddl_params),
            "scene": {"floor_plan": self.scene.floor_plan},
            "plan": {"high_pddl": list(self.high_pddl)},
        }


@dataclass(frozen=True)
class AlfredInstruction:
    """A task with one chosen annotation (what a planner is asked to solve)."""

    task: AlfredTask
    repeat_idx: int
    paper_task_id: int | None = None
    paper: Mapping[str, Any] = field(default_factory=dict)  # the paper's Table 1 numbers

    @property
    def annotation(self) -> Annotation:
        return self.task.annotation(self.repeat_idx)

    @property
    def instruction(self) -> str:
        return self.annotation.task_desc

    @property
    def key(self) -> str:
        return f"{self.task.key}#{self.repeat_idx}"


# ---------------------------------------------------------------------------- parsing


def task_name_from_params(task_type: str, pddl_params: Mapping[str, Any], scene_num: int | str) -> str:
    """Rebuild ALFRED's task directory name (``<type>-<obj>-<mrecep>-<parent|toggle>-<scene>``)."""
    obj = str(pddl_params.get("object_target") or "None") + ("Sliced" if pddl_params.get("object_sliced") else "")
    mrecep = pddl_params.get("mrecep_target") or "None"
    last = pddl_params.get("parent_target") or pddl_params.get("toggle_target") or "None"
    return f"{task_type}-{obj}-{mrecep}-{last}-{scene_num}"


def _annotations(traj: Mapping[str, Any]) -> tuple[Annotation, ...]:
    anns = (traj.get("turk_annotations") or {}).get("anns") or []
    return tuple(
        Annotation(i, str(a.get("task_desc", "")).strip(), tuple(a.get("high_descs") or ())) for i, a in enumerate(anns)
    )


def _low_action_from_raw(a: Mapping[str, Any]) -> LowAction:
    """A ``plan.low_actions`` entry of a real traj_data.json (api_action + discrete_action)."""
    api = a.get("api_action") or {}
    disc = (a.get("discrete_action") or {}).get("action") or api.get("action")
    return LowAction(int(a.get("high_idx", 0)), str(disc), api.get("objectId"), api.get("receptacleObjectId"))


def _low_action_from_compact(a: Mapping[str, Any]) -> LowAction:
    return LowAction(int(a.get("high_idx", 0)), str(a["action"]), a.get("objectId"), a.get("receptacleObjectId"))


def _scene(s: Mapping[str, Any]) -> SceneInit:
    return SceneInit(
        floor_plan=str(s["floor_plan"]),
        object_poses=tuple(s.get("object_poses") or ()),
        object_toggles=tuple(s.get("object_toggles") or ()),
        dirty_and_empty=bool(s.get("dirty_and_empty")),
        init_action=dict(s.get("init_action") or {}),
        scene_num=s.get("scene_num"),
        random_seed=s.get("random_seed"),
    )


def task_from_traj(traj: Mapping[str, Any], key: str | None = None, split: str | None = None, source: str = "") -> AlfredTask:
    """Build an :class:`AlfredTask` from a real ``traj_data.json`` dict (``plan.low_actions`` form)
    or from a compact record (top-level ``low_actions``/``high_pddl``)."""
    for k in ("task_type", "pddl_params", "scene"):
        if k not in traj:
            raise ValueError(f"not an ALFRED trajectory ({source or 'dict'}): missing {k!r}")
    plan = traj.get("plan")
    if plan is not None:
        high = tuple(plan.get("high_pddl") or ())
        low = tuple(_low_action_from_raw(a) for a in plan.get("low_actions") or ())
    else:
        high = tuple(traj.get("high_pddl") or ())
        low = tuple(_low_action_from_compact(a) for a in traj.get("low_actions") or ())
    scene = _scene(traj["scene"])
    if key is None:
        key = traj.get("task")  # compact records carry the key
    if key is None:
        scene_num = scene.scene_num if scene.scene_num is not None else scene.floor_plan.replace("FloorPlan", "")
        key = f"{task_name_from_params(traj['task_type'], traj['pddl_params'], scene_num)}/{traj.get('task_id', 'trial')}"
    return AlfredTask(
        key=str(key),
        split=split or traj.get("split"),
        task_type=str(traj["task_type"]),
        pddl_params=dict(traj["pddl_params"]),
        scene=scene,
        annotations=_annotations(traj),
        high_pddl=high,
        low_actions=low,
        source=source,
    )


def load_traj_file(path: str | Path, split: str | None = None) -> AlfredTask:
    """Load one ``traj_data.json``. The key comes from ``<task>/<trial>/traj_data.json`` when the
    file sits in ALFRED's layout, else it is rebuilt from the trajectory's own fields."""
    p = Path(path)
    with p.open(encoding="utf-8") as fh:
        traj = json.load(fh)
    key = None
    trial_dir, task_dir = p.parent, p.parent.parent
    if trial_dir.name.startswith("trial_") and task_dir.name.count("-") >= 4:
        key = f"{task_dir.name}/{trial_dir.name}"
        if split is None:
            split = task_dir.parent.name or None
    return task_from_traj(traj, key=key, split=split, source=str(p))


def iter_alfred_dir(path: str | Path) -> Iterator[AlfredTask]:
    """Yield tasks under a path: a single file, a split dir (``<split>/<task>/<trial>/traj_data.json``),
    a task dir, or a ``json_2.1.0`` root (every split below it). Sorted by key."""
    p = Path(path)
    if p.is_file():
        yield load_traj_file(p)
        return
    if not p.is_dir():
        raise FileNotFoundError(f"ALFRED data not found: {p} (expected a traj_data.json or a json_2.1.0 split directory)")
    files = sorted(p.rglob("traj_data.json"))
    if not files:  # loose files such as tests/data/alfred_raw/*traj_data.json
        files = sorted(f for f in p.glob("*.json") if f.name.endswith("traj_data.json"))
    if not files:
        raise FileNotFoundError(f"no traj_data.json under {p}")
    tasks = [load_traj_file(f) for f in files]
    yield from sorted(tasks, key=lambda t: t.key)


@functools.lru_cache(maxsize=1)
def _compact_records() -> tuple[Mapping[str, Any], ...]:
    with gzip.open(COMPACT_VALID_SEEN, "rt", encoding="utf-8") as fh:
        return tuple(json.load(fh))


@functools.lru_cache(maxsize=1)
def _compact_tasks() -> tuple[AlfredTask, ...]:
    return tuple(task_from_traj(r, split="valid_seen", source="compact") for r in _compact_records())


def load_compact_valid_seen() -> list[AlfredTask]:
    """All 251 vendored valid_seen trajectories (ALFRED @ f91f4c0, MIT), in file order."""
    return list(_compact_tasks())


def load_tasks(split: str = "valid_seen", alfred_dir: str | Path | None = None) -> list[AlfredTask]:
    """Tasks of a split: from ``alfred_dir`` (a json_2.1.0 root or split dir) when given, else the
    vendored compact set (valid_seen only)."""
    if alfred_dir is not None:
        root = Path(alfred_dir)
        if (root / split).is_dir():
            root = root / split
        return list(iter_alfred_dir(root))
    if split != "valid_seen":
        raise ValueError(
            f"split {split!r} is not vendored (only valid_seen is); pass --alfred-dir pointing at ALFRED's json_2.1.0"
        )
    return load_compact_valid_seen()


def task_index(tasks: Iterable[AlfredTask]) -> dict[str, AlfredTask]:
    return {t.key: t for t in tasks}


def find_task(key: str, tasks: Iterable[AlfredTask] | None = None) -> AlfredTask:
    """Look a task up by ``<task>/<trial>`` (or by a unique prefix / trial id)."""
    pool = list(tasks) if tasks is not None else load_compact_valid_seen()
    exact = [t for t in pool if t.key == key]
    if exact:
        return exact[0]
    partial = [t for t in pool if t.key.startswith(key) or t.trial_id == key]
    if len(partial) == 1:
        return partial[0]
    if not partial:
        raise KeyError(f"unknown ALFRED task {key!r}")
    raise KeyError(f"ambiguous ALFRED task {key!r}: {len(partial)} matches, e.g. {partial[0].key}")


def iter_paper_tasks(tasks: Sequence[AlfredTask] | None = None) -> Iterator[AlfredInstruction]:
    """The paper's 14 Table 1 tasks, each on its trajectory and exact annotation, with its numbers."""
    with PAPER_TASKS.open(encoding="utf-8") as fh:
        rows = json.load(fh)
    index = task_index(tasks if tasks is not None else load_compact_valid_seen())
    for row in rows:
        task = index[row["task"]]
        paper = {k: v for k, v in row.items() if k.startswith("paper_")}
        yield AlfredInstruction(task, int(row["repeat_idx"]), int(row["paper_task_id"]), paper)


def iter_chc_instances(
    types: Iterable[str] | None = None, tasks: Sequence[AlfredTask] | None = None
) -> Iterator[AlfredInstruction]:
    """The 345 valid_seen clean/heat/cool instructions (manifest order); ``types`` filters by
    short (``clean``) or full task-type name."""
    wanted = {TASK_TYPE_SHORT.get(t, t) for t in types} if types else None
    with CHC_MANIFEST.open(encoding="utf-8") as fh:
        rows = json.load(fh)
    index = task_index(tasks if tasks is not None else load_compact_valid_seen())
    for row in rows:
        if wanted and row["task_type"] not in wanted:
            continue
        yield AlfredInstruction(index[row["task"]], int(row["repeat_idx"]))


def iter_instructions(tasks: Iterable[AlfredTask], types: Iterable[str] | None = None) -> Iterator[AlfredInstruction]:
    """Every (task, annotation) pair of a task list, optionally filtered by task type."""
    wanted = {TASK_TYPE_SHORT.get(t, t) for t in types} if types else None
    for t in tasks:
        if wanted and t.task_type not in wanted:
            continue
        for a in t.annotations:
            yield AlfredInstruction(t, a.repeat_idx)
