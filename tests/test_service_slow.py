"""Slow and heavy work is stopped and frees its worker; cheap requests keep answering meanwhile.

A live server with 4 workers runs 4 x 4 = 16 queries that never finish by themselves;
/health and a cheap ASK must answer within 1 s while they run, and each slow one must
end with 408 within its limit + 1 s. An update that times out is never committed.
The same runs against ``sdt serve --store sparql:`` over a real ``oxigraph serve`` (skipped
only where the binary is missing): there the worker is freed by closing its connection and
the server stops the query at its own ``--timeout-s``.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Iterator

import httpx
import pytest

from sdt_kg import SDT
from sdt_kg.service import Limits, create_app
from sim.scenes import load_scene_metadata
from tests.proc_utils import served_in_thread

LIMIT_S = 5.0
WORKERS = 4
TOKEN = "slow-test-token"
# a triple cross product of ~10k triples: never yields a row, so only a kill stops it
SLOW = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }"


@pytest.fixture(scope="module")
def sdt() -> SDT:
    s = SDT.load()
    s.load_scene(load_scene_metadata("FloorPlan1"), graph="FloorPlan1")
    return s


@pytest.fixture(scope="module")
def app(sdt: SDT):  # type: ignore[no-untyped-def]
    return create_app(sdt, update_token=TOKEN, limits=Limits(query_timeout_s=LIMIT_S, workers=WORKERS))


@pytest.fixture(scope="module")
def live(app) -> Iterator[str]:  # type: ignore[no-untyped-def]
    if app.state.sandbox is None:
        pytest.skip("this platform cannot fork query workers (the thread fallback cannot stop a running query)")
    with served_in_thread(app) as url:
        yield url


CHEAP = {"query": "ASK { sdt:Fridge sdt:accepts sdt:Apple }"}


def _cheap_requests(live: str, requests: list[tuple[str, Any, Any]]) -> list[float]:
    """Seconds each cheap request took while the slow ones run; each must answer 200."""
    took: list[float] = []
    with httpx.Client(base_url=live, timeout=10) as c:
        for path, params, body in requests:
            t0 = time.monotonic()
            r = c.post(path, json=body) if body else c.get(path, params=params)
            took.append(time.monotonic() - t0)
            assert r.status_code == 200, r.text
    return took


def _join_all_408(threads: list[threading.Thread], results: list[tuple[int, float]], n: int, cheap: list[float]) -> None:
    for t in threads:
        t.join(LIMIT_S + 30)
    assert max(cheap) < 1.0, cheap
    assert len(results) == n and all(code == 408 for code, _ in results), results


def test_slow_queries_end_with_408_while_cheap_ones_and_health_answer_within_1s(live: str, app) -> None:  # type: ignore[no-untyped-def]
    n = WORKERS * 4
    results: list[tuple[int, float]] = []
    t_start = time.monotonic()

    def slow() -> None:
        r = httpx.get(live + "/sparql", params={"query": SLOW}, timeout=LIMIT_S + 30)
        results.append((r.status_code, time.monotonic()))

    threads = [threading.Thread(target=slow) for _ in range(n)]
    for t in threads:
        t.start()
    while len(app.state.sandbox.children) < n and not results and time.monotonic() - t_start < 2 * LIMIT_S:
        time.sleep(0.01)
    t_running = time.monotonic()  # the slow queries have their workers (16 forks on 2 busy cores take a moment)
    time.sleep(0.3)
    cheap = _cheap_requests(live, [("/health", None, None), ("/sparql", CHEAP, None), ("/health", None, None), ("/sparql", CHEAP, None)])
    _join_all_408(threads, results, n, cheap)
    assert max(end for _, end in results) - t_running < LIMIT_S + 1.0, [end - t_running for _, end in results]
    time.sleep(0.2)
    h = httpx.get(live + "/sparql", params={"query": "ASK {}"}, timeout=5)
    assert h.status_code == 200  # the workers are free again


def test_an_update_that_times_out_is_never_committed(live: str, sdt: SDT) -> None:
    before = len(sdt.store)
    upd = ("INSERT { GRAPH <urn:slow> { <urn:x> <urn:n> ?n } } WHERE { SELECT (COUNT(*) AS ?n) "
           "WHERE { GRAPH ?g1 { ?a ?b ?c } GRAPH ?g2 { ?d ?e ?f } GRAPH ?g3 { ?g ?h ?i } } }")  # updates see no union
    r = httpx.post(live + "/sparql", data={"update": upd}, headers={"Authorization": f"Bearer {TOKEN}"},
                   timeout=LIMIT_S + 30)
    assert r.status_code == 408
    time.sleep(1.0)  # the dry run's worker was killed: nothing is left to commit later
    assert len(sdt.store) == before
    assert "urn:slow" not in {str(g) for g in sdt.store.graphs()}


def test_a_query_over_its_memory_budget_is_413_and_the_server_lives(live: str) -> None:
    bomb = ("SELECT ?x WHERE { BIND(\"aaaaaaaa\" AS ?x0) " + " ".join(
        f"BIND(CONCAT(?x{i}, ?x{i}) AS ?x{i + 1})" for i in range(40)) + " BIND(?x40 AS ?x) }")
    r = httpx.get(live + "/sparql", params={"query": bomb}, timeout=LIMIT_S + 30)
    assert r.status_code in (408, 413) and "Traceback" not in r.text  # stopped by its budget or its limit
    assert httpx.get(live + "/health", timeout=5).status_code == 200


def test_check_states_are_private_and_freed(live: str, sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    next(o for o in md["objects"] if o["objectType"] == "Apple")["isPickedUp"] = True
    before = len(sdt.store)
    seen: list[int] = []
    stop = threading.Event()

    def count_graphs() -> None:  # a concurrent reader must never see a request's private state
        while not stop.is_set():
            r = httpx.get(live + "/sparql", params={"query": "SELECT (COUNT(DISTINCT ?g) AS ?n) WHERE { GRAPH ?g {} }"},
                          timeout=10)
            seen.append(int(r.json()["results"]["bindings"][0]["n"]["value"]))

    t = threading.Thread(target=count_graphs)
    t.start()
    try:
        with httpx.Client(base_url=live, timeout=10) as c:
            for _ in range(10):
                r = c.post("/check", json={"action": "PutObject", "object": "Apple", "target": "CounterTop",
                                           "scene": "mine", "state": md})
                assert r.status_code == 200 and r.json()["scene"] == "mine"
    finally:
        stop.set()
        t.join(10)
    assert len(sdt.store) == before and "mine" not in sdt.scenes()
    assert seen and len(set(seen)) == 1  # the graph count never changed


# ------------------------------------------------------------- the same against a shared Oxigraph server


# Oxigraph checks its cancellation on storage reads: this one reads storage at every step, so the
# server stops it soon after its --timeout-s (SLOW, one scan then an in-memory loop, runs on far longer)
SLOW_REMOTE = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?d ?x ?y }"


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process, from /proc (Linux)."""
    import os

    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.fixture(scope="module")
