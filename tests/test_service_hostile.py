"""The service and the store API under hostile input: injection, federation, crashes, 500s.

Every hostile name or id goes to every route and to the store API; each must give a 4xx
with a message (never a 500, a trace or a dropped connection) and leave the store as it was.
The same corpus runs against a real ``oxigraph serve`` in tests/test_oxigraph_server.py.
"""
from __future__ import annotations

import logging
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any, Iterator
from urllib.parse import quote

import httpx
import pytest
from fastapi import APIRouter
from fastapi.testclient import TestClient
from rdflib import Literal, URIRef

from sdt_kg import SDT, SDTError
from sdt_kg.namespaces import InvalidNameError, check_graph_name, check_object_id, scene_graph, sparql_term
from sdt_kg.service import Limits, create_app
from sdt_kg.store import QueryRefused, RefusalReason
from sim.scenes import list_scenes, load_scene_metadata, normalize_scene_name
from tests.proc_utils import served_in_thread

TOKEN = "hostile-test-token"
ROOT = Path(__file__).resolve().parents[1]

HOSTILE_NAMES = [
    "FloorPlan1> ; DROP ALL ; CLEAR SILENT GRAPH <urn:x",
    "FloorPlan1>} ; DROP ALL ; INSERT DATA { GRAPH <urn:x> { <urn:a> <urn:b> <urn:c> } }",
    "FloorPlan1 ", " FloorPlan1", "Floor Plan1", "FloorPlan1\n", "FloorPlan1\x00", "FloorPlan1%20", "../../etc/passwd",
    "FloorPlan1\"", "FloorPlan1'", "FloorPlan1#frag", "FloorPlan1?x=1", "Ünïcødé", "<urn:x>", "x" * 65, "", "{}", "\\",
]
HOSTILE_IDS = [
    "Apple|+00.00|+00.00|+00.00> ; DROP ALL ; <urn:x",
    'Apple" . <urn:a> <urn:b> "c', "Apple|1|2|3\n} DROP ALL {", "}", "?object", "<urn:x>", "Apple\x00", "A" * 300,
]
HOSTILE_TYPES = ["Apple> ; DROP ALL", "Apple Pie", "", "Apple\"", "1Apple", "sdt:Apple"]


def _snapshot(sdt: SDT) -> tuple[int, set[str], list[str]]:
    return len(sdt.store), {str(g) for g in sdt.store.graphs()}, sorted(sdt.scenes())


def _state_with(key: str, value: Any) -> dict[str, Any]:
    md = load_scene_metadata("FloorPlan1")
    md["objects"][0][key] = value
    return md


def hostile_requests() -> Iterator[tuple[str, str, dict[str, Any]]]:
    """(label, method + path, httpx request kwargs) for every route with each hostile value."""
    for n in filter(None, HOSTILE_NAMES):  # (an empty scene or graph parameter means "not given")
        yield f"check scene {n!r}", "POST /check", {"json": {"action": "OpenObject", "object": "Fridge", "scene": n}}
        yield f"check state scene {n!r}", "POST /check", {
            "json": {"action": "OpenObject", "object": "Fridge", "scene": n, "state": load_scene_metadata("FloorPlan1")}}
        yield f"plan scene {n!r}", "POST /plan", {"json": {"instruction": "Open the fridge", "scene": n}}
        yield f"scene {n!r}", "GET /scenes/" + quote(n, safe=""), {}
        yield f"default-graph-uri {n!r}", "GET /sparql", {"params": {"query": "ASK {}", "default-graph-uri": n}}
        yield f"named-graph-uri {n!r}", "GET /sparql", {"params": {"query": "ASK {}", "named-graph-uri": n}}
    for i in HOSTILE_IDS:
        yield f"check object {i!r}", "POST /check", {"json": {"action": "PickupObject", "object": i}}
        yield f"check target {i!r}", "POST /check", {"json": {"action": "PutObject", "object": "Apple", "target": i}}
        yield f"state objectId {i!r}", "POST /check", {"json": {"action": "OpenObject", "object": "Fridge",
                                                                 "state": _state_with("objectId", i)}}
        yield f"state parent {i!r}", "POST /check", {"json": {"action": "OpenObject", "object": "Fridge",
                                                               "state": _state_with("parentReceptacles", [i])}}
    for t in HOSTILE_TYPES:
        yield f"state objectType {t!r}", "POST /check", {"json": {"action": "OpenObject", "object": "Fridge",
                                                                   "state": _state_with("objectType", t)}}
    for key, bad in (("isOpen", "yes"), ("isOpen", 1), ("openness", "wide"), ("parentReceptacles", "Fridge"),
                     ("position", {"x": "a"}), ("temperature", 3)):
        yield f"state {key}={bad!r}", "POST /check", {"json": {"action": "OpenObject", "object": "Fridge",
                                                                "state": _state_with(key, bad)}}
    yield "state objects not a list", "POST /check", {"json": {"action": "OpenObject", "state": {"objects": "x"}}}
    yield "state objects of strings", "POST /check", {"json": {"action": "OpenObject", "state": {"objects": ["x"]}}}
    yield "action injection", "POST /check", {"json": {"action": "OpenObject> ; DROP ALL", "object": "Fridge"}}
    yield "empty instruction", "POST /plan", {"json": {"instruction": "   ", "scene": "FloorPlan1"}}
    yield "empty instruction", "POST /plan", {"json": {"instruction": "", "scene": "FloorPlan1"}}


