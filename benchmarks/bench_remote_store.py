"""Added latency of the server path: C_a against ``oxigraph serve`` vs the embedded store.

    python benchmarks/bench_remote_store.py                   # starts a temporary oxigraph serve
    python benchmarks/bench_remote_store.py --url http://127.0.0.1:7878 --repeat 5 --json

For each C_a check (the same objectId-grounded triplets on FloorPlan1) it records the
wall time on the embedded pyoxigraph store and through the SPARQL protocol to the server,
alternating the two check by check, and prints median and p95 per check and the added
latency (remote minus embedded). Every server answer (validity, explanation, failed parts,
no-op note) must equal the embedded one, or the run fails. ``--storage both`` measures an
on-disk and an in-memory server in one run, each against the embedded store.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing


def _pct(xs: list[float], p: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(p / 100 * (len(s) - 1))))]


def _summary(xs: list[float]) -> dict[str, float]:
    return {"median_ms": statistics.median(xs) * 1e3, "p95_ms": _pct(xs, 95) * 1e3, "n": len(xs)}


def _start_server(memory: bool = False) -> tuple[subprocess.Popen, str, str]:
    binary = shutil.which("oxigraph") or str(Path(sys.executable).parent / "oxigraph")
    if not Path(binary).exists():
        sys.exit("the oxigraph server binary is missing: pip install oxigraph")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    tmp = tempfile.mkdtemp(prefix="sdt-bench-oxigraph-")
    where = [] if memory else ["--location", tmp]  # no --location: oxigraph's in-memory store
    # the configuration docs/SERVICE.md recommends: a request timeout one second over sdt serve's 10 s
    proc = subprocess.Popen([binary, "serve", *where, "--bind", f"127.0.0.1:{port}", "--timeout-s", "11"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    import httpx

    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            httpx.get(url + "/query", params={"query": "ASK {}"}, timeout=1)
            return proc, url, tmp
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    sys.exit("oxigraph serve did not start within 30 s")


def run(url: str | None, repeat: int, scene: str, memory: bool = False) -> dict[str, Any]:
    from sdt_kg import SDT
    from sdt_kg.remote_store import open_remote
    from sim.scenes import load_scene_metadata

    proc = tmp = None
    if url is None:
        proc, url, tmp = _start_server(memory)
    try:
        md = load_scene_metadata(scene)
        t0 = time.perf_counter()
        remote = SDT.load(backend=open_remote(url))
        remote.load_scene(md, graph=scene)
        remote_load = time.perf_counter() - t0
        t0 = time.perf_counter()
        local = SDT.load()
        local.load_scene(md, graph=scene)
        local_load = time.perf_counter() - t0
        ids = local.objects(scene)
        triplets = [(a, o, None) for a in ("PickupObject", "OpenObject", "ToggleObjectOn", "SliceObject") for o in ids]
        receptacles = [i for i in ids if local.object_type(i, scene) in ("Fridge", "CounterTop", "Microwave", "SinkBasin")]
        triplets += [("PutObject", o, r) for o in ids[:20] for r in receptacles if o != r]
        times: dict[str, list[float]] = {"embedded": [], "server": []}
        valid = 0
        for _ in range(repeat):
            for a, o, t in triplets:
                answers = {}
                for name, sdt in (("embedded", local), ("server", remote)):
                    t0 = time.perf_counter()
                    answers[name] = sdt.check(a, o, t, graph=scene)
                    times[name].append(time.perf_counter() - t0)
                if answers["embedded"].to_dict() != answers["server"].to_dict():
                    raise SystemExit(f"the server's C_a differs from the embedded one for {(a, o, t)}: "
                                     f"{answers['server'].to_dict()} != {answers['embedded'].to_dict()}")
                valid += answers["embedded"].valid
        emb, srv = _summary(times["embedded"]), _summary(times["server"])
        return {
            "scene": scene, "checks_per_backend": len(triplets) * repeat, "server": url,
            "answers_equal": True, "valid_checks": valid,
            "embedded": emb, "server_path": srv,
            "added_median_ms": srv["median_ms"] - emb["median_ms"], "added_p95_ms": srv["p95_ms"] - emb["p95_ms"],
            "ratio_median": srv["median_ms"] / emb["median_ms"], "server_storage": "memory" if memory else "disk",
            "load_s": {"embedded": local_load, "server": remote_load},
        }
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(10)
            shutil.rmtree(tmp, ignore_errors=True)  # type: ignore[arg-type]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", default=None, help="an existing Oxigraph server (default: start a temporary one)")
    ap.add_argument("--repeat", type=int, default=3, help="passes over the triplets (default 3)")
    ap.add_argument("--scene", default="FloorPlan1")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument("--storage", choices=("disk", "memory", "both"), default="disk",
                    help="the temporary server's storage: --location (disk, the documented default), "
                         "in-memory, or both in one run (default disk)")
    ap.add_argument("--memory", action="store_true", help="same as --storage memory")
    args = ap.parse_args(argv)
    storages = ["memory"] if args.memory else (["disk", "memory"] if args.storage == "both" else [args.storage])
    if args.url is not None:
        storages = storages[:1]  # an existing server has the storage it was started with
    results = [run(args.url, args.repeat, args.scene, s == "memory") for s in storages]
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 else results, indent=1))
        return 0
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for r in results:
        print(f"C_a on {r['scene']}, {r['checks_per_backend']} checks per backend "
              f"({r['valid_checks']} valid; every answer equal to the embedded one)")
        print(f"  embedded pyoxigraph : median {r['embedded']['median_ms']:.3f} ms  p95 {r['embedded']['p95_ms']:.3f} ms")
        print(f"  oxigraph serve      : median {r['server_path']['median_ms']:.3f} ms  p95 {r['server_path']['p95_ms']:.3f} ms")
        print(f"  added by the server : median {r['added_median_ms']:.3f} ms  p95 {r['added_p95_ms']:.3f} ms"
              f"  (server/embedded {r['ratio_median']:.1f}x, server storage: {r['server_storage']})")
        print(f"  load (TBox + scene) : embedded {r['load_s']['embedded']:.2f} s, server {r['load_s']['server']:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
