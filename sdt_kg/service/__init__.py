"""The SDT as a web service: a SPARQL 1.1 Protocol endpoint plus C_a and scene routes.

:func:`create_app` builds a FastAPI app around one :class:`~sdt_kg.SDT`:

* ``/sparql`` — SPARQL 1.1 Protocol (GET ``?query=``, POST url-encoded ``query=``/``update=``,
  POST ``application/sparql-query`` / ``application/sparql-update``); results as SPARQL
  JSON, XML, CSV or TSV, graphs as Turtle, N-Triples, JSON-LD or RDF/XML (``Accept``
  header, or the ``format=`` parameter SPARQLWrapper sends). Read-only unless an update
  token is configured, then updates need ``Authorization: Bearer <token>``.
* ``POST /check`` — C_a with its explanation; ``GET /scenes``, ``GET /scenes/{id}``;
  ``GET /health``; FastAPI's ``/docs`` and ``/openapi.json``.

Every query runs under a time limit and a result-size limit, and request bodies are
capped; each failure is a 4xx with a message. sdt_kg never imports the simulator: scene
metadata comes from the ``scene_loader`` callable the caller passes in (``sdt serve``
passes the vendored AI2-THOR scenes), and ``/plan`` is added by the planner package.
"""
from __future__ import annotations

import csv
import hmac
import io
import json
import logging
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence
from urllib.parse import parse_qs
from xml.sax.saxutils import escape, quoteattr

from fastapi import APIRouter, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, Field
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.term import Node

from .errors import SDTError, SDTQueryError, UnknownNameError
from .namespaces import PREFIXES, scene_graph
from .remote_store import query_form
from .store import OxigraphStore, RdflibStore, Store

log = logging.getLogger("sdt_kg.service")

__all__ = ["Limits", "ServiceError", "create_app", "negotiate", "serialize_results", "serialize_graph"]

SceneLoader = Callable[[str], Mapping[str, Any]]

# MIME types the endpoint speaks, with the names used by the ``format=`` parameter.
JSON_RESULTS = "application/sparql-results+json"
XML_RESULTS = "application/sparql-results+xml"
RESULT_TYPES = {JSON_RESULTS: "json", XML_RESULTS: "xml", "text/csv": "csv", "text/tab-separated-values": "tsv",
                "application/json": "json", "application/xml": "xml", "text/xml": "xml"}
GRAPH_TYPES = {"text/turtle": "turtle", "application/n-triples": "nt", "application/ld+json": "json-ld",
               "application/rdf+xml": "xml", "text/plain": "nt", "application/x-turtle": "turtle"}
_FORMAT_PARAM = {
    "json": (JSON_RESULTS, "application/ld+json"), "xml": (XML_RESULTS, "application/rdf+xml"),
    "csv": ("text/csv", None), "tsv": ("text/tab-separated-values", None),
    "turtle": (None, "text/turtle"), "ttl": (None, "text/turtle"), "n3": (None, "text/turtle"),
    "nt": (None, "application/n-triples"), "ntriples": (None, "application/n-triples"),
    "n-triples": (None, "application/n-triples"), "json-ld": (None, "application/ld+json"),
    "jsonld": (None, "application/ld+json"), "rdf+xml": (None, "application/rdf+xml"), "rdf": (None, "application/rdf+xml"),
}
_CONTENT_TYPE = {"json": JSON_RESULTS, "xml": XML_RESULTS, "csv": "text/csv; charset=utf-8",
                 "tsv": "text/tab-separated-values; charset=utf-8"}
_GRAPH_CONTENT_TYPE = {"turtle": "text/turtle; charset=utf-8", "nt": "application/n-triples",
                       "json-ld": "application/ld+json", "xml": "application/rdf+xml"}


