"""The SDT in a real external Oxigraph server (``oxigraph serve``) through the SPARQL 1.1 protocol.

A module fixture starts ``oxigraph serve`` on 127.0.0.1 on a free port with a temporary
directory and stops it afterwards. The same C_a checks and a planning run go against it
and against the embedded store, and the answers must be equal.
"""
from __future__ import annotations

import threading
import time
from typing import Iterator

import httpx
import pytest
from rdflib import Literal, URIRef

from sdt_kg import SDT, SDTError, scene_graph
from sdt_kg.errors import QueryTimeout, RemoteStoreError
from sdt_kg.remote_store import RemoteStore, open_remote, query_form, substitute
from sdt_kg.store import open_store
from sim.scenes import load_scene_metadata
from tests.proc_utils import free_port, oxigraph_served

pytestmark = pytest.mark.oxigraph_server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    # with a request timeout, as docs/SERVICE.md recommends: idle kept-alive connections then get closed
    with oxigraph_served(tmp_path_factory.mktemp("oxigraph-db"), "--timeout-s", "30") as (url, _):
        yield url


def _holding(scene: str, object_type: str) -> dict:
    """A scene's metadata with the agent holding the first ``object_type`` (so PutObject checks differ)."""
    md = load_scene_metadata(scene)
    obj = next(o for o in md["objects"] if o["objectType"] == object_type)
    obj["isPickedUp"] = True
    md["inventoryObjects"] = [{"objectId": obj["objectId"], "objectType": object_type}]
    return md


@pytest.fixture(scope="module")
def pair(server: str) -> tuple[SDT, SDT]:
    """(remote, embedded) SDTs with the same scenes."""
    remote = SDT.load(backend=open_remote(server))
    local = SDT.load()
    for sdt in (remote, local):
        sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="FloorPlan1")
        sdt.load_scene(_holding("FloorPlan17", "WineBottle"), graph="FloorPlan17-holding")
    return remote, local


def _verdict(sdt: SDT, action: str, obj: str | None, target: str | None, graph: str) -> tuple:
    try:
        r = sdt.check(action, obj, target, graph=graph)
    except SDTError as exc:
        return ("error", type(exc).__name__, str(exc))
    return (r.valid, r.failed_parts, r.explanation, r.object_id, r.target_id)  # explanations are deterministic


def _triplets(sdt: SDT, graph: str) -> list[tuple[str, str | None, str | None]]:
    ids = sdt.objects(graph)
    types = sorted({sdt.object_type(i, graph) for i in ids})
    held = sdt.scene(graph).held()
    out: list[tuple[str, str | None, str | None]] = []
    for a in ("PickupObject", "OpenObject", "CloseObject", "ToggleObjectOn", "ToggleObjectOff", "SliceObject"):
        out += [(a, t, None) for t in types]
    for obj in held or ["Apple"]:
        out += [("PutObject", obj, t) for t in types]
    out += [(a, None, None) for a in ("Crouch", "Stand", "LookUp", "LookDown")]
    return out


def test_ontology_and_scenes_live_in_named_graphs_on_the_server(pair: tuple[SDT, SDT], server: str) -> None:
    remote, local = pair
    graphs = set(remote.store.graphs())
    assert {URIRef("https://w3id.org/sdt-planner/graph/tbox"), URIRef("https://w3id.org/sdt-planner/graph/inferred"),
            scene_graph("FloorPlan1"), scene_graph("FloorPlan17-holding")} <= graphs
    for g in graphs:
        assert len(list(remote.store.triples(g))) == len(list(local.store.triples(g))), g
    # visible to any SPARQL client of the server, not only through sdt_kg
    r = httpx.post(server + "/query", content=f"ASK {{ GRAPH <{scene_graph('FloorPlan1')}> {{ ?s ?p ?o }} }}",
                   headers={"Content-Type": "application/sparql-query", "Accept": "application/sparql-results+json"})
    assert r.json()["boolean"] is True


@pytest.mark.parametrize("graph", ["FloorPlan1", "FloorPlan17-holding"])
def test_ca_through_the_server_equals_the_embedded_store(pair: tuple[SDT, SDT], graph: str) -> None:
    remote, local = pair
    triplets = _triplets(local, graph)
    assert len(triplets) > 50
    diffs = [(t, _verdict(local, *t, graph), _verdict(remote, *t, graph)) for t in triplets]
    diffs = [d for d in diffs if d[1] != d[2]]
    assert diffs == []
    valid = sum(1 for t in triplets if _verdict(local, *t, graph)[0] is True)
    assert 0 < valid < len(triplets)  # the comparison covers both verdicts