def remote(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Any, Any]]:
    """(service URL, app, oxigraph process): `sdt serve --store sparql:` over a real `oxigraph serve`.

    The server runs with the request timeout docs/SERVICE.md recommends (the service's limit + 1 s).
    """
    from sdt_kg.remote_store import open_remote
    from tests.proc_utils import oxigraph_served

    with oxigraph_served(tmp_path_factory.mktemp("oxigraph-slow"), "--timeout-s", str(int(LIMIT_S) + 1)) as (url, proc):
        s = SDT.load(backend=open_remote(url))
        s.load_scene(load_scene_metadata("FloorPlan1"), graph="FloorPlan1")
        app = create_app(s, update_token=TOKEN, limits=Limits(query_timeout_s=LIMIT_S, workers=WORKERS))
        assert app.state.sandbox is None  # a remote store: thread workers, freed by closing their connection
        with served_in_thread(app) as live_url:
            yield live_url, app, proc
        s.store.close()


def test_slow_queries_on_a_remote_store_end_with_408_free_their_workers_and_stop_on_the_server(
        remote: tuple[str, Any, Any]) -> None:
    import sys

    live, _, proc = remote
    n = WORKERS * 4
    results: list[tuple[int, float]] = []

    def slow() -> None:
        with httpx.Client(timeout=LIMIT_S + 30) as c:  # made before the clock starts (it loads CA certificates)
            t0 = time.monotonic()
            r = c.get(live + "/sparql", params={"query": SLOW_REMOTE})
            results.append((r.status_code, time.monotonic() - t0))  # each one's own time, from its request

    threads = [threading.Thread(target=slow) for _ in range(n)]
    t_running = time.monotonic()
    for t in threads:
        t.start()
    time.sleep(1.0)  # every slow query is on the server by now
    cheap = _cheap_requests(live, [("/health", None, None), ("/sparql", CHEAP, None),
                                   ("/check", None, {"action": "OpenObject", "object": "Fridge", "scene": "FloorPlan1"}),
                                   ("/sparql", CHEAP, None)])
    _join_all_408(threads, results, n, cheap)
    assert max(took for _, took in results) < LIMIT_S + 1.0, [took for _, took in results]
    with httpx.Client(base_url=live, timeout=10) as c:  # every worker is free again: no 429 for a burst
        codes = [c.get("/sparql", params={"query": "ASK {}"}).status_code for _ in range(WORKERS * 4)]
    assert codes == [200] * len(codes)
    if sys.platform.startswith("linux"):  # the server stops them too (its --timeout-s): it goes idle
        idle = False
        deadline = time.monotonic() + 30
        while not idle and time.monotonic() < deadline:
            before = _cpu_seconds(proc.pid)
            time.sleep(1.0)
            idle = _cpu_seconds(proc.pid) - before < 0.2  # 16 running queries would keep a core busy
        assert idle, "the Oxigraph server still computes the abandoned queries"
        print(f"remote: cheap max {max(cheap):.2f} s, slowest 408 after {max(took for _, took in results):.2f} s "
              f"(limit {LIMIT_S:g} s), server idle at {time.monotonic() - t_running:.1f} s")