@dataclass(frozen=True)
class Limits:
    """What one request may cost: wall time, result rows/triples, body and query size."""

    query_timeout_s: float = 10.0
    max_results: int = 10_000
    max_request_bytes: int = 4 * 1024 * 1024  # a full scene state for /check fits easily
    max_query_chars: int = 100_000
    workers: int = 4  # threads that run queries; a runaway query occupies one, not the server


class ServiceError(Exception):
    """An error answered with ``status`` and a message (never a stack trace)."""

    def __init__(self, status: int, message: str, headers: Mapping[str, str] | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.headers = dict(headers or {})


class _ResultTooLarge(Exception):
    pass


class _Deadline(Exception):
    pass


# ---------------------------------------------------------------------------------- content negotiation


def _accept_list(accept: str | None) -> list[tuple[str, float]]:
    """``Accept`` header → [(mime, q)] sorted by preference (stable for equal q)."""
    out: list[tuple[str, float, int]] = []
    for i, part in enumerate((accept or "").split(",")):
        bits = [b.strip() for b in part.split(";")]
        mime = bits[0].lower()
        if not mime:
            continue
        q = 1.0
        for b in bits[1:]:
            if b.startswith("q="):
                try:
                    q = float(b[2:])
                except ValueError:
                    q = 0.0
        if q > 0:
            out.append((mime, q, i))
    out.sort(key=lambda t: (-t[1], t[2]))
    return [(m, q) for m, q, _ in out]


def negotiate(kind: str, accept: str | None, format_param: str | None = None) -> str:
    """The serialization for a result ``kind`` (``"results"`` or ``"graph"``) from Accept / ``format=``.

    >>> negotiate("results", "text/csv;q=0.5, application/sparql-results+xml")
    'xml'
    >>> negotiate("graph", None, "nt")
    'nt'
    """
    table = RESULT_TYPES if kind == "results" else GRAPH_TYPES
    default = "json" if kind == "results" else "turtle"
    if format_param:
        pair = _FORMAT_PARAM.get(format_param.strip().lower())
        mime = pair and (pair[0] if kind == "results" else pair[1])
        if mime:
            return table[mime]
        # an unknown or unfitting format= is ignored in favour of Accept, as common endpoints do
    prefs = _accept_list(accept)
    if not prefs:
        return default
    for mime, _ in prefs:
        if mime in table:
            return table[mime]
        if mime in ("*/*", "application/*", "text/*"):
            return default
    offered = ", ".join(sorted({m for m in table if "sparql" in m or m in ("text/csv", "text/turtle", "application/n-triples",
                                                                             "text/tab-separated-values", "application/ld+json",
                                                                             "application/rdf+xml")}))
    raise ServiceError(406, f"cannot answer a {'SELECT/ASK' if kind == 'results' else 'CONSTRUCT/DESCRIBE'} query as "
                            f"{accept!r}; offered: {offered}")


# ---------------------------------------------------------------------------------- serializers


def _json_term(t: Node) -> dict[str, str]:
    if isinstance(t, URIRef):
        return {"type": "uri", "value": str(t)}
    if isinstance(t, BNode):
        return {"type": "bnode", "value": str(t)}
    assert isinstance(t, Literal)
    d = {"type": "literal", "value": str(t)}
    if t.language:
        d["xml:lang"] = t.language
    elif t.datatype is not None:
        d["datatype"] = str(t.datatype)
    return d


def _xml_term(t: Node) -> str:
    if isinstance(t, URIRef):
        return f"<uri>{escape(str(t))}</uri>"
    if isinstance(t, BNode):
        return f"<bnode>{escape(str(t))}</bnode>"
    assert isinstance(t, Literal)
    attr = f" xml:lang={quoteattr(t.language)}" if t.language else (
        f" datatype={quoteattr(str(t.datatype))}" if t.datatype is not None else "")
    return f"<literal{attr}>{escape(str(t))}</literal>"


def _tsv_term(t: Node | None) -> str:
    if t is None:
        return ""
    if isinstance(t, URIRef):
        return f"<{t}>"
    if isinstance(t, BNode):
        return f"_:{t}"
    assert isinstance(t, Literal)
    lex = str(t).replace("\\", "\\\\").replace('"', '\\"').replace("\t", "\\t").replace("\n", "\\n").replace("\r", "\\r")
    if t.language:
        return f'"{lex}"@{t.language}'
    if t.datatype is not None:
        return f'"{lex}"^^<{t.datatype}>'
    return f'"{lex}"'


def serialize_results(fmt: str, names: Sequence[str], rows: Sequence[Sequence[Node | None]] | None,
                      boolean: bool | None = None) -> bytes:
    """SPARQL results (SELECT rows or an ASK boolean) in ``json``, ``xml``, ``csv`` or ``tsv``."""
    if fmt == "json":
        if boolean is not None:
            return json.dumps({"head": {}, "boolean": boolean}).encode()
        bindings = [{n: _json_term(v) for n, v in zip(names, r) if v is not None} for r in rows or ()]
        return json.dumps({"head": {"vars": list(names)}, "results": {"bindings": bindings}}, ensure_ascii=False).encode()
    if fmt == "xml":
        out = ['<?xml version="1.0"?>', '<sparql xmlns="http://www.w3.org/2005/sparql-results#">', "<head>"]
        if boolean is not None:
            out += ["</head>", f"<boolean>{'true' if boolean else 'false'}</boolean>", "</sparql>"]
            return "\n".join(out).encode()
        out += [f"<variable name={quoteattr(n)}/>" for n in names] + ["</head>", "<results>"]
        for r in rows or ():
            out.append("<result>" + "".join(f"<binding name={quoteattr(n)}>{_xml_term(v)}</binding>"
                                            for n, v in zip(names, r) if v is not None) + "</result>")
        out += ["</results>", "</sparql>"]
        return "\n".join(out).encode()
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\r\n")
        if boolean is not None:  # not defined by the CSV results spec; the common convention
            w.writerow(["boolean"])
            w.writerow(["true" if boolean else "false"])
        else:
            w.writerow(names)
            for r in rows or ():
                w.writerow(["" if v is None else (f"_:{v}" if isinstance(v, BNode) else str(v)) for v in r])
        return buf.getvalue().encode()
    if fmt == "tsv":
        if boolean is not None:
            return f"?boolean\n{'true' if boolean else 'false'}\n".encode()
        lines = ["\t".join("?" + n for n in names)] + ["\t".join(_tsv_term(v) for v in r) for r in rows or ()]
        return ("\n".join(lines) + "\n").encode()
    raise ServiceError(406, f"unknown results format {fmt!r}")


def serialize_graph(fmt: str, graph: Graph) -> bytes:
    """A graph in ``turtle``, ``nt``, ``json-ld`` or ``xml`` (RDF/XML)."""
    for p, iri in PREFIXES.items():
        graph.bind(p, iri, override=False)
    data = graph.serialize(format=fmt, encoding="utf-8")
    return data if isinstance(data, bytes) else data.encode()


# ---------------------------------------------------------------------------------- query execution


class _Engine:
    """Runs queries under the limits; embedded Oxigraph is iterated lazily so limits stop it early."""

    def __init__(self, store: Store, limits: Limits, lock: threading.RLock) -> None:
        self.store = store
        self.limits = limits
        self.lock = lock
        self.slots = threading.BoundedSemaphore(limits.workers)
        # pyoxigraph reads are snapshot-isolated and thread-safe; other stores read under the write lock
        self.lock_reads = not isinstance(store, OxigraphStore)

    def run(self, fn: Callable[[float], Any], write: bool = False) -> Any:
        """Run ``fn(deadline)`` on a daemon worker thread and wait at most the time limit for it."""
        limit = self.limits.query_timeout_s
        deadline = time.monotonic() + limit
        if not self.slots.acquire(timeout=min(limit, 1.0)):
            raise ServiceError(429, f"all {self.limits.workers} query workers are busy with earlier queries; retry later",
                               {"Retry-After": str(max(1, int(limit)))})
        box: dict[str, Any] = {}

        def work() -> None:
            try:
                box["value"] = self._locked(fn, deadline) if (write or self.lock_reads) else fn(deadline)
            except BaseException as exc:  # handed to the request thread
                box["error"] = exc
            finally:
                self.slots.release()

        # a daemon thread: a query that outlives its limit never blocks the process from exiting
        t = threading.Thread(target=work, name="sparql-query", daemon=True)
        t.start()
        t.join(limit + 0.5)
        timed_out = ServiceError(408, f"the query ran past the time limit of {limit:g} s; "
                                      "narrow it (LIMIT, more specific patterns)")
        if t.is_alive():
            raise timed_out
        err = box.get("error")
        if isinstance(err, _Deadline):
            raise timed_out
        if isinstance(err, _ResultTooLarge):
            raise ServiceError(413, f"the result has more than {self.limits.max_results} rows/triples, the "
                                    "service's result-size limit; add a LIMIT or narrow the query")
        if err is not None:
            raise err
        return box.get("value")

    def _locked(self, fn: Callable[[float], Any], deadline: float) -> Any:
        if not self.lock.acquire(timeout=max(0.0, deadline - time.monotonic())):
            raise _Deadline()
        try:
            return fn(deadline)
        finally:
            self.lock.release()

    def _drain(self, res: Any, conv: Callable[[Any], Any], deadline: float) -> tuple[list[Any], type[Exception] | None]:
        """Pull results one by one until done, the row limit or the deadline (then say which stopped it)."""
        out: list[Any] = []
        for i, item in enumerate(res, 1):
            if i > self.limits.max_results:
                return out, _ResultTooLarge
            if i % 64 == 0 and time.monotonic() > deadline:
                return out, _Deadline
            out.append(conv(item))
        return out, None

    def _ox_query(self, query: str, default_graphs: list[str]):  # type: ignore[no-untyped-def]
        st = self.store
        assert isinstance(st, OxigraphStore)
        ox = st._ox
        kwargs: dict[str, Any] = {"prefixes": PREFIXES}
        if default_graphs:
            kwargs["default_graph"] = [ox.NamedNode(g) for g in default_graphs]
        else:
            kwargs["use_default_graph_as_union"] = True
        try:
            return st.store.query(query, **kwargs)
        except (SyntaxError, RuntimeError, OSError, ValueError, TypeError) as exc:
            raise SDTQueryError(query, str(exc)) from exc

    def select(self, query: str, default_graphs: list[str]) -> tuple[list[str], list[tuple[Node | None, ...]]]:
        def go(deadline: float) -> tuple[list[str], list[tuple[Node | None, ...]]]:
            if isinstance(self.store, OxigraphStore):
                res = self._ox_query(query, default_graphs)
                if not isinstance(res, self.store._ox.QuerySolutions):
                    del res  # dropped here, on its own thread
                    raise SDTQueryError(query, "expected a SELECT query")
                names = [v.value for v in res.variables]
                conv = self.store._from_ox
                rows, stop = self._drain(res, lambda sol: tuple(conv(sol[n]) for n in names), deadline)
                del res  # pyoxigraph results must be dropped on the thread that made them
                if stop is not None:
                    raise stop()
                return names, rows
            self._no_dataset(default_graphs)
            names, rows = self.store.select(query)
            if len(rows) > self.limits.max_results:
                raise _ResultTooLarge()
            return names, list(rows)

        return self.run(go)

    def ask(self, query: str, default_graphs: list[str]) -> bool:
        def go(deadline: float) -> bool:
            if isinstance(self.store, OxigraphStore):
                res = self._ox_query(query, default_graphs)
                if not isinstance(res, self.store._ox.QueryBoolean):
                    del res  # dropped here, on its own thread
                    raise SDTQueryError(query, "expected an ASK query")
                return bool(res)
            self._no_dataset(default_graphs)
            return self.store.ask(query)

        return self.run(go)

    def construct(self, query: str, default_graphs: list[str]) -> Graph:
        def go(deadline: float) -> Graph:
            if isinstance(self.store, OxigraphStore):
                res = self._ox_query(query, default_graphs)
                if not isinstance(res, self.store._ox.QueryTriples):
                    del res  # dropped here, on its own thread
                    raise SDTQueryError(query, "expected a CONSTRUCT or DESCRIBE query")
                conv = self.store._from_ox
                triples, stop = self._drain(res, lambda t: (conv(t.subject), conv(t.predicate), conv(t.object)), deadline)
                del res  # pyoxigraph results must be dropped on the thread that made them
                if stop is not None:
                    raise stop()
                g = Graph()
                for t in triples:
                    g.add(t)
                return g
            self._no_dataset(default_graphs)
            g = self.store.construct(query)
            if len(g) > self.limits.max_results:
                raise _ResultTooLarge()
            return g

        return self.run(go)

    def update(self, text: str) -> None:
        def go(deadline: float) -> None:
            st = self.store
            try:
                if hasattr(st, "update"):
                    st.update(text)  # type: ignore[attr-defined]  # e.g. RemoteStore
                elif isinstance(st, OxigraphStore):
                    st.store.update(text, prefixes=PREFIXES)
                elif isinstance(st, RdflibStore):
                    st.ds.update(text, initNs=PREFIXES)
                else:
                    raise ServiceError(501, f"the {st.name} store does not support SPARQL Update")
            except (SyntaxError, RuntimeError, OSError, ValueError, TypeError) as exc:
                raise SDTQueryError(text, str(exc)) from exc
            except Exception as exc:  # rdflib's parser raises pyparsing errors
                if isinstance(exc, (ServiceError, SDTError)):
                    raise
                raise SDTQueryError(text, str(exc)) from exc

        self.run(go)

    def _no_dataset(self, default_graphs: list[str]) -> None:
        if default_graphs:
            raise ServiceError(400, f"default-graph-uri is not supported by the {self.store.name} store; "
                                    "use GRAPH <...> in the query")


# ---------------------------------------------------------------------------------- request models


class CheckRequest(BaseModel):
    """A C_a request: the paper's triplet plus where to evaluate it."""

    action: str = Field(..., description="an sdt:Action name, e.g. PutObject", examples=["PutObject"])
    object: str | None = Field(None, description="objectId, type name or the paper's slice form", examples=["Apple"])
    target: str | int | None = Field(None, description="receptacle for PutObject (objectId or type); 0 or null = none",
                                     examples=["Fridge"])
    scene: str | None = Field(None, description="a loaded or loadable scene, e.g. FloorPlan1; default: the served one")
    state: dict[str, Any] | None = Field(None, description="ai2thor metadata ({objects: [...], agent: {...}}) to check "
                                                           "against instead of the scene's stored state")


class CheckResponse(BaseModel):
    valid: bool
    explanation: str
    failed_parts: list[str]
    action: str
    object: str | None
    target: str | None
    triplet: list[Any]
    scene: str
    candidates_tried: int


# ---------------------------------------------------------------------------------- the app


class _BodyLimit:
    """ASGI middleware: refuse request bodies over ``limit`` bytes with 413 before the app sees them."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: dict, receive: Callable, send: Callable) -> None:  # type: ignore[type-arg]
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._refuse(send, int(declared))
            return
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:  # buffer the body (bounded), so a chunked upload is measured too
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            body = msg.get("body", b"")
            size += len(body)
            if size > self.limit:
                await self._refuse(send, size)
                return
            chunks.append(body)
            more = msg.get("more_body", False)
        data = b"".join(chunks)
        sent = False

        async def replay() -> dict:  # type: ignore[type-arg]
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _refuse(self, send: Callable, size: int) -> None:  # type: ignore[type-arg]
        body = json.dumps({"detail": f"request body too large ({size} bytes > limit {self.limit} bytes)"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


def create_app(
    sdt: Any,
    *,
    scene_loader: SceneLoader | None = None,
    scene_names: Callable[[], Iterable[str]] | None = None,
    update_token: str | None = None,
    limits: Limits | None = None,
    routers: Iterable[APIRouter] = (),
    title: str = "sdt-planner SDT service",
) -> FastAPI:
    """A FastAPI app serving ``sdt`` (an :class:`~sdt_kg.SDT`); see the module docstring for the routes.

    ``scene_loader(name)`` returns ai2thor metadata for a scene name (for ``/scenes/{id}`` and
    ``/check`` on scenes not yet loaded); ``scene_names()`` lists the loadable ones.
    ``update_token`` enables SPARQL Update for requests bearing it. ``routers`` are added
    as they are (the planner adds ``/plan`` this way); they find the SDT and its lock on
    ``request.app.state``.
    """
    limits = limits or Limits()
    lock = threading.RLock()  # one writer at a time: scene loads, /check states, updates
    engine = _Engine(sdt.store, limits, lock)
    app = FastAPI(title=title, version="0.1.0",
                  description="SPARQL 1.1 Protocol endpoint and C_a checks over the Semantic Digital Twin of AI2-THOR.")
    app.state.sdt = sdt
    app.state.lock = lock
    app.state.limits = limits
    app.state.scene_loader = scene_loader
    app.state.scene_names = scene_names
    app.add_middleware(_BodyLimit, limit=limits.max_request_bytes)

    # -- errors: always a status and a message ------------------------------------------
    @app.exception_handler(ServiceError)
    async def _service_error(request: Request, exc: ServiceError) -> JSONResponse:
        return JSONResponse({"detail": exc.message}, status_code=exc.status, headers=exc.headers)

    @app.exception_handler(SDTQueryError)
    async def _query_error(request: Request, exc: SDTQueryError) -> JSONResponse:
        return JSONResponse({"detail": f"malformed or failing SPARQL: {exc.message}"}, status_code=400)

    @app.exception_handler(UnknownNameError)
    async def _unknown(request: Request, exc: UnknownNameError) -> JSONResponse:
        return JSONResponse({"detail": str(exc), "close_matches": exc.close_matches},
                            status_code=404 if exc.kind.startswith("scene") else 422)

    @app.exception_handler(SDTError)
    async def _sdt_error(request: Request, exc: SDTError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        msgs = ["{}: {}".format(".".join(str(x) for x in e.get("loc", ()) if x != "body") or "body", e.get("msg"))
                for e in exc.errors()]
        return JSONResponse({"detail": "invalid request: " + "; ".join(msgs)}, status_code=422)

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:  # a bug: say so, without a trace
        log.exception("internal error on %s", request.url.path)
        return JSONResponse({"detail": f"internal error ({type(exc).__name__}); see the server log"}, status_code=500)

    # -- helpers ---------------------------------------------------------------------
    def known_scenes() -> list[str]:
        return list(scene_names()) if scene_names else []

    def ensure_scene(name: str) -> str:
        """Load a scene on first use (the served default graph is kept)."""
        with lock:
            if name in sdt.scenes():
                return name
            if scene_loader is None:
                raise UnknownNameError("scene", name, sdt.scenes())
            try:
                md = scene_loader(name)
            except (ValueError, KeyError, FileNotFoundError) as exc:
                raise UnknownNameError("scene", name, list(sdt.scenes()) + known_scenes()) from exc
            prev = sdt.default_graph
            sdt.load_scene(md, graph=name)
            if prev is not None:
                sdt.default_graph = prev
            return name

    app.state.ensure_scene = ensure_scene

    # -- SPARQL ----------------------------------------------------------------------
    def answer_query(request: Request, query: str, params: Mapping[str, list[str]]) -> Response:
        if len(query) > limits.max_query_chars:
            raise ServiceError(413, f"query too long ({len(query)} characters > limit {limits.max_query_chars})")
        form = query_form(query)
        if form == "UPDATE":
            raise ServiceError(400, "this is a SPARQL Update: send it as POST update=... or application/sparql-update")
        if not form:
            raise ServiceError(400, "malformed SPARQL: expected a SELECT, ASK, CONSTRUCT or DESCRIBE query")
        graphs = [g for g in params.get("default-graph-uri", []) if g and g != "urn:x-rdflib:default"]
        fmt_param = (params.get("format") or params.get("output") or [None])[0]
        accept = request.headers.get("accept")
        if form in ("SELECT", "ASK"):
            fmt = negotiate("results", accept, fmt_param)
            if form == "ASK":
                body = serialize_results(fmt, [], None, boolean=engine.ask(query, graphs))
            else:
                names, rows = engine.select(query, graphs)
                body = serialize_results(fmt, names, rows)
            return Response(body, media_type=_CONTENT_TYPE[fmt])
        fmt = negotiate("graph", accept, fmt_param)
        g = engine.construct(query, graphs)
        return Response(serialize_graph(fmt, g), media_type=_GRAPH_CONTENT_TYPE[fmt])

    def answer_update(request: Request, update: str) -> Response:
        if not update_token:
            raise ServiceError(403, "SPARQL Update is disabled: this endpoint is read-only "
                                    "(start `sdt serve --update-token TOKEN` to allow updates with that token)")
        auth = request.headers.get("authorization", "")
        given = auth[7:].strip() if auth.lower().startswith("bearer ") else ""
        if not given:
            raise ServiceError(401, "SPARQL Update needs 'Authorization: Bearer <token>'",
                               {"WWW-Authenticate": 'Bearer realm="sdt"'})
        if not hmac.compare_digest(given.encode(), update_token.encode()):
            raise ServiceError(403, "SPARQL Update refused: wrong token")
        if len(update) > limits.max_query_chars:
            raise ServiceError(413, f"update too long ({len(update)} characters > limit {limits.max_query_chars})")
        engine.update(update)
        return Response(status_code=204)

    @app.get("/sparql", tags=["SPARQL"], summary="SPARQL 1.1 query (GET ?query=)",
             responses={200: {"content": {JSON_RESULTS: {}, XML_RESULTS: {}, "text/csv": {}, "text/turtle": {}}}})
    def sparql_get(request: Request) -> Response:
        params = parse_qs(request.url.query, keep_blank_values=True)
        if "update" in params:
            raise ServiceError(400, "SPARQL Update must be sent with POST (update=... or application/sparql-update)")
        queries = params.get("query")
        if not queries:
            raise ServiceError(400, "missing the 'query' parameter: GET /sparql?query=SELECT...")
        if len(queries) > 1:
            raise ServiceError(400, "more than one 'query' parameter")
        return answer_query(request, queries[0], params)

    @app.post("/sparql", tags=["SPARQL"], summary="SPARQL 1.1 query or update (POST)",
              openapi_extra={"requestBody": {"content": {
                  "application/x-www-form-urlencoded": {"schema": {"type": "object", "properties": {
                      "query": {"type": "string"}, "update": {"type": "string"}}}},
                  "application/sparql-query": {"schema": {"type": "string"}},
                  "application/sparql-update": {"schema": {"type": "string"}}}}})
    async def sparql_post(request: Request) -> Response:
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        raw = await request.body()
        params = parse_qs(request.url.query, keep_blank_values=True)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ServiceError(400, "the request body is not UTF-8") from None
        if ctype == "application/sparql-query":
            return await _in_thread(answer_query, request, text, params)
        if ctype == "application/sparql-update":
            return await _in_thread(answer_update, request, text)
        if ctype in ("application/x-www-form-urlencoded", ""):
            form = parse_qs(text, keep_blank_values=True)
            merged = {**params, **{k: v for k, v in form.items() if k not in ("query", "update")}}
            if "query" in form and "update" in form:
                raise ServiceError(400, "send either 'query' or 'update', not both")
            if "update" in form:
                return await _in_thread(answer_update, request, form["update"][0])
            if "query" in form:
                return await _in_thread(answer_query, request, form["query"][0], merged)
            raise ServiceError(400, "missing 'query' or 'update' in the form body")
        raise ServiceError(415, f"unsupported content type {ctype!r}: use application/x-www-form-urlencoded, "
                                "application/sparql-query or application/sparql-update")

    # -- C_a -------------------------------------------------------------------------
    @app.post("/check", tags=["SDT"], response_model=CheckResponse,
              summary="C_a: may this action run on this object (and target) now? With the reason if not.")
    def check(req: CheckRequest) -> CheckResponse:
        target = None if req.target in (None, 0, "0", "") else str(req.target)
        with lock:
            if req.state is not None:
                graph = f"{req.scene or 'request'}-check-{uuid.uuid4().hex[:8]}"  # private to this request
                prev = sdt.default_graph
                try:
                    sdt.load_scene(req.state, graph=graph)
                    r = sdt.check(req.action, req.object, target, graph=graph)
                finally:
                    if graph in sdt.scenes():
                        sdt.drop_scene(graph)
                    sdt.default_graph = prev
                scene = req.scene or "request"
            else:
                scene = req.scene or sdt.default_graph
                if scene is None:
                    raise ServiceError(422, "no scene: pass 'scene' (e.g. FloorPlan1) or 'state', or start the "
                                            "service with --scene")
                ensure_scene(scene)
                r = sdt.check(req.action, req.object, target, graph=scene)
        d = r.to_dict()
        return CheckResponse(**d, triplet=r.triplet(), scene=scene, candidates_tried=getattr(r, "candidates_tried", 1))

    # -- scenes ----------------------------------------------------------------------
    @app.get("/scenes", tags=["SDT"], summary="Scenes loaded in the SDT and scenes that can be loaded")
    def scenes() -> dict[str, Any]:
        return {"default": sdt.default_graph, "loaded": sdt.scenes(), "available": known_scenes()}

    @app.get("/scenes/{scene_id}", tags=["SDT"], summary="A scene's ABox (Turtle, N-Triples or JSON-LD by Accept)",
             responses={200: {"content": {"text/turtle": {}, "application/ld+json": {}, "application/n-triples": {}}}})
    def scene(scene_id: str, request: Request) -> Response:
        fmt = negotiate("graph", request.headers.get("accept"), request.query_params.get("format"))
        name = ensure_scene(scene_id)
        with lock:
            g = sdt.store.graph(scene_graph(name))
        return Response(serialize_graph(fmt, g), media_type=_GRAPH_CONTENT_TYPE[fmt])

    @app.get("/health", tags=["service"], summary="Liveness and what is served")
    def health() -> dict[str, Any]:
        return {"status": "ok", "store": sdt.store.name, "reasoner": getattr(sdt.closure, "reasoner", sdt.reasoner),
                "scenes": sdt.scenes(), "update_enabled": bool(update_token),
                "limits": {"query_timeout_s": limits.query_timeout_s, "max_results": limits.max_results,
                           "max_request_bytes": limits.max_request_bytes}}

    for r in routers:
        app.include_router(r)
    return app


async def _in_thread(fn: Callable[..., Response], *args: Any) -> Response:
    """Run a blocking handler off the event loop (queries wait on their worker thread)."""
    from starlette.concurrency import run_in_threadpool

    return await run_in_threadpool(fn, *args)