def test_sync_deltas_reach_the_server(pair: tuple[SDT, SDT]) -> None:
    remote, local = pair
    md = load_scene_metadata("FloorPlan1")
    fridge = next(o for o in md["objects"] if o["objectType"] == "Fridge")
    try:
        for sdt in (remote, local):
            assert sdt.check("OpenObject", fridge["objectId"], graph="FloorPlan1").valid
        fridge["isOpen"] = True
        stats = [sdt.sync(md, graph="FloorPlan1") for sdt in (remote, local)]
        assert stats[0] == stats[1] and stats[0].added > 0
        verdicts = [sdt.check("OpenObject", fridge["objectId"], graph="FloorPlan1") for sdt in (remote, local)]
        # the open fridge changed the verdict the same way on both stores (invalid, or a no-op to skip)
        assert verdicts[0] == verdicts[1] and (not verdicts[0].valid or getattr(verdicts[0], "no_op", False))
    finally:
        fridge["isOpen"] = False
        for sdt in (remote, local):
            sdt.sync(md, graph="FloorPlan1")


def test_two_planners_share_one_server_in_separate_graphs(server: str, pair: tuple[SDT, SDT]) -> None:
    remote, _ = pair
    other = SDT.load(backend=open_remote(server))  # a second process/planner on the same server
    md = load_scene_metadata("FloorPlan1")
    for o in md["objects"]:
        if o["objectType"] == "Fridge":
            o["isOpen"] = True
    other.load_scene(md, graph="planner2-episode")
    fridge = next(i for i in remote.objects("FloorPlan1") if i.startswith("Fridge|"))
    theirs = other.check("OpenObject", fridge, graph="planner2-episode")
    assert not theirs.valid or getattr(theirs, "no_op", False)  # open already: refused or a no-op
    ours = remote.check("OpenObject", fridge, graph="FloorPlan1")
    assert ours.valid and not getattr(ours, "no_op", False)  # untouched by the other planner
    other.drop_scene("planner2-episode")
    assert scene_graph("planner2-episode") not in remote.store.graphs()


def test_planning_against_the_server_equals_embedded(server: str) -> None:
    from planner.solver import solve

    task = "Put a chilled bottle of wine on the table"
    eps = [solve(task, scene="FloorPlan17", sdt=SDT.load(backend=b)) for b in (open_remote(server), "oxigraph")]
    remote_ep, local_ep = eps
    assert remote_ep.success and local_ep.success
    steps = [[(s.phase, s.grounded, s.validated, s.success) for s in ep.steps] for ep in eps]
    assert steps[0] == steps[1]
    assert remote_ep.gate_checks == local_ep.gate_checks > 0


def test_the_service_serves_an_external_store(pair: tuple[SDT, SDT]) -> None:
    from fastapi.testclient import TestClient

    from sdt_kg.service import create_app

    remote, local = pair
    c = TestClient(create_app(remote), raise_server_exceptions=False)
    q = "SELECT ?d WHERE { sdt:Mug sdt:affords ?d } ORDER BY ?d"
    r = c.get("/sparql", params={"query": q})
    assert [b["d"]["value"] for b in r.json()["results"]["bindings"]] == [str(x["d"]) for x in local.select(q)]
    assert c.get("/sparql", params={"query": "SELECT * WHERE { ?x }"}).status_code == 400


def test_open_store_knows_the_sparql_backend(server: str) -> None:
    from sdt_kg.namespaces import SDT as NS

    st = open_store(f"sparql:{server}")
    assert isinstance(st, RemoteStore)
    g = URIRef("https://w3id.org/sdt-planner/graph/scene/open-store-test")
    st.add(g, {(NS.Mug, NS.affords, NS.Pickupable)})
    assert st.ask("ASK { sdt:Mug sdt:affords sdt:Pickupable }") is True  # what this store wrote, through the server
    assert st.ask("ASK { sdt:Mug sdt:affords sdt:Sliceable }") is False


def test_an_unreachable_server_is_an_sdt_error_naming_it() -> None:
    st = open_remote(f"http://127.0.0.1:{free_port()}", timeout=2)
    with pytest.raises(RemoteStoreError) as info:
        st.ask("ASK { ?s ?p ?o }")
    assert st.query_url in str(info.value)


# ~10^10 joined rows of the store's triples: only a time limit ends it (and, reading storage at every
# step, the server's own --timeout-s stops it promptly once the client has gone)
SLOW = "SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?d ?x ?y }"


