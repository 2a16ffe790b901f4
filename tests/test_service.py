"""The SDT service: SPARQL 1.1 Protocol, content negotiation, read-only default, limits, /check, /scenes, /plan.

Most tests use FastAPI's in-process client; the client-library tests (SPARQLWrapper,
rdflib's SPARQLStore) and the CLI test run a real server on 127.0.0.1, always stopped.
"""
from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import httpx
import pytest
from fastapi.testclient import TestClient
from rdflib import Graph, Literal, URIRef
from rdflib.compare import isomorphic
from rdflib.query import Result

from sdt_kg import SDT
from sdt_kg.service import Limits, create_app
from sim.scenes import list_scenes, load_scene_metadata
from tests.proc_utils import free_port, served_in_thread, stop

TOKEN = "test-token-123"
AFFORD_Q = "SELECT ?d WHERE { sdt:Apple sdt:affords ?d } ORDER BY ?d"
FRIDGE_Q = ("SELECT ?id ?open WHERE { GRAPH <https://w3id.org/sdt-planner/graph/scene/FloorPlan1> "
            "{ ?f a sdt:Fridge ; sdt:objectId ?id ; sdt:isOpen ?open } } ORDER BY ?id")
RULE_Q = ("SELECT ?rule ?place ?comment WHERE { ?rule sdt:producesState sdt:Cold ; sdt:placedIn ?place ; "
          "rdfs:comment ?comment } ORDER BY ?rule ?place")
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sdt() -> SDT:
    s = SDT.load()
    s.load_scene(load_scene_metadata("FloorPlan1"), graph="FloorPlan1")
    return s


@pytest.fixture(scope="module")
def app(sdt: SDT):  # type: ignore[no-untyped-def]
    from planner.service_routes import plan_router

    return create_app(sdt, scene_loader=load_scene_metadata, scene_names=list_scenes, update_token=TOKEN,
                      limits=Limits(query_timeout_s=5, max_results=500, max_request_bytes=512 * 1024),
                      routers=[plan_router()])


@pytest.fixture(scope="module")
def client(app) -> TestClient:  # type: ignore[no-untyped-def]
    return TestClient(app, raise_server_exceptions=False)


@pytest.fixture(scope="module")
def live_url(app) -> Iterator[str]:  # type: ignore[no-untyped-def]
    """The same app on a real socket (uvicorn in a thread), stopped after the module."""
    with served_in_thread(app) as url:
        yield url


def _bindings(data: dict[str, Any]) -> list[dict[str, str]]:
    return [{k: v["value"] for k, v in b.items()} for b in data["results"]["bindings"]]


def _expected(sdt: SDT, query: str) -> list[dict[str, str]]:
    names, rows = sdt.select_terms(query)
    return [{n: str(v) for n, v in zip(names, r) if v is not None} for r in rows]


# ------------------------------------------------------------------------ SPARQL protocol


def test_get_select_returns_the_embedded_sdts_bindings_as_sparql_json(client: TestClient, sdt: SDT) -> None:
    r = client.get("/sparql", params={"query": AFFORD_Q})
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("application/sparql-results+json")
    got = _bindings(r.json())
    assert got == _expected(sdt, AFFORD_Q)
    assert {"d": "https://w3id.org/sdt-planner/ontology#Pickupable"} in got


@pytest.mark.parametrize("how", ["form", "sparql-query"])
def test_post_bodies_answer_like_get(client: TestClient, sdt: SDT, how: str) -> None:
    if how == "form":
        r = client.post("/sparql", data={"query": FRIDGE_Q})
    else:
        r = client.post("/sparql", content=FRIDGE_Q.encode(), headers={"Content-Type": "application/sparql-query"})
    assert r.status_code == 200
    assert _bindings(r.json()) == _expected(sdt, FRIDGE_Q) != []


@pytest.mark.parametrize("accept,fmt", [("application/sparql-results+json", "json"),
                                        ("application/sparql-results+xml", "xml"),
                                        ("text/csv", "csv"), ("text/tab-separated-values", "tsv")])
def test_select_results_negotiate_json_xml_csv_tsv(client: TestClient, sdt: SDT, accept: str, fmt: str) -> None:
    r = client.get("/sparql", params={"query": RULE_Q}, headers={"Accept": accept})
    assert r.status_code == 200 and r.headers["content-type"].startswith(accept)
    if fmt == "csv":  # CSV drops datatypes: compare lexical forms
        rows = list(csv.DictReader(io.StringIO(r.text)))
        assert rows == _expected(sdt, RULE_Q)
        return
    res = Result.parse(io.BytesIO(r.content), format=fmt)
    got = [{str(k): v for k, v in row.asdict().items()} for row in res]
    names, rows = sdt.select_terms(RULE_Q)
    assert got == [{n: v for n, v in zip(names, r) if v is not None} for r in rows] != []


