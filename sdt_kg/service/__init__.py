"""The SDT as a web service: a SPARQL 1.1 Protocol endpoint plus C_a and scene routes.

:func:`create_app` builds a FastAPI app around one :class:`~sdt_kg.SDT`:

* ``/sparql`` — SPARQL 1.1 Protocol (GET ``?query=``, POST url-encoded ``query=``/``update=``,
  POST ``application/sparql-query`` / ``application/sparql-update``); results as SPARQL
  JSON, XML, CSV or TSV, graphs as Turtle, N-Triples, JSON-LD or RDF/XML (``Accept``
  header, or the ``format=`` parameter SPARQLWrapper sends). ``default-graph-uri`` /
  ``named-graph-uri`` and ``FROM`` / ``FROM NAMED`` set the dataset as the protocol says.
  Read-only unless an update token is configured; reads can require a token too.
* ``POST /check`` — C_a with its explanation; ``GET /scenes``, ``GET /scenes/{id}``;
  ``GET /health``; an offline ``/docs`` page and ``/openapi.json``.

Hostile input is stopped at the edge: names are validated before they reach an IRI, a
query is bounded in size and nesting before any parser sees it, SERVICE and LOAD are
refused unless their host is allowed. Work is bounded: each query (and each ``/check``
with a ``state``, and each update's dry run) runs in a forked child process
(:mod:`sdt_kg.service.sandbox`) that is killed at its time limit and capped in memory.
Every failure is a 4xx with a message; a bug is a 500 with a request id, its trace in the
server log. sdt_kg never imports the simulator: scene metadata comes from the
``scene_loader`` callable the caller passes in, and ``/plan`` is added by the planner package.
"""
from __future__ import annotations

import collections
import contextlib
import hmac
import json
import logging
import re
import threading
import time
import traceback
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping
from urllib.parse import parse_qs

from fastapi import APIRouter, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from pydantic import BaseModel, Field
from rdflib import Graph

from ..errors import QueryTimeout, RemoteStoreError, SDTError, SDTQueryError, UnknownNameError
from ..namespaces import PREFIXES, InvalidNameError, check_graph_name, check_iri, check_object_id, check_object_type, scene_graph
from ..store import OxigraphStore, QueryRefused, RdflibStore, RefusalReason, guard_query, query_form, tokens
from .docs import docs_page
from .errors import ServiceError
from .formats import (GRAPH_CONTENT_TYPE, JSON_RESULTS, RESULT_CONTENT_TYPE, XML_RESULTS, negotiate,
                      serialize_graph, serialize_results)
from .sandbox import Sandbox, forkable

log = logging.getLogger("sdt_kg.service")

__all__ = ["Limits", "ServiceError", "create_app", "negotiate", "serialize_results", "serialize_graph", "validate_state"]

SceneLoader = Callable[[str], Mapping[str, Any]]


@dataclass(frozen=True)
class Limits:
    """What one request may cost: wall time, result rows/triples, memory, body and query size."""

    query_timeout_s: float = 10.0
    max_results: int = 10_000
    max_request_bytes: int = 4 * 1024 * 1024  # a full scene state for /check fits easily
    max_query_chars: int = 100_000
    workers: int = 4  # thread workers where queries cannot be forked (a remote store, Windows)
    max_children: int = 32  # forked query processes at once; more wait up to 1 s, then 429
    memory_bytes: int = 512 * 1024 * 1024  # address space one query may add
    max_scenes: int = 8  # scenes loaded on demand (LRU); the ones served from the start stay
    max_state_objects: int = 5000


# ---------------------------------------------------------------------------------- errors


