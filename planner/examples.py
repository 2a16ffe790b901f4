"""Worked examples for LLM prompts, built from ALFRED valid_seen expert plans.

Each example is one expert trajectory turned into the paper's triplet format: the
``high_pddl`` plan with ``GotoLocation`` dropped (grounding navigates) and every other
step, including ALFRED's ``CleanObject``/``HeatObject``/``CoolObject`` macros, expanded
into the triplets of its low-level interaction actions.

>>> ex = examples_for("pick_cool_then_place_in_recep-Pan-None-StoveBurner-23/trial_T20190906_215856_374127", k=3)
>>> len(ex), sorted(ex[0])
(3, ['goal', 'instruction', 'task', 'task_type', 'triplets'])
>>> all(not e["task"].startswith("pick_cool_then_place_in_recep-Pan-None-StoveBurner-23/") for e in ex)
True
"""
from __future__ import annotations

import functools
import gzip
import json
import re
from pathlib import Path
from typing import Any, Iterable, Sequence

from planner.types import Goal, Triplet
from sim.alfred.tasks import COMPACT_VALID_SEEN

COMPACT_PATH = COMPACT_VALID_SEEN  # the vendored valid_seen trajectories (sim owns the data)

# Order in which task types are drawn when the caller names none: the clean/heat/cool
# tasks the evaluation runs come first, so k=3 gives one of each.
DEFAULT_TYPE_ORDER: tuple[str, ...] = (
    "pick_clean_then_place_in_recep",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_and_place_simple",
    "pick_and_place_with_movable_recep",
    "pick_two_obj_and_place",
    "look_at_obj_in_light",
)

# Low-level ALFRED actions that are interactions; everything else (MoveAhead_25, RotateLeft_90, …) is navigation.
_INTERACTIONS = frozenset(
    {"PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn", "ToggleObjectOff", "SliceObject"}
)
_SKIPPED_HIGH = frozenset({"GotoLocation", "NoOp"})
_PIECE_SUFFIX = re.compile(r"_\d+$")


@functools.lru_cache(maxsize=4)
def load_trajectories(path: str | Path = COMPACT_PATH) -> tuple[dict[str, Any], ...]:
    """Read the compact valid_seen file (one dict per trajectory); cached, so treat the result as read-only."""
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        return tuple(json.load(fh))


def object_type(object_id: str) -> str:
    """The AI2-THOR type of an ALFRED objectId.

    >>> object_type("Apple|-00.12|+00.84|+01.22|AppleSliced_1"), object_type("Sink|+00.94|+00.94|+02.65|SinkBasin")
    ('AppleSliced', 'SinkBasin')
    >>> object_type("Knife|+00.03|+00.82|+00.38")
    'Knife'
    """
    parts = object_id.split("|")
    if len(parts) > 4:  # a piece or sub-object: its type is the trailing name (AppleSliced_1, SinkBasin)
        return _PIECE_SUFFIX.sub("", parts[-1])
    return parts[0]


def triplets_from_trajectory(traj: dict[str, Any]) -> list[Triplet]:
    """The expert plan of one trajectory as triplets (navigation dropped, macros expanded)."""
    lows_by_step: dict[int, list[dict[str, Any]]] = {}
    for low in traj.get("low_actions", []):
        lows_by_step.setdefault(int(low["high_idx"]), []).append(low)
    out: list[Triplet] = []
    for step in traj["high_pddl"]:
        if step["discrete_action"]["action"] in _SKIPPED_HIGH:
            continue
        for low in lows_by_step.get(int(step["high_idx"]), []):
            if low["action"] not in _INTERACTIONS:
                continue  # look/rotate/move steps inside a macro are navigation too
            target = low.get("receptacleObjectId")
            out.append(Triplet(low["action"], object_type(low["objectId"]), object_type(target) if target else None))
    return out


def goal_from_pddl_params(pddl_params: dict[str, Any], task_type: str) -> Goal:
    """The goal an ALFRED trajectory checks (target type, required states, destination type).

    Read through the ontology exactly like the planner's oracle goal (``planner.goal.goal_from_pddl``):
    the task type's word ("heat") names a state by its label, slicing adds the object's transform state.

    >>> goal_from_pddl_params({"object_target": "Apple", "object_sliced": True, "parent_target": "DiningTable"},
    ...                       "pick_clean_then_place_in_recep").to_dict()
    {'object_type': 'Apple', 'states': ['Clean', 'Sliced'], 'destination_type': 'DiningTable'}
    """
    from planner.goal import goal_from_pddl  # the planner package, loaded on first use
    from planner.knowledge import Knowledge
    from planner.solver import default_sdt

    return goal_from_pddl(pddl_params, task_type, Knowledge.of(default_sdt()))