@pytest.mark.parametrize("accept", ["application/sparql-results+json", "application/sparql-results+xml"])
def test_ask_answers_true_and_false(client: TestClient, accept: str) -> None:
    fmt = "json" if "json" in accept else "xml"
    yes = client.get("/sparql", params={"query": "ASK { sdt:Apple sdt:affords sdt:Sliceable }"}, headers={"Accept": accept})
    no = client.get("/sparql", params={"query": "ASK { sdt:Apple sdt:affords sdt:Toggleable }"}, headers={"Accept": accept})
    assert Result.parse(io.BytesIO(yes.content), format=fmt).askAnswer is True
    assert Result.parse(io.BytesIO(no.content), format=fmt).askAnswer is False


@pytest.mark.parametrize("accept,fmt", [("text/turtle", "turtle"), ("application/n-triples", "nt"),
                                        ("application/ld+json", "json-ld"), ("application/rdf+xml", "xml")])
def test_construct_negotiates_graph_formats(client: TestClient, sdt: SDT, accept: str, fmt: str) -> None:
    q = "CONSTRUCT { ?f sdt:isOpen ?o } WHERE { ?f a sdt:Fridge ; sdt:isOpen ?o }"
    r = client.post("/sparql", data={"query": q}, headers={"Accept": accept})
    assert r.status_code == 200 and r.headers["content-type"].startswith(accept)
    got = Graph().parse(data=r.content, format=fmt)
    assert len(got) > 0 and isomorphic(got, sdt.construct(q))


def test_format_parameter_overrides_a_missing_accept(client: TestClient) -> None:
    r = client.get("/sparql", params={"query": AFFORD_Q, "format": "csv"})
    assert r.headers["content-type"].startswith("text/csv") and r.text.startswith("d\r\n")


def test_unacceptable_accept_is_406_with_the_offered_types(client: TestClient) -> None:
    r = client.get("/sparql", params={"query": AFFORD_Q}, headers={"Accept": "image/png"})
    assert r.status_code == 406 and "application/sparql-results+json" in r.json()["detail"]


# ------------------------------------------------------------------------ errors


@pytest.mark.parametrize("query", ["SELECT ?x WHERE { ?x ?y }", "SELEC ?x WHERE { }", "hello", ""])
def test_malformed_query_is_400_with_a_message(client: TestClient, query: str) -> None:
    r = client.get("/sparql", params={"query": query})
    assert r.status_code == 400
    assert "SPARQL" in r.json()["detail"] and "Traceback" not in r.text


def test_missing_query_parameter_is_400(client: TestClient) -> None:
    r = client.get("/sparql")
    assert r.status_code == 400 and "query" in r.json()["detail"]


def test_update_sent_as_a_query_is_400(client: TestClient) -> None:
    r = client.get("/sparql", params={"query": "INSERT DATA { <urn:a> <urn:b> 1 }"})
    assert r.status_code == 400 and "update" in r.json()["detail"].lower()


def test_result_size_limit_is_413_with_a_message(client: TestClient) -> None:
    r = client.get("/sparql", params={"query": "SELECT * WHERE { ?s ?p ?o }"})
    assert r.status_code == 413 and "LIMIT" in r.json()["detail"]
    assert client.get("/sparql", params={"query": "SELECT * WHERE { ?s ?p ?o } LIMIT 10"}).status_code == 200


def test_query_time_limit_is_408_and_frees_the_worker(sdt: SDT) -> None:
    app = create_app(sdt, limits=Limits(query_timeout_s=0.5, max_results=10**9))
    c = TestClient(app, raise_server_exceptions=False)
    t0 = time.monotonic()
    r = c.get("/sparql", params={"query": "SELECT * WHERE { ?a ?b ?c . ?d ?e ?f }"})  # ~10^8 rows
    assert r.status_code == 408 and "time limit" in r.json()["detail"]
    assert time.monotonic() - t0 < 5
    assert c.get("/sparql", params={"query": "ASK { ?s ?p ?o }"}).status_code == 200


def test_oversized_request_body_is_413(client: TestClient) -> None:
    big = "SELECT * WHERE { ?s ?p ?o } #" + "x" * (600 * 1024)
    r = client.post("/sparql", content=big.encode(), headers={"Content-Type": "application/sparql-query"})
    assert r.status_code == 413 and "too large" in r.json()["detail"]


