"""Episode wall time against a baseline revision of this repository, in the same run.

The episode target of the speed issue: the paper's 14 Table 1 tasks, oracle goal, the paper's
faults, setup replanner (``sdt eval --suite paper-table1 --goal oracle --faults paper --setups
replanner``), median ≤ 50 ms and p95 ≤ 150 ms. Each round runs that evaluation once with this
checkout and once with ``--baseline`` (a git revision, exported with ``git archive`` into a
temporary directory), each in a fresh process, alternating which goes first. Both sides run with
the same ``PYTHONHASHSEED`` (set iteration order reaches the planner's tie-breaking), and the
episodes (success, steps, plans, everything but timings) are checked identical; a search that
ran out of its time budget reports its state count and seconds, which are masked.

    python benchmarks/bench_episode_ab.py [--baseline 03ef445] [--rounds 3] [--suite valid_seen-chc --limit 60]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import finish  # noqa: E402

BASELINE = "03ef445"  # the planner before this episode work (202 ms median, 458 ms p95 measured then)
TARGET_MEDIAN_S, TARGET_P95_S = 0.050, 0.150

# run inside one tree: its own planner package, the evaluation ``sdt eval`` runs
_RUNNER = r"""
import hashlib, json, re, sys
from planner.evaluation import evaluate, make_config, without_timings
kw = json.loads(sys.argv[1])
res = evaluate(make_config(**kw))
def mask(o):
    if isinstance(o, dict):
        return {k: mask(v) for k, v in o.items()}
    if isinstance(o, list):
        return [mask(v) for v in o]
    if isinstance(o, str):  # a search stopped by its time budget says how far it got
        return re.sub(r"\(\d+ states, [0-9.]+ s\)", "(N states, T s)", o)
    return o
episodes = json.dumps(mask(without_timings(res["tasks"])), sort_keys=True, default=str)
print(json.dumps({"walls": [t["episode"]["wall_time"] for t in res["tasks"]],
                  "success": [bool(t["metrics"]["success"]) for t in res["tasks"]],
                  "digest": hashlib.sha256(episodes.encode()).hexdigest()}))
"""


def _export(rev: str, into: Path) -> Path:
    """The tree of ``rev`` (committed files only) under ``into``."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev], check=True, capture_output=True).stdout
    tar = into / "tree.tar"
    tar.write_bytes(data)
    with tarfile.open(tar) as tf:
        tf.extractall(into / "tree")
    return into / "tree"


def _side(tree: Path, kw: dict[str, Any], seed: str) -> dict[str, Any]:
    env = dict(os.environ, PYTHONHASHSEED=seed, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", _RUNNER, json.dumps(kw)], cwd=tree, env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _stats(walls: list[float]) -> dict[str, float]:
    xs = sorted(walls)
    return {"median_s": statistics.median(xs), "p95_s": xs[int(0.95 * (len(xs) - 1))], "mean_s": sum(xs) / len(xs)}


def run(baseline: str = BASELINE, rounds: int = 3, suite: str = "paper-table1", goal: str = "oracle",
        faults: str = "paper", setups: str = "replanner", limit: int | None = None, seed: str = "0") -> dict[str, Any]:
    kw: dict[str, Any] = {"suite": suite, "goal": goal, "faults": faults, "setups": setups}
    if limit:
        kw["limit"] = limit
    sides: dict[str, list[dict[str, Any]]] = {"ours": [], "baseline": []}
    loads: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"ours": ROOT, "baseline": _export(baseline, Path(tmp))}
        for r in range(rounds):
            order = ("ours", "baseline") if r % 2 == 0 else ("baseline", "ours")
            for name in order:
                loads.append(os.getloadavg()[0])
                t0 = time.perf_counter()
                res = _side(trees[name], kw, seed)
                res["process_s"] = time.perf_counter() - t0
                sides[name].append(res)
    loads.append(os.getloadavg()[0])
    out: dict[str, Any] = {"config": kw, "baseline_rev": baseline, "rounds": rounds, "hash_seed": seed,
                           "load_average_1min": {"min": min(loads), "max": max(loads)}}
    for name, runs in sides.items():
        per_round = [_stats(x["walls"]) for x in runs]
        out[name] = {"median_s": statistics.median(s["median_s"] for s in per_round),
                     "p95_s": statistics.median(s["p95_s"] for s in per_round),
                     "mean_s": statistics.median(s["mean_s"] for s in per_round),
                     "episodes": len(runs[0]["walls"]), "succeeded": sum(runs[0]["success"]),
                     "per_round": per_round}
    digests = {x["digest"] for runs in sides.values() for x in runs}
    out["identical_episodes"] = len(digests) == 1
    out["ratio_median"] = out["ours"]["median_s"] / out["baseline"]["median_s"]
    out["ratio_p95"] = out["ours"]["p95_s"] / out["baseline"]["p95_s"]
    out["ratio_mean"] = out["ours"]["mean_s"] / out["baseline"]["mean_s"]
    out["target_met"] = {"median": out["ours"]["median_s"] <= TARGET_MEDIAN_S, "p95": out["ours"]["p95_s"] <= TARGET_P95_S}
    return out


def report(r: dict[str, Any]) -> str:
    c = r["config"]
    la = r["load_average_1min"]
    out = [f"Episodes: suite {c['suite']}, goal {c['goal']}, faults {c['faults']}, setup {c['setups']}"
           + (f", first {c['limit']}" if c.get("limit") else "")
           + f"; {r['rounds']} alternating rounds, PYTHONHASHSEED={r['hash_seed']}; load average {la['min']:.1f}-{la['max']:.1f}"]
    for name, label in (("ours", "this checkout"), ("baseline", f"baseline {r['baseline_rev']}")):
        s = r[name]
        out.append(f"  {label:24s} median {1e3 * s['median_s']:7.1f} ms   p95 {1e3 * s['p95_s']:7.1f} ms   "
                   f"mean {1e3 * s['mean_s']:7.1f} ms   success {s['succeeded']}/{s['episodes']}")
    out.append(f"  ours / baseline: median {r['ratio_median']:.2f}x, p95 {r['ratio_p95']:.2f}x, mean {r['ratio_mean']:.2f}x; "
               f"identical episodes: {r['identical_episodes']}")
    out.append(f"  target median <= {1e3 * TARGET_MEDIAN_S:.0f} ms: {'met' if r['target_met']['median'] else 'not met'}; "
               f"p95 <= {1e3 * TARGET_P95_S:.0f} ms: {'met' if r['target_met']['p95'] else 'not met'} "
               "(absolute figures hold for idle cores only)")
    return "\n".join(out)


def episode_arguments(description: str) -> argparse.ArgumentParser:
    """The options of an episode benchmark against a baseline: which revision, which evaluation, where the figures go."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--baseline", default=BASELINE, help="a git revision of this repository")
    ap.add_argument("--suite", default="paper-table1")
    ap.add_argument("--goal", default="oracle")
    ap.add_argument("--faults", default="paper")
    ap.add_argument("--setups", default="replanner")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--hash-seed", default="0")
    ap.add_argument("--json", default=None)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = episode_arguments(__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    return finish(run(a.baseline, a.rounds, a.suite, a.goal, a.faults, a.setups, a.limit, a.hash_seed), report, a.json)


if __name__ == "__main__":
    sys.exit(main())