def error_payload(exc: BaseException) -> tuple[int, dict[str, Any], dict[str, str]]:
    """``(status, JSON body, headers)`` for an exception: every known failure is a 4xx with a message."""
    if isinstance(exc, ServiceError):
        return exc.status, {"detail": exc.message, **exc.extra}, exc.headers
    if isinstance(exc, QueryRefused):
        status = 413 if exc.reason is RefusalReason.TOO_LONG else 400
        return status, {"detail": f"query refused: {exc.message}", "reason": exc.reason.value}, {}
    if isinstance(exc, QueryTimeout):
        return 408, {"detail": f"the query ran past its time limit and was stopped: {exc.message}"}, {}
    if isinstance(exc, SDTQueryError):
        return 400, {"detail": f"malformed or failing SPARQL: {exc.message}"}, {}
    if isinstance(exc, RemoteStoreError):
        return 502, {"detail": f"the SPARQL server behind this service failed: {exc}"}, {}
    if isinstance(exc, InvalidNameError):
        return 422, {"detail": str(exc)}, {}
    if isinstance(exc, UnknownNameError):
        return (404 if exc.kind.startswith("scene") else 422), {"detail": str(exc), "close_matches": exc.close_matches}, {}
    if isinstance(exc, SDTError):
        return 422, {"detail": str(exc)}, {}
    if isinstance(exc, RecursionError):
        return 400, {"detail": "the query is too deeply nested for the parser; simplify it"}, {}
    if isinstance(exc, MemoryError):
        return 413, {"detail": "the request needed more memory than its budget; narrow it"}, {}
    raise exc  # a bug: the caller answers 500 with a request id


def _paging_hint(limit: int) -> str:
    return (f"the result has more than {limit} rows/triples, the service's result-size limit; page through it with "
            f"ORDER BY and LIMIT {limit} OFFSET 0, then OFFSET {limit}, {2 * limit}, ... (or narrow the query)")


class _Guard:
    """ASGI middleware: a request id on every response, body size limit, optional read token,
    and a 500 with the request id (trace logged) for any bug, keeping the connection usable."""

    def __init__(self, app: Any, limit: int, read_tokens: tuple[str, ...] = ()) -> None:
        self.app = app
        self.limit = limit
        self.read_tokens = tuple(t.encode() for t in read_tokens)

    async def __call__(self, scope: dict, receive: Callable, send: Callable) -> None:  # type: ignore[type-arg]
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        rid = uuid.uuid4().hex[:12]
        scope.setdefault("state", {})["request_id"] = rid
        started = False

        async def send_with_id(msg: dict) -> None:  # type: ignore[type-arg]
            nonlocal started
            if msg["type"] == "http.response.start":
                started = True
                msg = {**msg, "headers": [*msg.get("headers", []), (b"x-request-id", rid.encode())]}
            await send(msg)

        headers = dict(scope.get("headers") or [])
        if self.read_tokens and scope.get("path") not in ("/health", "/docs", "/openapi.json"):
            auth = headers.get(b"authorization", b"")
            given = auth[7:].strip() if auth[:7].lower() == b"bearer " else b""
            ok = False
            for t in self.read_tokens:  # constant time, and every token is compared
                ok |= hmac.compare_digest(given, t)
            if not ok:
                await self._json(send_with_id, 401, "this service needs 'Authorization: Bearer <read token>'",
                                 [(b"www-authenticate", b'Bearer realm="sdt"')])
                return
        declared = headers.get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._too_large(send_with_id, int(declared))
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
                await self._too_large(send_with_id, size)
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

        try:
            await self.app(scope, replay, send_with_id)
        except Exception:  # a bug: log the trace with the id the client sees, answer without it
            log.error("internal error %s on %s %s\n%s", rid, scope.get("method"), scope.get("path"), traceback.format_exc())
            if not started:
                await self._json(send_with_id, 500, f"internal error (request id {rid}); the trace is in the server log")

    async def _too_large(self, send: Callable, size: int) -> None:  # type: ignore[type-arg]
        # the unread body makes the connection unusable: say so
        await self._json(send, 413, f"request body too large ({size} bytes > limit {self.limit} bytes)",
                         [(b"connection", b"close")])

    @staticmethod
    async def _json(send: Callable, status: int, detail: str, extra: list[tuple[bytes, bytes]] | None = None) -> None:  # type: ignore[type-arg]
        body = json.dumps({"detail": detail}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                *(extra or [])]})
        await send({"type": "http.response.body", "body": body})


# ---------------------------------------------------------------------------------- request models


