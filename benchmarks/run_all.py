"""Run every benchmark with one command, each figure against its baseline measured in the same run.

    python benchmarks/run_all.py [--quick] [--json out/bench.json]

Benchmarks (each a standalone script; this runs each in a fresh process so none inherits
another's caches or memory):

=====================  =========================================  =====================================
script                 figure                                     baseline in the same run
=====================  =========================================  =====================================
bench_load.py          warm SDT.load() (TBox snapshot)            rdflib Turtle parse + add (today's path)
bench_ca.py            C_a latency median/p95, rdflib & oxigraph  a dict lookup of the same fact
bench_graph.py         ActionSearch Graph build time per scene    copying the same graph into networkx
bench_sync.py          SDT sync time per step (field-level delta) object-level delta; full rebuild
bench_emulator.py      emulator step time                         a dict copy of one object
bench_episode.py       episode wall time and per-stage split      the ALFRED expert replay of the task
bench_episode_ab.py    the episode target (paper tasks, faults)   a baseline git revision, alternating
bench_throughput.py    episodes/s over the 345 instructions       1 worker (vs 2 workers)
bench_memory.py        peak RSS and tracemalloc peak              the interpreter with imports only
bench_planning.py      planning step per task, gbfs and FD        the old template planner; its episodes
=====================  =========================================  =====================================

Not run here: ``bench_episode_instructions.py`` counts the instructions an episode executes under
valgrind (about 6 minutes, and valgrind must be installed), against a baseline git revision: the
episode ratio on a machine too busy for wall times to mean anything.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

# (name, script, full-run args, --quick args, writes --json)
BENCHES: tuple[tuple[str, str, list[str], list[str], bool], ...] = (
    ("load", "bench_load.py", ["--n", "15"], ["--n", "3"], True),
    ("ca", "bench_ca.py", ["--n", "3000"], ["--n", "300"], False),
    ("graph", "bench_graph.py", ["--paper-tasks", "14"], ["--per-object", "3", "--scenes", "FloorPlan1,FloorPlan201", "--paper-tasks", "2"], True),
    ("sync", "bench_sync.py", ["--cycles", "20"], ["--cycles", "3"], True),
    ("emulator", "bench_emulator.py", ["--n", "2000"], ["--n", "200"], False),
    ("episode", "bench_episode.py", [], ["--limit", "4"], True),
    ("episode_ab", "bench_episode_ab.py", ["--rounds", "3"], ["--rounds", "1"], True),
    ("throughput", "bench_throughput.py", [], ["--limit", "20"], True),
    ("memory", "bench_memory.py", [], ["--episodes", "3"], True),
    ("planning", "bench_planning.py", ["--per-type", "10"], ["--per-type", "1", "--no-fd", "--no-episodes"], True),
)


def machine() -> dict[str, Any]:
    """CPU model, cores and Python: the context every figure needs."""
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (0.0, 0.0, 0.0)
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "load_avg_at_start": [round(x, 2) for x in load]}


def run_one(script: str, args: list[str], json_out: Path | None) -> tuple[int, str, float]:
    cmd = [sys.executable, str(HERE / script), *args] + (["--json", str(json_out)] if json_out else [])
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
    return p.returncode, (p.stdout + (p.stderr if p.returncode else "")).rstrip(), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sample sizes (a smoke run, not for the README)")
    ap.add_argument("--only", default=None, help="comma list of benchmark names: " + ",".join(b[0] for b in BENCHES))
    ap.add_argument("--json", default=None, help="write every figure and the machine as JSON")
    a = ap.parse_args(argv)
    only = set(a.only.split(",")) if a.only else None
    info = machine()
    cmdline = "python benchmarks/run_all.py" + (" --quick" if a.quick else "") + (f" --only {a.only}" if a.only else "")
    print(f"machine: {info['cpu']}, {info['cores']} cores, Python {info['python']}, load {info['load_avg_at_start']}")
    print(f"command: {cmdline}\n")
    results: dict[str, Any] = {"machine": info, "command": cmdline, "benchmarks": {}}
    failed = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, script, full, quick, writes_json in BENCHES:
            if only and name not in only:
                continue
            out = Path(tmp) / f"{name}.json" if writes_json else None
            rc, text, dt = run_one(script, quick if a.quick else full, out)
            print(f"== {name} ({script}, {dt:.1f} s)\n{text}\n")
            entry: dict[str, Any] = {"script": script, "returncode": rc, "seconds": dt, "output": text}
            if out is not None and out.exists():
                entry["figures"] = json.loads(out.read_text())
            results["benchmarks"][name] = entry
            if rc:
                failed.append(name)
    if a.json:
        p = Path(a.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(results, indent=1))
        print(f"figures written to {p}")
    if failed:
        print(f"FAILED: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