def test_unsupported_content_type_is_415(client: TestClient) -> None:
    r = client.post("/sparql", content=b"{}", headers={"Content-Type": "application/json"})
    assert r.status_code == 415 and "application/sparql-query" in r.json()["detail"]


# ------------------------------------------------------------------------ updates


def test_update_is_refused_when_the_service_has_no_token(sdt: SDT) -> None:
    c = TestClient(create_app(sdt), raise_server_exceptions=False)
    r = c.post("/sparql", data={"update": "INSERT DATA { GRAPH <urn:x:g> { <urn:x:a> <urn:x:b> 1 } }"},
               headers={"Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 403 and "read-only" in r.json()["detail"]
    assert not sdt.ask("ASK { <urn:x:a> <urn:x:b> 1 }")


@pytest.mark.parametrize("headers,status", [({}, 401), ({"Authorization": "Bearer wrong"}, 403),
                                            ({"Authorization": f"Basic {TOKEN}"}, 401)])
def test_update_without_the_right_bearer_token_is_refused(client: TestClient, sdt: SDT, headers: dict[str, str],
                                                          status: int) -> None:
    r = client.post("/sparql", content=b"INSERT DATA { GRAPH <urn:x:g> { <urn:x:a> <urn:x:b> 2 } }",
                    headers={"Content-Type": "application/sparql-update", **headers})
    assert r.status_code == status and r.json()["detail"]
    assert not sdt.ask("ASK { <urn:x:a> <urn:x:b> 2 }")


def test_update_with_the_token_is_applied(client: TestClient, sdt: SDT) -> None:
    r = client.post("/sparql", data={"update": "INSERT DATA { GRAPH <urn:x:g2> { <urn:x:s> <urn:x:p> 3 } }"},
                    headers={"Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 204
    assert client.get("/sparql", params={"query": "ASK { <urn:x:s> <urn:x:p> 3 }"}).json()["boolean"] is True
    bad = client.post("/sparql", data={"update": "INSERT DATA { oops"}, headers={"Authorization": f"Bearer {TOKEN}"})
    assert bad.status_code == 400
    client.post("/sparql", data={"update": "DROP GRAPH <urn:x:g2>"}, headers={"Authorization": f"Bearer {TOKEN}"})


# ------------------------------------------------------------------------ /check, /scenes, /health, docs


def test_check_returns_ca_with_the_explanation(client: TestClient) -> None:
    r = client.post("/check", json={"action": "PutObject", "object": "Apple", "target": "Fridge"})
    assert r.status_code == 200
    d = r.json()
    assert d["valid"] is False and "not in the agent's hand" in d["explanation"]
    assert d["triplet"][0] == "PutObject" and d["scene"] == "FloorPlan1"
    ok = client.post("/check", json={"action": "OpenObject", "object": "Fridge", "target": 0}).json()
    assert ok["valid"] is True and ok["explanation"] == ""


def test_check_against_a_posted_state_sees_that_state_only(client: TestClient, sdt: SDT) -> None:
    md = load_scene_metadata("FloorPlan1")
    fridge = next(o for o in md["objects"] if o["objectType"] == "Fridge")
    apple = next(o for o in md["objects"] if o["objectType"] == "Apple")
    fridge["isOpen"] = True
    apple["isPickedUp"] = True
    before = len(sdt.store)
    triplet = {"action": "PutObject", "object": apple["objectId"], "target": fridge["objectId"]}
    r = client.post("/check", json={**triplet, "state": md})
    assert r.status_code == 200 and r.json()["valid"] is True, r.text  # the posted state: held apple, open fridge
    assert sdt.scenes() == ["FloorPlan1"] or all("check" not in s and s != "request" for s in sdt.scenes())
    assert len(sdt.store) == before  # nothing of the private state stayed in the served store
    stored = client.post("/check", json=triplet).json()  # the served scene: nothing held
    assert stored["valid"] is False and "hold" in stored["explanation"]


def test_check_loads_another_scene_on_demand(client: TestClient) -> None:
    r = client.post("/check", json={"action": "OpenObject", "object": "Fridge", "scene": "FloorPlan2"})
    assert r.status_code == 200 and r.json()["scene"] == "FloorPlan2"
    assert client.get("/scenes").json()["default"] == "FloorPlan1"


@pytest.mark.parametrize("body,status,words", [
    ({"action": "OpenObject", "object": "Fridge", "scene": "FloorPlan99"}, 404, "FloorPlan9"),
    ({"action": "PutObjec", "object": "Apple", "target": "Fridge"}, 422, "PutObject"),
    ({"action": "PickupObject", "object": "Unicorn"}, 422, "unknown object"),
    ({"object": "Apple"}, 422, "action"),
    ({"action": "OpenObject", "object": "Fridge", "state": {"objects": "nope"}}, 422, ""),
])
def test_check_errors_are_4xx_with_a_message(client: TestClient, body: dict[str, Any], status: int, words: str) -> None:
    r = client.post("/check", json=body)
    assert r.status_code == status, r.text
    assert words in r.json()["detail"] and "Traceback" not in r.text


def test_check_without_any_scene_says_how_to_give_one(sdt: SDT) -> None:
    bare = SDT.load()
    c = TestClient(create_app(bare), raise_server_exceptions=False)
    r = c.post("/check", json={"action": "OpenObject", "object": "Fridge"})
    assert r.status_code == 422 and "scene" in r.json()["detail"]


def test_scenes_lists_loaded_and_available(client: TestClient) -> None:
    d = client.get("/scenes").json()
    assert "FloorPlan1" in d["loaded"] and "FloorPlan30" in d["available"] and d["default"] == "FloorPlan1"


@pytest.mark.parametrize("accept,fmt", [("text/turtle", "turtle"), ("application/ld+json", "json-ld")])
def test_scene_abox_is_served_as_turtle_or_jsonld(client: TestClient, sdt: SDT, accept: str, fmt: str) -> None:
    r = client.get("/scenes/FloorPlan1", headers={"Accept": accept})
    assert r.status_code == 200 and r.headers["content-type"].startswith(accept)
    g = Graph().parse(data=r.content, format=fmt)
    fridge = URIRef("https://w3id.org/sdt-planner/scene/FloorPlan1/Fridge%7C-02.10%7C%2B00.00%7C%2B01.07")
    assert (fridge, URIRef("https://w3id.org/sdt-planner/ontology#objectType"), Literal("Fridge")) in g
    assert len(g) == len(sdt.store.graph(URIRef("https://w3id.org/sdt-planner/graph/scene/FloorPlan1")))


def test_unknown_scene_is_404_with_close_matches(client: TestClient) -> None:
    r = client.get("/scenes/FloorPlan1000")
    assert r.status_code == 404 and "FloorPlan1000" in r.json()["detail"] and r.json()["close_matches"]


def test_health_and_openapi_describe_the_service(client: TestClient) -> None:
    h = client.get("/health").json()
    assert h["status"] == "ok" and h["update_enabled"] is True and "FloorPlan1" in h["scenes"]
    paths = client.get("/openapi.json").json()["paths"]
    assert {"/sparql", "/check", "/scenes", "/scenes/{scene_id}", "/health", "/plan"} <= set(paths)
    assert client.get("/docs").status_code == 200


# ------------------------------------------------------------------------ /plan


def test_plan_returns_the_episode_json(client: TestClient) -> None:
    r = client.post("/plan", json={"instruction": "Put a chilled bottle of wine on the table", "scene": "FloorPlan17"})
    assert r.status_code == 200, r.text
    ep = r.json()
    assert ep["success"] is True and ep["goal"]["states"] == ["Cold"]
    assert any(s["grounded"] and s["grounded"][0] == "PutObject" for s in ep["steps"])
    assert client.get("/scenes").json()["default"] == "FloorPlan1"  # planning left the served default alone


def test_plan_reads_an_instruction_with_the_reader_asked_for(client: TestClient) -> None:
    """An instruction is a user's words (offline-open by default); the ALFRED prior is one field away."""
    body = {"instruction": "Put a slice of bread in the toaster", "scene": "FloorPlan1", "setup": "planner"}
    user = client.post("/plan", json=body).json()
    alfred = client.post("/plan", json={**body, "reader": "offline"}).json()
    assert user["parsed_goal"]["destination_type"] == "Toaster"
    assert alfred["parsed_goal"]["destination_type"] == "CounterTop"


@pytest.mark.parametrize("body,words", [({"paper_task": 99}, "1-14"), ({"instruction": "chill wine"}, "scene"),
                                        ({"instruction": "x", "scene": "FloorPlan1", "setup": "magic"}, "setup"),
                                        ({"instruction": "x", "scene": "Kitchen9"}, "unknown scene"),
                                        ({"paper_task": 1, "faults": "gremlins"}, "gremlins"),
                                        ({"paper_task": 1, "proposer": "oracle9"}, "proposer"),
                                        ({"paper_task": 1, "reader": "ofline"}, "unknown goal reader 'ofline'")])
def test_plan_errors_are_422_with_a_message(client: TestClient, body: dict[str, Any], words: str) -> None:
    r = client.post("/plan", json=body)
    assert r.status_code == 422, r.text
    assert words in r.json()["detail"]


# ------------------------------------------------------------------------ standard clients on a real socket


def test_sparqlwrapper_gets_the_same_bindings_as_sdt_query(live_url: str, sdt: SDT, capsys) -> None:  # type: ignore[no-untyped-def]
    from SPARQLWrapper import JSON, SPARQLWrapper

    from planner.cli import main

    for q in (AFFORD_Q, FRIDGE_Q, RULE_Q):
        w = SPARQLWrapper(live_url + "/sparql")
        w.setQuery(q)
        w.setReturnFormat(JSON)
        data = w.query().convert()
        capsys.readouterr()
        assert main(["query", q, "--scene", "FloorPlan1", "--format", "json"]) == 0
        cli_rows = json.loads(capsys.readouterr().out)
        got = [{k: str(Literal(v["value"], datatype=v.get("datatype")).toPython()) if v["type"] == "literal" else v["value"]
                for k, v in b.items()} for b in data["results"]["bindings"]]
        assert got == [{k: str(v) for k, v in r.items() if v is not None} for r in cli_rows] != []


def test_sparqlwrapper_xml_ask_and_construct_work_unchanged(live_url: str, sdt: SDT) -> None:
    from SPARQLWrapper import XML, SPARQLWrapper

    w = SPARQLWrapper(live_url + "/sparql")
    w.setQuery(AFFORD_Q)
    w.setReturnFormat(XML)
    doc = w.query().convert()
    assert [u.firstChild.data for u in doc.getElementsByTagName("uri")] == [r["d"] for r in _expected(sdt, AFFORD_Q)]
    w.setQuery("ASK { sdt:Fridge sdt:accepts sdt:Apple }")
    w.setReturnFormat("json")
    assert w.query().convert()["boolean"] is True
    w.setQuery("CONSTRUCT { sdt:Apple rdfs:label ?l } WHERE { sdt:Apple rdfs:label ?l }")
    w.setReturnFormat(XML)  # RDF/XML for graphs, SPARQLWrapper's default
    g = w.query().convert()
    assert isinstance(g, Graph) and len(g) == 1


def test_sparqlwrapper_update_without_the_token_is_refused(live_url: str, sdt: SDT) -> None:
    from urllib.error import HTTPError

    from SPARQLWrapper import POST, SPARQLWrapper
    from SPARQLWrapper.SPARQLExceptions import SPARQLWrapperException

    w = SPARQLWrapper(live_url + "/sparql")
    w.setMethod(POST)
    w.setQuery("INSERT DATA { GRAPH <urn:x:w> { <urn:x:w1> <urn:x:w2> 4 } }")
    with pytest.raises((SPARQLWrapperException, HTTPError)):
        w.query()
    assert not sdt.ask("ASK { <urn:x:w1> <urn:x:w2> 4 }")


def test_rdflib_sparqlstore_queries_unchanged(live_url: str, sdt: SDT) -> None:
    from rdflib.plugins.stores.sparqlstore import SPARQLStore

    g = Graph(store=SPARQLStore(live_url + "/sparql"))
    full = "SELECT ?d WHERE { <https://w3id.org/sdt-planner/ontology#Apple> <https://w3id.org/sdt-planner/ontology#affords> ?d } ORDER BY ?d"
    rows = [{"d": str(r.d)} for r in g.query(full)]  # type: ignore[union-attr]
    assert rows == _expected(sdt, AFFORD_Q)
    apple = URIRef("https://w3id.org/sdt-planner/ontology#Apple")
    labels = list(g.objects(apple, URIRef("http://www.w3.org/2000/01/rdf-schema#label")))
    assert labels and str(labels[0]) == "apple"


# ------------------------------------------------------------------------ `sdt serve`


def test_sdt_serve_starts_answers_and_stops(tmp_path: Path) -> None:
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "planner.cli", "serve", "--port", str(port), "--scene", "FloorPlan1",
                             "--log-level", "warning"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"sdt serve exited: {proc.stdout.read().decode()[-2000:]}")  # type: ignore[union-attr]
            try:
                if httpx.get(url + "/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        else:
            pytest.fail("sdt serve did not come up within 90 s")
        r = httpx.post(url + "/check", json={"action": "OpenObject", "object": "Fridge"}, timeout=30)
        assert r.status_code == 200 and r.json()["valid"] is True
        upd = httpx.post(url + "/sparql", data={"update": "CLEAR ALL"}, timeout=10)
        assert upd.status_code == 403  # started without --update-token: read-only
    finally:
        stop(proc)
