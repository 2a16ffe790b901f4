"""The documented clients and the docs page against the README's server, `sdt serve --scene FloorPlan1`.

One real `sdt serve` subprocess on a free loopback port serves the module. SPARQLWrapper
and rdflib's SPARQLStore run the examples of docs/SERVICE.md unchanged; a result over the
limit is a 413 that says how to page; /docs renders offline in headless Chromium (Debian's
`chromium` package, which .ci/run installs; skipped with the reason when it is absent).
"""
from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import httpx
import pytest

from tests.proc_utils import stop

ROOT = Path(__file__).resolve().parents[1]
SDT_NS = "https://w3id.org/sdt-planner/ontology#"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "planner.cli", "serve", "--scene", "FloorPlan1", "--port", str(port),
                             "--log-level", "warning"], cwd=tmp_path_factory.mktemp("serve"), env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            if proc.poll() is not None:
                pytest.fail(f"sdt serve exited: {proc.stdout.read().decode()[-2000:]}")  # type: ignore[union-attr]
            try:
                if httpx.get(url + "/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                pytest.fail("sdt serve did not come up within 120 s")
            time.sleep(0.2)
        yield url
    finally:
        stop(proc)


def test_sparqlwrapper_example_of_the_docs_works(served: str) -> None:
    from SPARQLWrapper import JSON, SPARQLWrapper

    w = SPARQLWrapper(served + "/sparql")
    w.setQuery("SELECT ?r WHERE { ?r sdt:accepts sdt:Apple } ORDER BY ?r")
    w.setReturnFormat(JSON)
    got = [b["r"]["value"] for b in w.query().convert()["results"]["bindings"]]  # type: ignore[index, union-attr]
    assert SDT_NS + "Fridge" in got and got == sorted(got)


def test_rdflib_sparqlstore_example_of_the_docs_works(served: str) -> None:
    from rdflib import Graph, URIRef
    from rdflib.plugins.stores.sparqlstore import SPARQLStore

    g = Graph(store=SPARQLStore(served + "/sparql"))
    accepts = list(g.triples((None, URIRef(SDT_NS + "accepts"), URIRef(SDT_NS + "Apple"))))
    assert (URIRef(SDT_NS + "Fridge"), URIRef(SDT_NS + "accepts"), URIRef(SDT_NS + "Apple")) in accepts
    page = list(g.query("SELECT ?s ?p ?o WHERE { ?s ?p ?o } ORDER BY ?s ?p ?o LIMIT 5000 OFFSET 5000"))
    assert len(page) == 5000


def test_a_result_over_the_limit_is_413_saying_how_to_page(served: str) -> None:
    r = httpx.get(served + "/sparql", params={"query": "SELECT * WHERE { ?s ?p ?o }"}, timeout=60)
    assert r.status_code == 413
    detail = r.json()["detail"]
    assert "LIMIT 10000 OFFSET 0" in detail and "OFFSET 10000" in detail and "ORDER BY" in detail


def test_openapi_declares_the_sparql_parameters_and_the_plan_response(served: str) -> None:
    spec = httpx.get(served + "/openapi.json", timeout=10).json()
    get = spec["paths"]["/sparql"]["get"]
    assert {"name": "query", "in": "query", "required": True}.items() <= next(
        p for p in get["parameters"] if p["name"] == "query").items()
    plan = spec["paths"]["/plan"]["post"]["responses"]["200"]["content"]["application/json"]["schema"]
    assert plan == {"$ref": "#/components/schemas/PlanResponse"}
    assert {"success", "steps", "failures"} <= set(spec["components"]["schemas"]["PlanResponse"]["properties"])
    check = spec["paths"]["/check"]["post"]["responses"]["200"]["content"]["application/json"]["schema"]
    assert check == {"$ref": "#/components/schemas/CheckResponse"}


def test_docs_page_needs_nothing_from_outside(served: str) -> None:
    html = httpx.get(served + "/docs", timeout=10).text
    assert "<script" not in html.lower()
    assert not re.findall(r"(?:src|href)=[\"']?(?:https?:)?//", html)  # no CDN, no external asset
    for path in ("/sparql", "/check", "/plan", "/scenes/{scene_id}", "/health"):
        assert f"<code class=path>{path}</code>" in html


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def test_docs_render_offline_in_headless_chromium(served: str, tmp_path: Path) -> None:
    browser = _chromium()
    if browser is None:
        pytest.skip("no headless browser: install Debian's `chromium` package (.ci/run does) to run this test")
    # a dead proxy for everything but loopback: any asset from outside would fail to load
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
           f"--user-data-dir={tmp_path / 'profile'}", "--proxy-server=http://127.0.0.1:9",
           "--proxy-bypass-list=127.0.0.1", "--virtual-time-budget=5000", "--dump-dom", served + "/docs"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-1000:]
    dom = p.stdout
    for path in ("/sparql", "/check", "/plan", "/scenes", "/health"):
        assert path in dom, (path, dom[:500])
    assert "query" in dom and "CheckResponse" in dom  # parameters and models rendered
