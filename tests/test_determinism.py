"""An episode's plan does not depend on the interpreter's string hash seed."""
from __future__ import annotations

import json
import os
import subprocess
import sys

_SCRIPT = """
import json
from planner.solver import solve
from sim.alfred.tasks import iter_paper_tasks
task = {p.paper_task_id: p for p in iter_paper_tasks()}[13]
ep = solve(task, faults="paper", goal="oracle")
print(json.dumps([s.grounded for s in ep.steps]))
"""

_MOVABLE = """
import json
from planner.solver import solve
from sim.alfred.tasks import AlfredInstruction, load_compact_valid_seen
task = next(t for t in load_compact_valid_seen() if t.key.startswith("pick_and_place_with_movable_recep-AppleSliced-Pan-CounterTop-8"))
ep = solve(AlfredInstruction(task, 0), goal="oracle")
print(json.dumps([s.grounded for s in ep.steps]))
"""


def _plan(seed: str, script: str = _SCRIPT) -> list:
    env = {**os.environ, "PYTHONHASHSEED": seed}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_same_task_gives_the_same_plan_under_two_hash_seeds():
    # paper task 13 planned differently with seeds 0 and 1 while atoms were numbered in set order
    assert _plan("0") == _plan("1")


def test_the_heuristic_breaks_ties_the_same_way_under_any_hash_seed():
    # its "does not hold" atoms were tuples with a string: the relaxed plan (and so the knife taken) followed the seed
    assert _plan("1", _MOVABLE) == _plan("2", _MOVABLE)
