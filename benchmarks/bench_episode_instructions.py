"""Instructions per episode against a baseline revision, counted by valgrind: a measure a busy machine cannot blur.

Wall time on a shared machine moved 1.26x between two runs of one revision; the instructions the
interpreter executes move by well under 1 %. Each side runs twice under ``valgrind --tool=cachegrind
--cache-sim=no``, in a fresh process with the same ``PYTHONHASHSEED``: once up to the evaluation's
once-per-process preload (imports, SDT load, warm-up), once through the whole evaluation. The
difference, divided by the number of episodes, is what an episode costs. The episodes of both sides
are checked identical, as in ``bench_episode_ab.py``.

Instructions are not time (a cache miss costs more than an add), so this is the ratio to report
where wall time cannot be trusted, beside, not instead of, ``bench_episode_ab.py`` on idle cores.

    python benchmarks/bench_episode_instructions.py [--baseline REV] [--ours REV] [--suite paper-table1 --limit N]
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import finish  # noqa: E402
from bench_episode_ab import BASELINE, _export, episode_arguments  # noqa: E402

# run inside one tree: "preload" stops before the first episode, "all" runs the evaluation
_RUNNER = r"""
import hashlib, json, sys
from planner.evaluation import _preload, build_jobs, evaluate, load_suite, make_config, without_timings
kw, part = json.loads(sys.argv[1]), sys.argv[2]
cfg = make_config(**kw)
if part == "preload":
    build_jobs(cfg, load_suite(cfg))
    _preload()
    print(json.dumps({"episodes": 0}))
else:
    res = evaluate(cfg)
    digest = hashlib.sha256(json.dumps(without_timings(res["tasks"]), sort_keys=True, default=str).encode()).hexdigest()
    print(json.dumps({"episodes": len(res["tasks"]), "success": sum(bool(t["metrics"]["success"]) for t in res["tasks"]),
                      "digest": digest}))
"""
_REFS = re.compile(r"I\s+refs:\s+([\d,]+)")


def _count(tree: Path, kw: dict[str, Any], part: str, seed: str, tmp: Path) -> tuple[int, dict[str, Any]]:
    """(instructions the process executed, what the runner printed)."""
    env = dict(os.environ, PYTHONHASHSEED=seed, PYTHONPATH=str(tree))
    cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=no", f"--cachegrind-out-file={tmp / 'cg.out'}",
           sys.executable, "-c", _RUNNER, json.dumps(kw), part]
    p = subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True, text=True)
    m = _REFS.search(p.stderr)
    if m is None:
        raise RuntimeError(f"valgrind printed no instruction count:\n{p.stderr[-2000:]}")
    return int(m.group(1).replace(",", "")), json.loads(p.stdout.strip().splitlines()[-1])


def run(baseline: str = BASELINE, suite: str = "paper-table1", goal: str = "oracle", faults: str = "paper",
        setups: str = "replanner", limit: int | None = None, seed: str = "0", ours: str | None = None) -> dict[str, Any]:
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed: this benchmark counts instructions with valgrind's cachegrind")
    kw: dict[str, Any] = {"suite": suite, "goal": goal, "faults": faults, "setups": setups}
    if limit:
        kw["limit"] = limit
    out: dict[str, Any] = {"config": kw, "baseline_rev": baseline, "ours_rev": ours, "hash_seed": seed}
    with tempfile.TemporaryDirectory() as tmp_s, tempfile.TemporaryDirectory() as mine:
        tmp = Path(tmp_s)
        # a revision of ours is exported too: the checkout may change during the minutes this runs
        trees = {"ours": _export(ours, Path(mine)) if ours else ROOT, "baseline": _export(baseline, tmp)}
        digests = set()
        for name, tree in trees.items():
            base, _ = _count(tree, kw, "preload", seed, tmp)
            whole, res = _count(tree, kw, "all", seed, tmp)
            digests.add(res["digest"])
            out[name] = {"preload_instructions": base, "run_instructions": whole, "episodes": res["episodes"],
                         "succeeded": res["success"], "per_episode": (whole - base) / max(1, res["episodes"])}
    out["identical_episodes"] = len(digests) == 1
    out["ratio_per_episode"] = out["ours"]["per_episode"] / out["baseline"]["per_episode"]
    return out


def report(r: dict[str, Any]) -> str:
    c = r["config"]
    out = [f"Instructions per episode (valgrind cachegrind): suite {c['suite']}, goal {c['goal']}, faults {c['faults']}, "
           f"setup {c['setups']}" + (f", first {c['limit']}" if c.get("limit") else "") + f"; PYTHONHASHSEED={r['hash_seed']}"]
    for name, label in (("ours", f"ours {r['ours_rev']}" if r.get("ours_rev") else "this checkout"),
                        ("baseline", f"baseline {r['baseline_rev']}")):
        s = r[name]
        out.append(f"  {label:24s} {s['per_episode'] / 1e6:8.1f} M instructions per episode   "
                   f"(preload {s['preload_instructions'] / 1e9:.2f} G)   success {s['succeeded']}/{s['episodes']}")
    out.append(f"  ours / baseline: {r['ratio_per_episode']:.3f}x; identical episodes: {r['identical_episodes']}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = episode_arguments(__doc__.splitlines()[0])
    ap.add_argument("--ours", default=None, help="a git revision to measure instead of this checkout")
    a = ap.parse_args(argv)
    return finish(run(a.baseline, a.suite, a.goal, a.faults, a.setups, a.limit, a.hash_seed, a.ours), report, a.json)


if __name__ == "__main__":
    sys.exit(main())