def build_app(sdt: SDT, **kw: Any):  # type: ignore[no-untyped-def]
    from planner.service_routes import plan_router

    boom = APIRouter()

    @boom.get("/boom")
    def _boom() -> None:  # a stand-in for a bug
        raise RuntimeError("a bug")

    return create_app(sdt, scene_loader=load_scene_metadata, scene_names=list_scenes,
                      scene_canonical=normalize_scene_name, update_token=TOKEN,
                      limits=kw.pop("limits", Limits(query_timeout_s=10, max_results=500)),
                      routers=[plan_router(), boom], **kw)


@pytest.fixture(scope="module")
def sdt() -> SDT:
    s = SDT.load()
    s.load_scene(load_scene_metadata("FloorPlan1"), graph="FloorPlan1")
    return s


@pytest.fixture(scope="module")
def client(sdt: SDT) -> TestClient:
    return TestClient(build_app(sdt), raise_server_exceptions=False)


@pytest.fixture(scope="module")
def live(sdt: SDT) -> Iterator[str]:
    with served_in_thread(build_app(sdt)) as url:
        yield url


def run_corpus(call: Any, sdt: SDT) -> list[str]:
    """Problems found sending the corpus through ``call(method, path, **kw) -> response``."""
    before = _snapshot(sdt)
    problems = []
    for label, route, kw in hostile_requests():
        method, path = route.split(" ", 1)
        r = call(method, path, **kw)
        body = r.text
        if not 400 <= r.status_code < 500:
            problems.append(f"{label}: {r.status_code} {body[:200]}")
        elif "Traceback" in body or "detail" not in r.json():
            problems.append(f"{label}: no message or a trace: {body[:200]}")
    if _snapshot(sdt) != before:
        problems.append(f"the store changed: {before} -> {_snapshot(sdt)}")
    return problems


# ------------------------------------------------------------------------ names and quoting


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_hostile_graph_names_are_refused_before_any_iri_is_built(name: str) -> None:
    with pytest.raises(InvalidNameError):
        check_graph_name(name)
    with pytest.raises(InvalidNameError):
        scene_graph(name)


@pytest.mark.parametrize("oid", HOSTILE_IDS)
def test_hostile_object_ids_break_the_ai2thor_grammar(oid: str) -> None:
    with pytest.raises(InvalidNameError):
        check_object_id(oid)


def test_every_vendored_object_id_fits_the_grammar() -> None:
    for name in ("FloorPlan1", "FloorPlan201", "FloorPlan301", "FloorPlan401"):
        for o in load_scene_metadata(name)["objects"]:
            check_object_id(o["objectId"])