class CheckRequest(BaseModel):
    """A C_a request: the paper's triplet plus where to evaluate it."""

    action: str = Field(..., description="an sdt:Action name, e.g. PutObject", examples=["PutObject"],
                        min_length=1, max_length=64, pattern=r"^[A-Za-z][A-Za-z0-9]*$")
    object: str | None = Field(None, description="objectId, type name or the paper's slice form", examples=["Apple"],
                               min_length=1, max_length=200, pattern=r"^[A-Za-z0-9 |+._-]+$")
    target: str | int | None = Field(None, description="receptacle for PutObject (objectId or type); 0 or null = none",
                                     examples=["Fridge"])
    scene: str | None = Field(None, description="a loaded or loadable scene, e.g. FloorPlan1; default: the served one",
                              max_length=64)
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
    no_op: bool = False
    note: str = ""


class ScenesResponse(BaseModel):
    default: str | None
    loaded: list[str]
    available: list[str]


_BOOL_FIELDS = ("isOpen", "isToggled", "isDirty", "isSliced", "isCooked", "isFilledWithLiquid", "isBroken", "isPickedUp",
                "isUsedUp", "visible", "isInteractable", "pickupable", "receptacle", "openable", "toggleable", "sliceable",
                "breakable", "cookable", "dirtyable", "canFillWithLiquid", "canBeUsedUp", "moveable", "isHeatSource",
                "isColdSource")
_NUM_FIELDS = ("openness", "distance", "mass")
_ID_LISTS = ("parentReceptacles", "receptacleObjectIds", "controlledObjects")
_STR_FIELDS = ("temperature", "fillLiquid", "name", "assetId")


def _where(i: int, key: str) -> str:
    return f"state.objects[{i}].{key}"


def validate_state(md: Any, max_objects: int = 5000) -> None:
    """Refuse ai2thor metadata whose shape or names break the AI2-THOR grammar (before it reaches the store)."""
    if not isinstance(md, Mapping):
        raise ServiceError(422, "state must be an object {objects: [...], agent: {...}}")
    objs = md.get("objects")
    if not isinstance(objs, list) or not objs:
        raise ServiceError(422, "state.objects must be a non-empty list of ai2thor object dicts")
    if len(objs) > max_objects:
        raise ServiceError(413, f"state has {len(objs)} objects, over the limit of {max_objects}")
    seen: set[str] = set()
    for i, o in enumerate(objs):
        if not isinstance(o, Mapping):
            raise ServiceError(422, f"state.objects[{i}] must be an object")
        try:
            oid = check_object_id(o.get("objectId"))  # type: ignore[arg-type]
            check_object_type(o.get("objectType"))  # type: ignore[arg-type]
        except InvalidNameError as exc:
            raise ServiceError(422, f"state.objects[{i}]: {exc}") from None
        if oid in seen:
            raise ServiceError(422, f"state.objects[{i}]: duplicate objectId {oid!r}")
        seen.add(oid)
        for k in _BOOL_FIELDS:
            if k in o and not isinstance(o[k], bool):
                raise ServiceError(422, f"{_where(i, k)} must be true or false, not {type(o[k]).__name__}")
        for k in _NUM_FIELDS:
            if k in o and o[k] is not None and (isinstance(o[k], bool) or not isinstance(o[k], (int, float))):
                raise ServiceError(422, f"{_where(i, k)} must be a number")
        for k in _STR_FIELDS:
            if k in o and o[k] is not None and not isinstance(o[k], str):
                raise ServiceError(422, f"{_where(i, k)} must be a string")
        for k in _ID_LISTS:
            v = o.get(k)
            if v is None:
                continue
            if not isinstance(v, list):
                raise ServiceError(422, f"{_where(i, k)} must be a list of objectIds or null")
            for j, x in enumerate(v):
                try:
                    check_object_id(x)
                except InvalidNameError as exc:
                    raise ServiceError(422, f"{_where(i, k)}[{j}]: {exc}") from None
        for k in ("position", "rotation"):
            v = o.get(k)
            if v is not None and (not isinstance(v, Mapping) or any(
                    isinstance(x, bool) or not isinstance(x, (int, float)) for x in v.values())):
                raise ServiceError(422, f"{_where(i, k)} must be an object of numbers {{x, y, z}}")
    agent = md.get("agent")
    if agent is not None and not isinstance(agent, Mapping):
        raise ServiceError(422, "state.agent must be an object")
    inv = md.get("inventoryObjects")
    if inv is not None:
        if not isinstance(inv, list) or any(not isinstance(x, Mapping) for x in inv):
            raise ServiceError(422, "state.inventoryObjects must be a list of {objectId, objectType}")
        for j, x in enumerate(inv):
            try:
                check_object_id(x.get("objectId"))
            except InvalidNameError as exc:
                raise ServiceError(422, f"state.inventoryObjects[{j}]: {exc}") from None