def test_batched_asks_answer_as_asked_one_by_one_in_one_request(pair: tuple[SDT, SDT], monkeypatch) -> None:  # type: ignore[no-untyped-def]
    remote, _ = pair
    st = remote.store
    hostile = Literal('x" } } ; DROP ALL ; { {')
    queries = ["ASK { ?object a sdt:OpenableObject }",
               "ASK { ?object sdt:objectId ?id . FILTER NOT EXISTS { ?object sdt:isOpen true } }",
               "PREFIX ex: <urn:ex#>\nASK { BIND(?label AS ?l) FILTER(STR(?l) != \"\") }",
               "ASK { VALUES ?object { UNDEF } ?object sdt:objectId ?id }"]
    sent: list[bytes] = []
    real = RemoteStore._fast_post
    monkeypatch.setattr(RemoteStore, "_fast_post", lambda self, *a: sent.append(a[1]) or real(self, *a))
    ids = remote.objects("FloorPlan1")
    for oid in (ids[0], ids[5], next(i for i in ids if i.startswith("Fridge"))):
        b = {"object": remote.scene("FloorPlan1").iri(oid), "label": hostile}
        sent.clear()
        batched = st.ask_many(queries, b)
        assert len(sent) == 1  # one round trip for the four
        assert batched == [st.ask(q, b) for q in queries]
    assert batched[0] is True and batched[2] is True  # a fridge opens; the hostile literal stayed a literal
    assert st.ask("ASK { GRAPH ?g { ?s ?p ?o } }")  # and nothing was dropped


def test_a_query_naming_the_template_sentinel_is_asked_on_its_own(pair: tuple[SDT, SDT]) -> None:
    remote, _ = pair
    q = "ASK { FILTER(<urn:x-sdt-slot:object> != ?object) }"
    obj = remote.scene("FloorPlan1").iri(remote.objects("FloorPlan1")[0])
    assert remote.store.ask_many([q, q], {"object": obj}) == [True, True]


def test_a_time_limit_closes_the_connection_and_raises_query_timeout(server: str, pair: tuple[SDT, SDT]) -> None:
    st = open_remote(server)  # no graphs of its own: it queries every graph, the pair's ~20k triples
    t0 = time.monotonic()
    with pytest.raises(QueryTimeout), st.time_limit(1.0):
        st.select(SLOW)
    assert time.monotonic() - t0 < 1.0 + 0.5
    with st.time_limit(30.0) as limit:  # cancel() from another thread ends the wait at once
        threading.Timer(0.5, limit.cancel).start()
        t0 = time.monotonic()
        with pytest.raises(QueryTimeout):
            st.select(SLOW)
        assert time.monotonic() - t0 < 0.5 + 0.5
    assert st.ask("ASK {}") is True  # the store answers again on a new connection
    st.close()