@pytest.mark.parametrize("text", ['a"b', "a\\b", "a\nb\rc\td", '""" ; DROP ALL ; "', "\\u0022", "'"])
def test_quoted_literals_round_trip_through_a_sparql_parser(text: str) -> None:
    import pyoxigraph as ox

    q = f"SELECT ?x WHERE {{ BIND({sparql_term(Literal(text))} AS ?x) }}"
    rows = list(ox.Store().query(q))
    assert len(rows) == 1 and rows[0]["x"].value == text  # one literal, the same text: nothing escaped out


@pytest.mark.parametrize("iri", ["urn:a> ; DROP ALL ; <urn:b", "urn:a b", "urn:a\n", "urn:{x}", "relative", ""])
def test_hostile_iris_cannot_be_quoted(iri: str) -> None:
    with pytest.raises(InvalidNameError):
        sparql_term(URIRef(iri))


def test_the_store_api_refuses_hostile_names_and_stays_unchanged(sdt: SDT) -> None:
    before = _snapshot(sdt)
    md = load_scene_metadata("FloorPlan1")
    for n in filter(None, HOSTILE_NAMES):  # (an empty graph falls back to the metadata's sceneName)
        with pytest.raises(SDTError):
            sdt.load_scene(md, graph=n)
        with pytest.raises((SDTError, KeyError)):
            sdt.check("OpenObject", "Fridge", graph=n)
    for i in HOSTILE_IDS:
        with pytest.raises((SDTError, KeyError)):
            sdt.check("PickupObject", i, graph="FloorPlan1")
    for iri in ("urn:a> ; DROP ALL ; <urn:b", "urn:a b"):
        with pytest.raises((SDTError, ValueError)):
            sdt.store.add(URIRef(iri), [(URIRef("urn:s"), URIRef("urn:p"), Literal(1))])
    assert _snapshot(sdt) == before


def test_every_route_answers_the_hostile_corpus_with_4xx_and_leaves_the_store(client: TestClient, sdt: SDT) -> None:
    assert run_corpus(lambda m, p, **kw: client.request(m, p, **kw), sdt) == []


# ------------------------------------------------------------------------ crashes, federation


@pytest.mark.parametrize("query", [
    "SELECT * WHERE " + "{" * 5000 + "}" * 5000,
    "SELECT * WHERE { FILTER(" + "(" * 5000 + "1" + ")" * 5000 + ") }",
    "SELECT * WHERE { FILTER(" + "+".join(["1"] * 10000) + ") }",
    "SELECT * WHERE { ?s ?p ?o " + " ".join(["MINUS {?s ?p ?o}"] * 3000) + " }",
])
def test_deep_or_long_chained_queries_are_refused_before_parsing(client: TestClient, sdt: SDT, query: str) -> None:
    with pytest.raises(QueryRefused) as exc:
        sdt.select(query)
    assert exc.value.reason in (RefusalReason.TOO_DEEP, RefusalReason.TOO_COMPLEX)
    r = client.post("/sparql", content=query.encode(), headers={"Content-Type": "application/sparql-query"})
    assert r.status_code == 400 and "refused" in r.json()["detail"]
    assert client.get("/health").status_code == 200  # the process lives