# ---------------------------------------------------------------------------------- query execution


class _TooLarge(Exception):
    pass


def _has_dataset_clause(query: str) -> bool:
    return any(kind == "word" and tok.upper() == "FROM" for kind, tok in tokens(query))


def _ox_query(st: OxigraphStore, query: str, dgu: list[str], ngu: list[str]):  # type: ignore[no-untyped-def]
    ox = st._ox
    kwargs: dict[str, Any] = {"prefixes": PREFIXES}
    if dgu or ngu:  # the protocol's dataset overrides the query's FROM clauses
        kwargs["default_graph"] = [ox.NamedNode(g) for g in dgu] if dgu else ox.DefaultGraph()
        kwargs["named_graphs"] = [ox.NamedNode(g) for g in ngu]
    elif not _has_dataset_clause(query):  # FROM / FROM NAMED in the query: its own dataset
        kwargs["use_default_graph_as_union"] = True
    try:
        return st.store.query(query, **kwargs)
    except (SyntaxError, RuntimeError, OSError, ValueError, TypeError) as exc:
        raise SDTQueryError(query, str(exc)) from exc


def _answer(store: Any, form: str, query: str, dgu: list[str], ngu: list[str], fmt: str, max_results: int,
            allowed: frozenset[str]) -> bytes:
    """The serialized answer to one query (run in the child, or on a thread for remote stores)."""
    guard_query(query, allowed)
    if isinstance(store, OxigraphStore):
        res = _ox_query(store, query, dgu, ngu)
        conv = store._from_ox
        ox = store._ox
        if form == "ASK":
            if not isinstance(res, ox.QueryBoolean):
                raise SDTQueryError(query, "expected an ASK query")
            return serialize_results(fmt, [], None, boolean=bool(res))
        out: list[Any] = []
        if form == "SELECT":
            if not isinstance(res, ox.QuerySolutions):
                raise SDTQueryError(query, "expected a SELECT query")
            names = [v.value for v in res.variables]
            for i, sol in enumerate(res, 1):
                if i > max_results:
                    raise ServiceError(413, _paging_hint(max_results))
                out.append(tuple(conv(sol[n]) for n in names))
            return serialize_results(fmt, names, out)
        if not isinstance(res, ox.QueryTriples):
            raise SDTQueryError(query, "expected a CONSTRUCT or DESCRIBE query")
        g = Graph()
        for i, t in enumerate(res, 1):
            if i > max_results:
                raise ServiceError(413, _paging_hint(max_results))
            g.add((conv(t.subject), conv(t.predicate), conv(t.object)))
        return serialize_graph(fmt, g)
    if dgu or ngu:
        raise ServiceError(400, f"default-graph-uri / named-graph-uri are not supported by the {store.name} store; "
                                "use FROM or GRAPH <...> in the query")
    if form == "ASK":
        return serialize_results(fmt, [], None, boolean=store.ask(query))
    if form == "SELECT":
        names, rows = store.select(query)
        if len(rows) > max_results:
            raise ServiceError(413, _paging_hint(max_results))
        return serialize_results(fmt, names, rows)
    g = store.construct(query)
    if len(g) > max_results:
        raise ServiceError(413, _paging_hint(max_results))
    return serialize_graph(fmt, g)


