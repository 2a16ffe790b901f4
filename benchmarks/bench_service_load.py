"""Load on `sdt serve`: 16 and 64 concurrent clients, a mix of SELECT, ASK and /check.

    python benchmarks/bench_service_load.py                       # 5 s per client count, 1 round
    python benchmarks/bench_service_load.py --duration 30 --rounds 3 --json out/load.json
    python benchmarks/bench_service_load.py --shared-store        # sdt serve --store sparql: over oxigraph serve

Starts `sdt serve --scene FloorPlan1 --reasoner none` on a free loopback port (a separate
process, so its RSS is the server's alone), then for each round and each client count runs
that many client threads, each with its own keep-alive connection, for ``--duration``
seconds. Reports throughput, p50/p99 latency, errors (anything but 200) and the server's RSS
before and after each round. The baseline in the same run is one client alone.
The clients run on the same machine as the server, so they share its cores. With
``--shared-store`` the SDT lives in a temporary ``oxigraph serve --location DIR --timeout-s 11``
(the setup docs/SERVICE.md recommends) and the service reaches it with ``--store sparql:URL``;
the RSS is then the service's, the Oxigraph server's is reported beside it.
"""
from __future__ import annotations

import argparse
import os
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from benchmarks._report import finish  # noqa: E402

MIX: list[tuple[str, str, dict[str, Any]]] = [
    ("select", "GET", {"url": "/sparql", "params": {"query": "SELECT ?d WHERE { sdt:Mug sdt:affords ?d } ORDER BY ?d"}}),
    ("ask", "GET", {"url": "/sparql", "params": {"query": "ASK { sdt:Fridge sdt:accepts sdt:Apple }"}}),
    ("check", "POST", {"url": "/check", "json": {"action": "OpenObject", "object": "Fridge"}}),
    ("check", "POST", {"url": "/check", "json": {"action": "PutObject", "object": "Apple", "target": "Fridge"}}),
]


def _rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _pct(xs: list[float], p: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(p / 100 * (len(s) - 1))))] if s else float("nan")


def _start(store: str = "memory") -> tuple[subprocess.Popen, str]:
    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "planner.cli", "serve", "--scene", "FloorPlan1", "--reasoner", "none",
                             "--store", store, "--port", str(port), "--log-level", "warning"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            sys.exit(f"sdt serve exited with {proc.returncode}")
        try:
            if httpx.get(url + "/health", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.2)
    proc.kill()
    sys.exit("sdt serve did not start within 120 s")


def _load(url: str, clients: int, duration: float, seed: int) -> dict[str, Any]:
    import httpx

    lat: list[float] = []
    errors: dict[str, int] = {}
    lock = threading.Lock()
    # clients are made before the clock starts: an httpx client costs tens of ms of CPU to create
    conns = [httpx.Client(base_url=url, timeout=30) for _ in range(clients)]
    ready = threading.Barrier(clients + 1)
    stop_at = 0.0

    def client(i: int) -> None:
        rnd = random.Random(seed * 1000 + i)
        mine: list[float] = []
        bad: dict[str, int] = {}
        ready.wait()
        with conns[i] as c:
            while time.monotonic() < stop_at:
                _, method, kw = rnd.choice(MIX)
                t0 = time.perf_counter()
                try:
                    r = c.request(method, **kw)
                    key = None if r.status_code == 200 else str(r.status_code)
                except httpx.HTTPError as exc:
                    key = type(exc).__name__
                mine.append(time.perf_counter() - t0)
                if key:
                    bad[key] = bad.get(key, 0) + 1
        with lock:
            lat.extend(mine)
            for k, v in bad.items():
                errors[k] = errors.get(k, 0) + v

    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    for t in threads:
        t.start()
    t0 = time.monotonic()
    stop_at = t0 + duration
    ready.wait()
    for t in threads:
        t.join()
    wall = time.monotonic() - t0
    return {"clients": clients, "requests": len(lat), "throughput_rps": len(lat) / wall,
            "p50_ms": _pct(lat, 50) * 1e3, "p99_ms": _pct(lat, 99) * 1e3, "errors": errors,
            "error_count": sum(errors.values())}


def run(duration: float, rounds: int, counts: list[int], shared_store: bool = False) -> dict[str, Any]:
    oxigraph = tmp = None
    store = "memory"
    if shared_store:
        from benchmarks.bench_remote_store import _start_server

        oxigraph, ox_url, tmp = _start_server(memory=False)
        store = "sparql:" + ox_url
    proc, url = _start(store)
    try:
        _load(url, 4, 1.0, 0)  # warm-up
        baseline = _load(url, 1, min(duration, 5.0), 1)
        out: list[dict[str, Any]] = []
        for rnd in range(rounds):
            for n in counts:
                before = _rss_mib(proc.pid)
                ox_before = _rss_mib(oxigraph.pid) if oxigraph else None
                r = _load(url, n, duration, 2 + rnd)
                r.update(round=rnd + 1, rss_before_mib=before, rss_after_mib=_rss_mib(proc.pid))
                if oxigraph:
                    r.update(oxigraph_rss_before_mib=ox_before, oxigraph_rss_after_mib=_rss_mib(oxigraph.pid))
                out.append(r)
        return {"duration_s": duration, "rounds": rounds, "baseline_one_client": baseline, "runs": out,
                "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end",
                "server": f"sdt serve --scene FloorPlan1 --reasoner none --store {store}"}
    finally:
        for p in (proc, oxigraph):
            if p is None:
                continue
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        if tmp:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)


def _report(r: dict[str, Any]) -> str:
    b = r["baseline_one_client"]
    lines = [f"{r['server']} under load ({r['machine']}, clients on the same machine), {r['duration_s']:g} s per run",
             f"  baseline, 1 client : {b['throughput_rps']:.0f} req/s  p50 {b['p50_ms']:.1f} ms  p99 {b['p99_ms']:.1f} ms"
             f"  errors {b['error_count']}"]
    for x in r["runs"]:
        lines.append(f"  round {x['round']}, {x['clients']:>2} clients: {x['throughput_rps']:.0f} req/s  "
                     f"p50 {x['p50_ms']:.1f} ms  p99 {x['p99_ms']:.1f} ms  errors {x['error_count']} {x['errors'] or ''}  "
                     f"RSS {x['rss_before_mib']:.0f} -> {x['rss_after_mib']:.0f} MiB"
                     + (f" (oxigraph {x['oxigraph_rss_before_mib']:.0f} -> {x['oxigraph_rss_after_mib']:.0f} MiB)"
                        if "oxigraph_rss_before_mib" in x else "")
                     + f"  ({x['requests']} requests)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="seconds per client count (default 5; the issue's runs: 30)")
    ap.add_argument("--rounds", type=int, default=1, help="rounds over the client counts (default 1; 3 shows RSS growth)")
    ap.add_argument("--clients", default="16,64", help="comma list of client counts (default 16,64)")
    ap.add_argument("--json", default=None, help="write the figures as JSON to this file")
    ap.add_argument("--shared-store", action="store_true",
                    help="serve the SDT from a temporary oxigraph serve (--store sparql:URL)")
    args = ap.parse_args(argv)
    return finish(run(args.duration, args.rounds, [int(x) for x in args.clients.split(",")], args.shared_store),
                  _report, args.json)


if __name__ == "__main__":
    sys.exit(main())