def test_sdt_query_survives_a_deeply_nested_query() -> None:
    deep = "SELECT * WHERE " + "{" * 5000 + "}" * 5000
    p = subprocess.run([sys.executable, "-m", "planner.cli", "query", "--reasoner", "none", deep],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode > 0, p.stderr[-500:]  # an error exit, not a signal (SIGSEGV is -11)
    assert "nests brackets deeper" in p.stderr + p.stdout


class _Listener:
    """A loopback socket that records whether anyone connected (the SSRF target)."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.5)
        self.port = self.sock.getsockname()[1]

    def connected(self) -> bool:
        try:
            conn, _ = self.sock.accept()
            conn.close()
            return True
        except OSError:
            return False


@pytest.mark.parametrize("template", [
    "SELECT * WHERE {{ SERVICE <http://127.0.0.1:{port}/sparql> {{ ?s ?p ?o }} }}",
    "SELECT * WHERE {{ SERVICE SILENT <http://127.0.0.1:{port}/sparql> {{ ?s ?p ?o }} }}",
    "SELECT * WHERE {{ BIND(<http://127.0.0.1:{port}/> AS ?e) SERVICE ?e {{ ?s ?p ?o }} }}",
    "select * where {{ service <http://127.0.0.1:{port}/sparql> {{ ?s ?p ?o }} }}",
])
def test_service_clauses_are_refused_and_never_fetch(client: TestClient, template: str) -> None:
    target = _Listener()
    r = client.get("/sparql", params={"query": template.format(port=target.port)})
    assert r.status_code == 400 and "SERVICE" in r.json()["detail"] and "--allow-service" in r.json()["detail"]
    assert not target.connected()


def test_load_is_refused_even_with_the_update_token(client: TestClient, sdt: SDT) -> None:
    target = _Listener()
    before = _snapshot(sdt)
    r = client.post("/sparql", data={"update": f"LOAD <http://127.0.0.1:{target.port}/x> INTO GRAPH <urn:g>"},
                    headers={"Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 400 and "LOAD" in r.json()["detail"]
    assert not target.connected() and _snapshot(sdt) == before


def test_allow_service_lets_a_named_host_through_only(sdt: SDT) -> None:
    target = _Listener()
    c = TestClient(build_app(sdt, allow_service="127.0.0.1", limits=Limits(query_timeout_s=3)), raise_server_exceptions=False)
    r = c.get("/sparql", params={"query": f"SELECT * WHERE {{ SERVICE SILENT <http://127.0.0.1:{target.port}/q> {{ ?s ?p ?o }} }}"})
    assert r.status_code != 500 and target.connected()  # the allowed host was asked
    r = c.get("/sparql", params={"query": "SELECT * WHERE { SERVICE <http://10.1.2.3/q> { ?s ?p ?o } }"})
    assert r.status_code == 400 and "127.0.0.1" in r.json()["detail"]
    sdt.store.allowed_service_hosts = frozenset()  # the shared fixture store: federation off again


# ------------------------------------------------------------------------ the dataset


def test_from_and_named_graph_uri_set_the_dataset(client: TestClient) -> None:
    count = "SELECT (COUNT(*) AS ?n) {from} WHERE {{ ?s ?p ?o }}"
    n = lambda r: int(r.json()["results"]["bindings"][0]["n"]["value"])  # noqa: E731
    assert n(client.get("/sparql", params={"query": count.format(**{"from": "FROM <urn:nothing>"})})) == 0
    tbox_only = n(client.get("/sparql", params={"query": count.format(
        **{"from": "FROM <https://w3id.org/sdt-planner/graph/tbox>"})}))
    everything = n(client.get("/sparql", params={"query": count.format(**{"from": ""})}))
    assert 0 < tbox_only < everything
    r = client.get("/sparql", params={"query": "SELECT (COUNT(*) AS ?n) WHERE { GRAPH ?g { ?s ?p ?o } }",
                                      "named-graph-uri": "https://w3id.org/sdt-planner/graph/scene/FloorPlan1"})
    assert r.status_code == 200 and 0 < n(r) < everything
    r = client.get("/sparql", params={"query": count.format(**{"from": "FROM <urn:nothing>"}),
                                      "default-graph-uri": "https://w3id.org/sdt-planner/graph/tbox"})
    assert n(r) == tbox_only  # the protocol's dataset overrides FROM


# ------------------------------------------------------------------------ the probe corpus on a live socket


PROBES: list[tuple[str, str, dict[str, Any]]] = [
    ("DESCRIBE", "GET", {"params": {"query": "DESCRIBE sdt:Apple"}}),
    ("named-graph-uri", "GET", {"params": {"query": "SELECT * WHERE { GRAPH ?g { ?s ?p ?o } } LIMIT 1",
                                           "named-graph-uri": "urn:x"}}),
    ("SERVICE SILENT", "GET", {"params": {"query": "SELECT * WHERE { SERVICE SILENT <http://127.0.0.1:1/> {} }"}}),
    ("non-ASCII Accept", "GET", {"params": {"query": "ASK {}"}, "headers": {"Accept": "text/ä".encode("latin-1")}}),
    ("empty Bearer", "POST", {"data": {"update": "CLEAR ALL"}, "headers": {"Authorization": "Bearer"}}),
    ("invalid default-graph-uri", "GET", {"params": {"query": "ASK {}", "default-graph-uri": "not an iri"}}),
    ("RDF/XML of a slash predicate", "GET", {"params": {"query": "CONSTRUCT { <urn:a> <http://x.org/p/> 1 } WHERE {}"},
                                             "headers": {"Accept": "application/rdf+xml"}}),
    ("scene with a trailing %20", "GET /scenes/FloorPlan1%20", {}),
    ("scene with a space", "POST /check", {"json": {"action": "OpenObject", "object": "Fridge", "scene": "Floor Plan1"}}),
    ("memory bomb", "GET", {"params": {"query": "SELECT ?x WHERE { BIND(\"aaaaaaaa\" AS ?x0) " + " ".join(
        f"BIND(CONCAT(?x{i}, ?x{i}) AS ?x{i + 1})" for i in range(40)) + " BIND(?x40 AS ?x) }"}}),
]


def test_probe_corpus_gets_answers_on_one_keep_alive_connection(live: str) -> None:
    with httpx.Client(base_url=live, timeout=30) as c:
        for label, how, kw in PROBES:
            method, _, path = how.partition(" ")
            r = c.request(method, path or "/sparql", **kw)  # a reset connection raises here
            assert r.status_code != 500 and "Traceback" not in r.text, (label, r.status_code, r.text[:300])
            assert r.headers.get("x-request-id"), label
            assert c.get("/health").status_code == 200, label  # the same connection still serves


def test_a_bug_is_a_500_with_a_request_id_and_the_connection_stays(live: str, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.ERROR, logger="sdt_kg.service"), httpx.Client(base_url=live, timeout=10) as c:
        r = c.get("/boom")
        rid = r.headers["x-request-id"]
        assert r.status_code == 500 and rid in r.json()["detail"] and "Traceback" not in r.text
        assert r.headers.get("connection", "").lower() != "close"
        assert c.get("/health").status_code == 200  # keep-alive survived the 500
    assert any(rid in rec.getMessage() and "RuntimeError" in rec.getMessage() for rec in caplog.records)


def test_read_token_guards_every_route_but_health_and_docs(sdt: SDT) -> None:
    c = TestClient(build_app(sdt, read_token="reader"), raise_server_exceptions=False)
    assert c.get("/sparql", params={"query": "ASK {}"}).status_code == 401
    assert c.get("/sparql", params={"query": "ASK {}"}, headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert c.get("/sparql", params={"query": "ASK {}"}, headers={"Authorization": "Bearer reader"}).status_code == 200
    assert c.get("/sparql", params={"query": "ASK {}"}, headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
    assert c.post("/check", json={"action": "OpenObject", "object": "Fridge"}).status_code == 401
    assert c.get("/health").status_code == 200 and c.get("/docs").status_code == 200


def test_scene_aliases_load_one_copy_and_on_demand_scenes_are_bounded() -> None:
    s = SDT.load()
    s.load_scene(load_scene_metadata("FloorPlan1"), graph="FloorPlan1")
    c = TestClient(build_app(s, limits=Limits(max_scenes=2)), raise_server_exceptions=False)
    for alias in ("FloorPlan01", "FloorPlan001", "FloorPlan1_physics"):
        r = c.post("/check", json={"action": "OpenObject", "object": "Fridge", "scene": alias})
        assert r.status_code == 200 and r.json()["scene"] == "FloorPlan1"
    assert s.scenes() == ["FloorPlan1"]
    for name in ("FloorPlan2", "FloorPlan3", "FloorPlan4", "FloorPlan5"):
        assert c.post("/check", json={"action": "OpenObject", "object": "Fridge", "scene": name}).status_code == 200
    assert "FloorPlan1" in s.scenes() and len(s.scenes()) <= 3  # the served scene plus at most 2 on demand