class _Threads:
    """Where work cannot be forked: a bounded set of daemon threads, waited on up to the limit.

    The work runs inside ``store.time_limit``: a store that can stop a call (a remote store closes
    the connection it waits on) frees the thread at the limit; an embedded one runs on until done.
    """

    def __init__(self, workers: int, store: Any) -> None:
        self.slots = threading.BoundedSemaphore(workers)
        self.workers = workers
        self.store = store

    def run(self, fn: Callable[[], Any], timeout_s: float) -> Any:
        if not self.slots.acquire(timeout=min(timeout_s, 1.0)):
            raise ServiceError(429, f"all {self.workers} query workers are busy with earlier queries; retry later",
                               {"Retry-After": str(max(1, int(timeout_s)))})
        box: dict[str, Any] = {}
        started = threading.Event()

        def work() -> None:
            try:
                with self.store.time_limit(timeout_s) as limit:
                    box["limit"] = limit
                    started.set()
                    box["value"] = fn()
            except BaseException as exc:  # handed to the request thread
                box["error"] = exc
            finally:
                started.set()
                self.slots.release()

        t = threading.Thread(target=work, name="sparql-query", daemon=True)
        t.start()
        t.join(timeout_s)
        if t.is_alive():
            started.wait(1.0)
            if "limit" in box:
                box["limit"].cancel()  # a remote store drops the connection: the thread ends, its slot is free
            raise ServiceError(408, f"the query ran past the time limit of {timeout_s:g} s; "
                                    "narrow it (LIMIT, more specific patterns)")
        if "error" in box:
            raise box["error"]
        return box.get("value")


# ---------------------------------------------------------------------------------- the app


def _split_hosts(allow_service: str | Iterable[str] | None) -> frozenset[str]:
    if not allow_service:
        return frozenset()
    items = allow_service.split(",") if isinstance(allow_service, str) else list(allow_service)
    return frozenset(h.strip().lower() for h in items if h.strip())


