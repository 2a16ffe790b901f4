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


def _plan(seed: str) -> list:
    env = {**os.environ, "PYTHONHASHSEED": seed}
    out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_same_task_gives_the_same_plan_under_two_hash_seeds():
    # paper task 13 planned differently with seeds 0 and 1 while atoms were numbered in set order
    assert _plan("0") == _plan("1")
