"""ALFRED on ai2thor 5.0.0: task loading, the rebuilt initial state, and id mapping.

>>> from sim.alfred import load_compact_valid_seen, build_initial_state
>>> task = load_compact_valid_seen()[0]
>>> state = build_initial_state(task)        # metadata for Emulator.reset(state.metadata)
>>> state.metadata["agent"]["cameraHorizon"]
30.0
"""
from sim.alfred.ids import fmt_coord, make_object_id, parse_object_id
from sim.alfred.initial_state import (
    IdMapper,
    IdMapping,
    InitialState,
    agent_pose_from_init_action,
    build_initial_state,
    teleport_action,
)
from sim.alfred.tasks import (
    AlfredInstruction,
    AlfredTask,
    Annotation,
    LowAction,
    SceneInit,
    find_task,
    iter_alfred_dir,
    iter_chc_instances,
    iter_instructions,
    iter_paper_tasks,
    load_compact_valid_seen,
    load_tasks,
    load_traj_file,
)

__all__ = [
    "AlfredInstruction", "AlfredTask", "Annotation", "IdMapper", "IdMapping", "InitialState", "LowAction", "SceneInit",
    "agent_pose_from_init_action", "build_initial_state", "find_task", "fmt_coord", "iter_alfred_dir",
    "iter_chc_instances", "iter_instructions", "iter_paper_tasks", "load_compact_valid_seen", "load_tasks",
    "load_traj_file", "make_object_id", "parse_object_id", "teleport_action",
]