def example_from_trajectory(traj: dict[str, Any], ann: int = 0) -> dict[str, Any]:
    """One worked example: the annotation's instruction, the goal and the expert triplets."""
    anns = traj["turk_annotations"]["anns"]
    return {
        "task": traj["task"],
        "task_type": traj["task_type"],
        "instruction": anns[min(ann, len(anns) - 1)]["task_desc"].strip(),
        "goal": goal_from_pddl_params(traj["pddl_params"], traj["task_type"]).to_dict(),
        "triplets": [t.to_list() for t in triplets_from_trajectory(traj)],
    }


def _folder(task_key: str) -> str:
    # "pick_cool_...-Pan-None-StoveBurner-23/trial_T..." → the task folder; other trials of it solve the same task.
    return task_key.split("/", 1)[0]


def _normalize(text: str) -> str:
    return " ".join(re.findall(r"[a-z0-9]+", text.lower()))


def _is_excluded(traj: dict[str, Any], task_key: str | None, instruction: str | None) -> bool:
    if task_key:
        key = task_key.strip().strip("/")
        if key in (traj["task"], traj["task_id"]) or _folder(key) == _folder(traj["task"]):
            return True
    if instruction:
        wanted = _normalize(instruction)
        if any(_normalize(a["task_desc"]) == wanted for a in traj["turk_annotations"]["anns"]):
            return True
    return False


def examples_for(
    task_key: str | None,
    k: int = 3,
    task_type: str | None = None,
    *,
    exclude_instruction: str | None = None,
    trajectories: Iterable[dict[str, Any]] | None = None,
) -> list[dict[str, Any]]:
    """Return ``k`` worked examples from trajectories other than the one being solved.

    Excluded: the trajectory ``task_key`` names (its ``task`` path or ``task_id``), every other
    trial of the same task folder (same type, object, receptacle and scene), and any trajectory
    with an annotation equal to ``exclude_instruction``. The choice is deterministic and the same
    for most tasks (a fixed order by task type, then task key), so a cached prompt prefix is reused
    across episodes. ``task_type`` puts examples of that ALFRED type first; the rest round-robin
    over :data:`DEFAULT_TYPE_ORDER`. With ``task_type`` given, ``k - 1`` examples (at least one) are of that
    type and the rest of other types.
    """
    if k <= 0:
        return []
    pool = [t for t in (trajectories or load_trajectories()) if not _is_excluded(t, task_key, exclude_instruction)]
    by_type: dict[str, list[dict[str, Any]]] = {}
    for t in sorted(pool, key=lambda t: t["task"]):
        by_type.setdefault(t["task_type"], []).append(t)
    order: list[str] = [tt for tt in DEFAULT_TYPE_ORDER if tt in by_type]
    order += sorted(tt for tt in by_type if tt not in order)
    chosen: list[dict[str, Any]] = []
    if task_type and task_type in by_type:
        chosen = by_type[task_type][: max(1, k - 1)]  # mostly this type, still one other for contrast
        order.remove(task_type)
    queues = {tt: list(by_type[tt]) for tt in order}
    while len(chosen) < k and any(queues.values()):
        for tt in order:
            if queues[tt] and len(chosen) < k:
                chosen.append(queues[tt].pop(0))
    return [example_from_trajectory(t) for t in chosen[:k]]


def format_example(example: dict[str, Any]) -> str:
    """Render one example the way the prompt shows it (instruction, goal, triplets)."""
    goal = example["goal"]
    triplets = ", ".join(json.dumps(t) for t in example["triplets"])
    return (
        f"Task: {example['instruction']}\n"
        f"Goal: object_type={goal['object_type']}, states={goal['states']}, destination_type={goal['destination_type']}\n"
        f"Action-Triplets: [{triplets}]"
    )


def format_examples(examples: Sequence[dict[str, Any]]) -> str:
    return "\n\n".join(f"Example {i + 1}\n{format_example(e)}" for i, e in enumerate(examples))