def create_app(
    sdt: Any,
    *,
    scene_loader: SceneLoader | None = None,
    scene_names: Callable[[], Iterable[str]] | None = None,
    scene_canonical: Callable[[str], str] | None = None,
    update_token: str | None = None,
    read_token: str | None = None,
    allow_service: str | Iterable[str] | None = None,
    limits: Limits | None = None,
    routers: Iterable[APIRouter] = (),
    title: str = "sdt-planner SDT service",
) -> FastAPI:
    """A FastAPI app serving ``sdt`` (an :class:`~sdt_kg.SDT`); see the module docstring for the routes.

    ``scene_loader(name)`` returns ai2thor metadata for a scene name (for ``/scenes/{id}`` and
    ``/check`` on scenes not yet loaded); ``scene_names()`` lists the loadable ones and
    ``scene_canonical(name)`` maps an alias to its one name (``FloorPlan01`` → ``FloorPlan1``;
    ValueError for unknown names). ``update_token`` enables SPARQL Update for requests bearing it;
    ``read_token`` makes every route but ``/health`` and the docs need a token (either one).
    ``allow_service`` names the hosts SERVICE and LOAD may reach (default: none). ``routers``
    are added as they are (the planner adds ``/plan`` this way); they find the SDT and its
    lock on ``request.app.state``.
    """
    limits = limits or Limits()
    lock = threading.RLock()  # one writer at a time: scene loads, updates; held for the instant of a fork
    allowed = _split_hosts(allow_service)
    store = sdt.write_immediately()  # the routes query the backend itself: nothing may wait behind it
    store.allowed_service_hosts = allowed
    fork = forkable() and isinstance(store, (OxigraphStore, RdflibStore))
    sandbox = Sandbox(max_children=limits.max_children, memory_bytes=limits.memory_bytes, fork_lock=lock,
                      to_payload=error_payload, idle_max=limits.max_children) if fork else None
    # a stoppable (remote) store's worker only waits on the server and is freed at the limit:
    # as many of them as forked children, so slow queries cannot crowd out cheap ones
    threads = _Threads(max(limits.workers, limits.max_children) if store.stoppable else limits.workers, store)
    if sandbox is not None:  # registered before the first fork: pooled workers run it by name
        sandbox.register("answer", lambda *a: _answer(store, *a))

    def store_changed() -> None:
        """Pooled query workers copied the store at their fork: after a write they are replaced."""
        if sandbox is not None:
            sandbox.bump()

    def isolated(fn: Callable[[], Any]) -> Any:
        """Run ``fn`` where its time limit can stop it: a forked child, else a thread."""
        if sandbox is not None:
            return sandbox.run(fn, limits.query_timeout_s)
        return threads.run(fn, limits.query_timeout_s)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):  # type: ignore[no-untyped-def]
        import anyio.to_thread

        # waiting requests sit on threads: room for every child and then some
        lim = anyio.to_thread.current_default_thread_limiter()
        lim.total_tokens = max(lim.total_tokens, limits.max_children + limits.workers + 16)
        yield
        if sandbox is not None:
            sandbox.close()

    app = FastAPI(title=title, version="0.1.0", docs_url=None, redoc_url=None, lifespan=lifespan,
                  description="SPARQL 1.1 Protocol endpoint and C_a checks over the Semantic Digital Twin of AI2-THOR.")
    app.state.sdt = sdt
    app.state.lock = lock
    app.state.limits = limits
    app.state.scene_loader = scene_loader
    app.state.scene_names = scene_names
    app.state.sandbox = sandbox
    app.state.store_changed = store_changed  # call after writing to the served SDT directly
    tokens_for_read = tuple(t for t in (read_token, update_token) if t) if read_token else ()
    app.add_middleware(_Guard, limit=limits.max_request_bytes, read_tokens=tokens_for_read)

    # -- errors: always a status and a message ------------------------------------------
    def _respond(exc: BaseException) -> JSONResponse:
        status, body, headers = error_payload(exc)
        return JSONResponse(body, status_code=status, headers=headers)

    for cls in (ServiceError, SDTError, RecursionError):
        app.add_exception_handler(cls, lambda request, exc: _respond(exc))  # type: ignore[arg-type, misc]

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        msgs = ["{}: {}".format(".".join(str(x) for x in e.get("loc", ()) if x != "body") or "body", e.get("msg"))
                for e in exc.errors()]
        return JSONResponse({"detail": "invalid request: " + "; ".join(msgs)[:2000]}, status_code=422)

    # -- scenes: canonical names, on-demand loads bounded by an LRU ------------------------
    pinned = set(sdt.scenes())
    recent: collections.OrderedDict[str, None] = collections.OrderedDict()

    def known_scenes() -> list[str]:
        return list(scene_names()) if scene_names else []

    def canonical(name: str) -> str:
        if not isinstance(name, str) or not name or len(name) > 64:
            raise ServiceError(422, "a scene name is 1-64 letters, digits, '_' or '-' (e.g. FloorPlan1)")
        if name in sdt.scenes():
            return name
        try:
            check_graph_name(name)
        except InvalidNameError as exc:
            raise ServiceError(404, f"unknown scene: {exc}") from None
        if scene_canonical is not None:
            try:
                return scene_canonical(name)
            except (ValueError, KeyError) as exc:
                raise UnknownNameError("scene", name, list(sdt.scenes()) + known_scenes()) from exc
        return name

    def ensure_scene(name: str) -> str:
        """The canonical name of a scene, loaded on first use (the served default graph is kept)."""
        name = canonical(name)
        with lock:
            if name in sdt.scenes():
                if name in recent:
                    recent.move_to_end(name)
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
            recent[name] = None
            while len(recent) > limits.max_scenes:  # the least recently used on-demand scene goes
                old, _ = recent.popitem(last=False)
                if old not in pinned and old != sdt.default_graph and old in sdt.scenes():
                    sdt.drop_scene(old)
            store_changed()
            return name

    app.state.ensure_scene = ensure_scene

    # -- SPARQL ----------------------------------------------------------------------
    def _dataset(params: Mapping[str, list[str]]) -> tuple[list[str], list[str]]:
        out: list[list[str]] = []
        for key in ("default-graph-uri", "named-graph-uri"):
            vals = [g for g in params.get(key, []) if g and g != "urn:x-rdflib:default"]
            for g in vals:
                try:
                    check_iri(g)
                except InvalidNameError as exc:
                    raise ServiceError(400, f"invalid {key}: {exc}") from None
            out.append(vals)
        return out[0], out[1]

    def answer_query(request: Request, query: str, params: Mapping[str, list[str]]) -> Response:
        started = time.monotonic()
        if len(query) > limits.max_query_chars:
            raise ServiceError(413, f"query too long ({len(query)} characters > limit {limits.max_query_chars})")
        guard_query(query, allowed)  # refused here, before a worker is spent on it
        form = query_form(query)
        if form == "UPDATE":
            raise ServiceError(400, "this is a SPARQL Update: send it as POST update=... or application/sparql-update")
        if not form:
            raise ServiceError(400, "malformed SPARQL: expected a SELECT, ASK, CONSTRUCT or DESCRIBE query")
        dgu, ngu = _dataset(params)
        fmt_param = (params.get("format") or params.get("output") or [None])[0]
        accept = request.headers.get("accept")
        kind = "results" if form in ("SELECT", "ASK") else "graph"
        fmt = negotiate(kind, accept, fmt_param)
        args = (form, query, dgu, ngu, fmt, limits.max_results, allowed)
        if sandbox is not None:
            body = sandbox.run_pooled("answer", args, limits.query_timeout_s, started)
        else:
            body = threads.run(lambda: _answer(store, *args), limits.query_timeout_s)
        media = RESULT_CONTENT_TYPE[fmt] if kind == "results" else GRAPH_CONTENT_TYPE[fmt]
        return Response(body, media_type=media)

    def answer_update(request: Request, update: str) -> Response:
        if not update_token:
            raise ServiceError(403, "SPARQL Update is disabled: this endpoint is read-only "
                                    "(start `sdt serve --update-token TOKEN` to allow updates with that token)")
        auth = request.headers.get("authorization", "")
        given = auth[7:].strip() if auth[:7].lower() == "bearer " else ""
        if not given:
            raise ServiceError(401, "SPARQL Update needs 'Authorization: Bearer <token>'",
                               {"WWW-Authenticate": 'Bearer realm="sdt"'})
        if not hmac.compare_digest(given.encode(), update_token.encode()):  # constant time
            raise ServiceError(403, "SPARQL Update refused: wrong token")
        if len(update) > limits.max_query_chars:
            raise ServiceError(413, f"update too long ({len(update)} characters > limit {limits.max_query_chars})")
        guard_query(update, allowed)
        if sandbox is not None:
            # a dry run in a child within the limit; only an update that finished there is applied, so
            # one that times out is never committed later
            isolated(lambda: store.update(update))
        with lock:
            try:
                if sandbox is None:
                    threads.run(lambda: store.update(update), limits.query_timeout_s)
                else:
                    store.update(update)
            finally:
                store_changed()
        return Response(status_code=204)

    get_params = [
        {"name": "query", "in": "query", "required": True, "schema": {"type": "string"},
         "description": "a SPARQL SELECT, ASK, CONSTRUCT or DESCRIBE query", "example": "ASK { sdt:Fridge sdt:accepts sdt:Apple }"},
        {"name": "default-graph-uri", "in": "query", "required": False, "schema": {"type": "array", "items": {"type": "string"}},
         "description": "graphs whose merge is the default graph (overrides FROM)"},
        {"name": "named-graph-uri", "in": "query", "required": False, "schema": {"type": "array", "items": {"type": "string"}},
         "description": "graphs visible to GRAPH (overrides FROM NAMED)"},
        {"name": "format", "in": "query", "required": False, "schema": {"type": "string"},
         "description": "json | xml | csv | tsv | turtle | nt | json-ld (overrides Accept)"},
    ]
    result_content = {JSON_RESULTS: {}, XML_RESULTS: {}, "text/csv": {}, "text/tab-separated-values": {},
                      "text/turtle": {}, "application/n-triples": {}, "application/ld+json": {}, "application/rdf+xml": {}}
    errors_doc = {400: {"description": "malformed, refused (SERVICE/LOAD, too deep) or failing query"},
                  408: {"description": "ran past the time limit (stopped)"},
                  413: {"description": "result over the limit (page with LIMIT/OFFSET), query or memory too large"},
                  429: {"description": "all query workers busy"}}

    @app.get("/sparql", tags=["SPARQL"], summary="SPARQL 1.1 query (GET ?query=)",
             responses={200: {"content": result_content, "description": "SPARQL results or an RDF graph"}, **errors_doc},
             openapi_extra={"parameters": get_params})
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
              responses={200: {"content": result_content, "description": "SPARQL results or an RDF graph"},
                         204: {"description": "update applied"}, **errors_doc},
              openapi_extra={"parameters": get_params[1:], "requestBody": {"content": {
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
        if isinstance(req.target, str) and req.target not in ("", "0") and not _target_ok(req.target):
            raise ServiceError(422, "invalid request: target: use an objectId, a type name or 0")
        target = None if req.target in (None, 0, "0", "") else str(req.target)

        def evaluate(graph: str) -> dict[str, Any]:
            r = sdt.check(req.action, req.object, target, graph=graph)
            d = r.to_dict()
            return {**d, "triplet": r.triplet(), "candidates_tried": getattr(r, "candidates_tried", 1)}

        if req.state is not None:
            validate_state(req.state, limits.max_state_objects)
            scene = req.scene or "request"
            try:
                check_graph_name(scene)
            except InvalidNameError as exc:
                raise ServiceError(422, str(exc)) from None

            def in_private_copy() -> dict[str, Any]:
                sdt.load_scene(req.state, graph=scene)  # into the child's copy of the store: private, freed on exit
                return evaluate(scene)

            if sandbox is not None:
                d = sandbox.run(in_private_copy, limits.query_timeout_s)
            else:  # a remote store: a private, uniquely named graph, dropped afterwards
                graph = f"check-{uuid.uuid4().hex[:16]}"
                with lock:
                    prev = sdt.default_graph
                    try:
                        with store.time_limit(limits.query_timeout_s):
                            sdt.load_scene(req.state, graph=graph)
                            d = evaluate(graph)
                    finally:
                        if graph in sdt.scenes():
                            sdt.drop_scene(graph)
                        sdt.default_graph = prev
        else:
            scene = req.scene or sdt.default_graph
            if scene is None:
                raise ServiceError(422, "no scene: pass 'scene' (e.g. FloorPlan1) or 'state', or start the "
                                        "service with --scene")
            scene = ensure_scene(scene)
            with lock, store.time_limit(limits.query_timeout_s):  # a remote store's checks end at the limit too
                d = evaluate(scene)
        return CheckResponse(**d, scene=scene)

    # -- scenes ----------------------------------------------------------------------
    @app.get("/scenes", tags=["SDT"], response_model=ScenesResponse,
             summary="Scenes loaded in the SDT and scenes that can be loaded")
    def scenes() -> ScenesResponse:
        return ScenesResponse(default=sdt.default_graph, loaded=sdt.scenes(), available=known_scenes())

    @app.get("/scenes/{scene_id}", tags=["SDT"], summary="A scene's ABox (Turtle, N-Triples or JSON-LD by Accept)",
             responses={200: {"content": {"text/turtle": {}, "application/ld+json": {}, "application/n-triples": {}}}})
    def scene(scene_id: str, request: Request) -> Response:
        fmt = negotiate("graph", request.headers.get("accept"), request.query_params.get("format"))
        name = ensure_scene(scene_id)
        with lock:
            g = store.graph(scene_graph(name))
        return Response(serialize_graph(fmt, g), media_type=GRAPH_CONTENT_TYPE[fmt])

    @app.get("/health", tags=["service"], summary="Liveness and what is served")
    async def health() -> dict[str, Any]:  # on the event loop: answers while every worker is busy
        return {"status": "ok", "store": store.name, "reasoner": getattr(sdt.closure, "reasoner", sdt.reasoner),
                "scenes": sdt.scenes(), "update_enabled": bool(update_token), "read_token": bool(read_token),
                "isolation": "process" if sandbox is not None else "thread",
                "limits": {"query_timeout_s": limits.query_timeout_s, "max_results": limits.max_results,
                           "max_request_bytes": limits.max_request_bytes, "memory_bytes": limits.memory_bytes,
                           "max_children": limits.max_children, "max_scenes": limits.max_scenes}}

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:  # rendered here from the schema: no script, no CDN, works offline
        return HTMLResponse(docs_page(app.openapi()))

    for r in routers:
        app.include_router(r)
    return app


def _target_ok(target: str) -> bool:
    """The same grammar as ``CheckRequest.object``: an objectId, a type name or the slice form."""
    return re.fullmatch(r"[A-Za-z0-9 |+._-]{1,200}", target) is not None


async def _in_thread(fn: Callable[..., Response], *args: Any) -> Response:
    """Run a blocking handler off the event loop (queries wait on their worker)."""
    from starlette.concurrency import run_in_threadpool

    return await run_in_threadpool(fn, *args)