@pytest.fixture(scope="module")
def short_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A server with a 1 s request timeout holding 3,000 triples on 100 subjects."""
    with oxigraph_served(tmp_path_factory.mktemp("oxigraph-short"), "--timeout-s", "1") as (url, _):
        st = open_remote(url)
        st.add(URIRef("urn:g"), [(URIRef(f"urn:s{i % 100}"), URIRef("urn:p"), Literal(i)) for i in range(3000)])
        st.close()
        yield url


def test_the_connection_of_a_finished_thread_is_closed(server: str) -> None:
    import os

    st = open_remote(server)
    st.ask("ASK {}")
    before = len(os.listdir("/proc/self/fd")) if os.path.isdir("/proc/self/fd") else None
    for _ in range(50):  # the service runs each query on a thread of its own
        t = threading.Thread(target=st.ask, args=("ASK {}",))
        t.start()
        t.join()
    if before is not None:
        assert len(os.listdir("/proc/self/fd")) <= before + 2  # not one socket left per thread
    assert len(st._conns_all) <= 2
    st.close()


def test_connections_the_server_times_out_while_idle_are_replaced(short_server: str) -> None:
    # oxigraph serve --timeout-s answers an idle kept-alive connection with an unasked-for 500 and closes it
    for max_idle in (0.9, 60.0):  # replaced for its age, or (reused too long) for being readable
        st = open_remote(short_server, max_idle_s=max_idle)
        for _ in range(3):
            assert st.ask("ASK {}") is True
            time.sleep(1.6)
        st.close()


def test_an_answer_the_server_cut_short_at_its_time_limit_is_a_remote_store_error(short_server: str) -> None:
    # oxigraph ends a query it stops with a 200 whose body breaks off: never taken for results, never a 400
    st = open_remote(short_server, scope="all")
    with pytest.raises(RemoteStoreError):
        st.select("SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?d ?x ?y }")
    with pytest.raises(RemoteStoreError):
        st.construct("CONSTRUCT { ?a <urn:q> ?y } WHERE { ?a ?b ?c . ?d ?e ?f . ?d ?x ?y }")
    assert st.ask("ASK { <urn:s1> <urn:p> 1 }") is True
    st.close()


def test_a_url_that_is_not_http_is_refused_with_a_message() -> None:
    with pytest.raises(SDTError, match="not a SPARQL server URL"):
        open_remote("ftp://example.org")


# --------------------------------------------------------------- substitution (no server needed)


def test_substitution_replaces_bound_variables_but_not_in_strings_iris_or_values_headers() -> None:
    q = 'ASK { VALUES (?o) { (UNDEF) } ?o <urn:p?o> "?o" . FILTER NOT EXISTS { ?o <urn:q> ?x } } # ?o'
    out = substitute(q, {"o": URIRef("urn:a")})
    assert out == 'ASK { VALUES (?o) { (UNDEF) } <urn:a> <urn:p?o> "?o" . FILTER NOT EXISTS { <urn:a> <urn:q> ?x } } # ?o'


def test_substitution_keeps_projected_variables_named() -> None:
    out = substitute("SELECT ?o (STR(?o) AS ?s) WHERE { ?o ?p ?v }", {"o": URIRef("urn:a")})
    assert out == "SELECT (<urn:a> AS ?o) (STR(<urn:a>) AS ?s) WHERE { <urn:a> ?p ?v }"


@pytest.mark.parametrize("text,form", [("PREFIX a: <urn:x#>\nselect * {}", "SELECT"), ("# c\nASK {}", "ASK"),
                                       ("CONSTRUCT WHERE { ?s ?p ?o }", "CONSTRUCT"), ("DESCRIBE <urn:a>", "DESCRIBE"),
                                       ("DELETE WHERE { ?s ?p ?o }", "UPDATE"), ("hello world", "")])
def test_query_form_reads_past_the_prologue(text: str, form: str) -> None:
    assert query_form(text) == form


def test_hostile_corpus_against_the_server_store_gives_4xx_and_leaves_it(server: str) -> None:
    from fastapi.testclient import TestClient

    from tests.test_service_hostile import HOSTILE_NAMES, _snapshot, build_app, run_corpus

    sdt = SDT.load(backend=open_remote(server))
    sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="hostile-probe")
    client = TestClient(build_app(sdt), raise_server_exceptions=False)
    assert run_corpus(lambda m, p, **kw: client.request(m, p, **kw), sdt) == []
    before = _snapshot(sdt)
    for name in filter(None, HOSTILE_NAMES):  # the store API refuses before anything is sent
        with pytest.raises(SDTError):
            sdt.load_scene(load_scene_metadata("FloorPlan1"), graph=name)
    with pytest.raises(SDTError):
        sdt.store.add(URIRef("urn:a> ; DROP ALL ; <urn:b"), [(URIRef("urn:s"), URIRef("urn:p"), URIRef("urn:o"))])
    with pytest.raises(SDTError):
        sdt.store.update("LOAD <http://127.0.0.1:1/x>")
    assert _snapshot(sdt) == before
    sdt.drop_scene("hostile-probe")


def test_hostile_corpus_and_probes_on_one_live_connection_against_the_server_store(server: str) -> None:
    """0 x 500, no trace, no dropped connection: the corpus over a real socket, the store a real server."""
    from tests.proc_utils import served_in_thread
    from tests.test_service_hostile import PROBES, _snapshot, build_app, run_corpus

    sdt = SDT.load(backend=open_remote(server))
    sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="live-probe")  # the pair's graphs stay untouched
    with served_in_thread(build_app(sdt)) as url, httpx.Client(base_url=url, timeout=60) as c:
        assert run_corpus(lambda m, p, **kw: c.request(m, p, **kw), sdt) == []  # a reset connection raises
        before = _snapshot(sdt)
        # the memory bomb stays out: a remote server has no memory budget (docs/SERVICE.md says how to cap it)
        for label, how, kw in [p for p in PROBES if p[0] != "memory bomb"]:
            method, _, path = how.partition(" ")
            r = c.request(method, path or "/sparql", **kw)
            assert r.status_code != 500 and "Traceback" not in r.text, (label, r.status_code, r.text[:300])
            assert c.get("/health").status_code == 200, label  # the same connection still serves
        assert _snapshot(sdt) == before
    sdt.drop_scene("live-probe")


def test_a_server_gone_away_is_a_502_with_a_message_on_every_route(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from fastapi.testclient import TestClient

    from tests.test_service_hostile import build_app

    with oxigraph_served(tmp_path / "db", "--timeout-s", "11") as (url, proc):
        sdt = SDT.load(backend=open_remote(url))
        sdt.load_scene(load_scene_metadata("FloorPlan1"), graph="FloorPlan1")
        client = TestClient(build_app(sdt), raise_server_exceptions=False)
        assert client.post("/check", json={"action": "OpenObject", "object": "Fridge"}).json()["valid"] is True
        proc.terminate()
        proc.wait(10)
        for method, path, kw in (("POST", "/check", {"json": {"action": "OpenObject", "object": "Fridge"}}),
                                 ("GET", "/sparql", {"params": {"query": "ASK {}"}}),
                                 ("GET", "/scenes/FloorPlan1", {})):
            r = client.request(method, path, **kw)
            assert r.status_code == 502 and url in r.json()["detail"] and "Traceback" not in r.text, (path, r.text)
