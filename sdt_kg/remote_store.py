"""A :class:`~sdt_kg.store.Store` over the SPARQL 1.1 protocol: the SDT in an external server.

Many planners can share one Oxigraph server (``oxigraph serve --location DIR``); each
keeps its scenes and episodes in its own named graph, and C_a runs as SPARQL ASK
through the protocol. Writes use the SPARQL 1.1 Graph Store protocol where the server
offers it (bulk loads) and SPARQL Update otherwise.

>>> st = open_remote("http://127.0.0.1:7878")          # doctest: +SKIP
>>> from sdt_kg import SDT
>>> sdt = SDT.load(backend=st)                           # doctest: +SKIP

``open_store("sparql:http://127.0.0.1:7878")`` gives the same store once this module is
imported (it registers the ``sparql`` backend). A URL with no path (``http://host:port``)
is taken as an Oxigraph server (``/query``, ``/update``, ``/store``); any other URL is a
plain SPARQL endpoint used for both queries and updates.

Bindings follow the SEP-0007 substitution semantics of the embedded backends: a bound
variable is replaced by its term in the query text (see :func:`substitute`), which keeps
``FILTER NOT EXISTS`` and nested groups behaving exactly as in pyoxigraph.
"""
from __future__ import annotations

import contextlib
import json
import re
import select
import socket
import ssl
import threading
import time
import weakref
from typing import Iterable, Iterator, Mapping
from urllib.parse import urlencode, urlsplit

import httpx
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.exceptions import ParserError
from rdflib.term import Node

from .errors import QueryTimeout, RemoteStoreError, SDTError, SDTQueryError
from .namespaces import PREFIXES, check_iri, sparql_term
from .store import Bindings, Rows, Store, TimeLimit, Triple, guard_query, query_form, register_store, tokens

__all__ = ["RemoteStore", "open_remote", "substitute", "query_form", "tokens"]

_PREFIX_HEADER = "".join(f"PREFIX {p}: <{iri}>\n" for p, iri in PREFIXES.items())

def _n3(term: Node) -> str:
    """A term in SPARQL / N-Triples syntax: :func:`sdt_kg.namespaces.sparql_term`, the one quoting function."""
    return sparql_term(term)


def substitute(query: str, bindings: Bindings | None) -> str:
    """Replace the bound variables of ``query`` by their terms (SEP-0007 substitution, textually).

    A variable in a ``VALUES`` header is kept (its rows there are ``UNDEF``), and one in a
    ``SELECT`` projection becomes ``(<term> AS ?var)`` so the result still names it.

    >>> substitute("SELECT ?x ?o WHERE { VALUES (?o) { (UNDEF) } ?o <urn:p> ?x }", {"o": URIRef("urn:a")})
    'SELECT ?x (<urn:a> AS ?o) WHERE { VALUES (?o) { (UNDEF) } <urn:a> <urn:p> ?x }'
    """
    if not bindings:
        return query
    terms = {k.lstrip("?$"): _n3(v) for k, v in bindings.items()}
    out: list[str] = []
    mode = ""  # "" | "select" (projection) | "values" (VALUES header)
    depth = 0  # parentheses depth inside a projection: (expr AS ?v) keeps ?v
    prev_word = ""
    for kind, tok in tokens(query):
        if kind == "word":
            up = tok.upper()
            if up == "SELECT":
                mode, depth = "select", 0
            elif up == "VALUES":
                mode = "values"
            elif mode == "select" and up in ("WHERE", "FROM") and depth == 0:
                mode = ""
            prev_word = up
            out.append(tok)
            continue
        if kind == "other":
            if tok == "{":
                mode = ""  # a group (or a VALUES body) starts: substitution applies again
            elif mode == "select" and tok == "(":
                depth += 1
            elif mode == "select" and tok == ")":
                depth -= 1
            if tok not in "()":
                prev_word = ""
            out.append(tok)
            continue
        if kind == "var" and tok[1:] in terms:
            name = tok[1:]
            if mode == "values" or prev_word == "AS":
                out.append(tok)
            elif mode == "select" and depth == 0:
                out.append(f"({terms[name]} AS {tok})")
            else:
                out.append(terms[name])
            prev_word = ""
            continue
        if kind not in ("space", "comment"):
            prev_word = ""
        out.append(tok)
    return "".join(out)


class RemoteStore(Store):
    """A store on a SPARQL 1.1 server (Oxigraph by default): queries, updates and Graph Store requests.

    ``query_url``/``update_url`` are the protocol endpoints; ``store_url`` is the Graph
    Store endpoint (``None``: writes go through SPARQL Update).

    ``timeout`` bounds each request (a :meth:`time_limit` can shorten it); a query connection idle
    for ``max_idle_s`` is replaced rather than reused, because a server with a request timeout
    (``oxigraph serve --timeout-s``, one second at the least) answers idle connections with an
    unasked-for error and closes them.

    ``scope="own"`` (default) makes the query dataset the graphs this store wrote (the TBox,
    the closure and its own scenes/episodes), sent as ``default-graph-uri``/``named-graph-uri``:
    planners sharing one server then never see each other's scenes. ``scope="all"`` queries
    the union of every graph (``union_param`` sends Oxigraph's ``union-default-graph`` flag
    for that; other servers must be configured so).
    """

    name = "sparql"
    stoppable = True  # a query's thread only waits on a socket, which time_limit() closes

    def __init__(
        self,
        query_url: str,
        update_url: str | None = None,
        store_url: str | None = None,
        *,
        scope: str = "own",
        union_param: bool = True,
        timeout: float = 30.0,
        headers: Mapping[str, str] | None = None,
        max_idle_s: float = 0.9,
    ) -> None:
        self.query_url = query_url
        self.update_url = update_url or query_url
        self.store_url = store_url
        if scope not in ("own", "all"):
            raise SDTError(f"unknown scope {scope!r}: use 'own' (this store's graphs) or 'all' (every graph)")
        self.scope = scope
        self.union_param = union_param
        for k, v in dict(headers or {}).items():  # they go into the request head as they are
            if any(c in str(k) + str(v) for c in "\r\n\0") or not str(k) or ":" in str(k):
                raise SDTError(f"invalid HTTP header {k!r}: no line breaks, and a name without ':'")
        self.client = httpx.Client(timeout=timeout, headers=dict(headers or {}), trust_env=False)
        self.timeout = timeout
        self.max_idle_s = max_idle_s
        self.headers = dict(headers or {})
        # every open query connection, for close(); weak, so a finished thread's connection is freed with it
        self._conns_all: weakref.WeakSet[_Conn] = weakref.WeakSet()
        self._local = threading.local()  # one keep-alive connection per thread for queries (the hot path)
        self._own: set[str] = set()  # graphs this store wrote: its query dataset when scope == "own"
        self._pending_clear: set[str] = set()  # a clear followed by an add becomes one atomic PUT
        self._batches: dict[tuple[object, ...], _Batch] = {}  # compiled ask_many templates

    # -- transport -------------------------------------------------------------------
    def _post(self, url: str, what: str, **kwargs: object) -> httpx.Response:
        limit: _Limit | None = getattr(self._local, "limit", None)
        if limit is not None:  # writes keep to the caller's limit too (a server can only be left, not stopped)
            if limit.remaining() <= 0:
                raise QueryTimeout(what, f"the {what} was not sent: its time limit had passed")
            kwargs["timeout"] = min(self.timeout, limit.remaining())
        try:
            resp = self.client.post(url, **kwargs)  # type: ignore[arg-type]
        except httpx.TimeoutException as exc:
            raise QueryTimeout(what, f"SPARQL server at {url} did not answer the {what} within its time limit") from exc
        except httpx.HTTPError as exc:  # connection refused: name the server
            raise RemoteStoreError(f"SPARQL server at {url} did not answer the {what}: {exc}") from exc
        return resp

    @contextlib.contextmanager
    def time_limit(self, seconds: float) -> Iterator[TimeLimit]:
        """Bound this thread's queries: each waits at most until the deadline, then its connection is
        closed and :class:`~sdt_kg.errors.QueryTimeout` raised; ``cancel()`` (from any thread) closes
        the connection in flight at once. An enclosing, earlier limit still applies."""
        outer: _Limit | None = getattr(self._local, "limit", None)
        limit = _Limit(seconds)
        if outer is not None:
            limit.deadline = min(limit.deadline, outer.deadline)
        self._local.limit = limit
        try:
            yield limit
        finally:
            self._local.limit = outer

    def _fast_post(self, url: str, body: bytes, params: list[tuple[str, str]], headers: dict[str, str]) -> "_Resp":
        """POST a query over this thread's kept-alive connection: one write, a minimal HTTP/1.1 reader.

        Bounded by the thread's :meth:`time_limit` (else ``timeout``); a query is idempotent, so a
        reused connection that turns out dead is replaced and the query sent once more.
        """
        parts = urlsplit(url)
        path = (parts.path or "/") + ("?" + urlencode(params) if params else "")
        limit: _Limit | None = getattr(self._local, "limit", None)
        deadline = limit.deadline if limit is not None else time.monotonic() + self.timeout
        conns = getattr(self._local, "conns", None)
        if conns is None:
            conns = self._local.conns = {}
        key = (parts.scheme, parts.netloc)
        host = parts.netloc.rpartition("@")[2]
        head = "".join(f"{k}: {v}\r\n" for k, v in {**self.headers, **headers}.items())
        data = (f"POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Length: {len(body)}\r\n{head}\r\n"
                .encode("latin-1") + body)
        for attempt in (0, 1):
            if limit is not None and limit.cancelled:
                raise QueryTimeout(body.decode("utf-8", "replace"), "the query was cancelled at its time limit")
            conn = conns.pop(key, None)
            if conn is not None and conn.stale(self.max_idle_s):
                conn.close()  # closed by the server, or idle long enough that the server may close it now
                conn = None
            reused = conn is not None
            try:
                if conn is None:
                    conn = _Conn(parts.scheme, parts.hostname or "", parts.port, deadline, self._conns_all)
                if limit is not None:
                    limit.attach(conn)
                resp = conn.exchange(data, deadline)
            except TimeoutError as exc:
                if conn is not None:
                    conn.close()
                raise QueryTimeout(body.decode("utf-8", "replace"),
                                   f"SPARQL server at {url} did not answer within the time limit") from exc
            except (OSError, ValueError) as exc:  # ValueError: a malformed status line or chunk size
                if conn is not None:
                    conn.close()
                if limit is not None and limit.cancelled:
                    raise QueryTimeout(body.decode("utf-8", "replace"), "the query was cancelled at its time limit") from exc
                if attempt or not reused:
                    raise RemoteStoreError(f"SPARQL server at {url} did not answer the query: {exc}") from exc
                continue
            finally:
                if limit is not None:
                    limit.attach(None)
            if resp.keep_alive:
                conns[key] = conn
            else:
                conn.close()
            return resp
        raise AssertionError("unreachable")

    def _dataset(self) -> list[tuple[str, str]]:
        if self.scope == "own" and self._own:
            graphs = sorted(self._own)
            return [("default-graph-uri", g) for g in graphs] + [("named-graph-uri", g) for g in graphs]
        return [("union-default-graph", "")] if self.union_param else []

    def _query(self, query: str, bindings: Bindings | None, accept: str, every_graph: bool = False) -> "_Resp":
        self._flush()
        text = _PREFIX_HEADER + guard_query(substitute(query, bindings), self.allowed_service_hosts)
        if every_graph:
            params = [("union-default-graph", "")] if self.union_param else []
        else:
            params = self._dataset()
        resp = self._fast_post(self.query_url, text.encode("utf-8"), params,
                               {"Content-Type": "application/sparql-query", "Accept": accept})
        _raise_for_status(resp, query)
        return resp

    def _flush(self) -> None:
        """Run deferred clears (a clear not followed by an add of the same graph)."""
        while self._pending_clear:
            g = self._pending_clear.pop()
            self._update(f"CLEAR SILENT GRAPH {_n3(URIRef(g))}")
            self._own.discard(g)

    def update(self, update: str) -> None:
        """Run a SPARQL Update on the server (guarded: no LOAD/SERVICE unless allowed, bounded depth)."""
        guard_query(update, self.allowed_service_hosts)
        self._flush()
        self._update(update)

    def _update(self, update: str) -> None:
        resp = self._post(self.update_url, "update", content=(_PREFIX_HEADER + update).encode("utf-8"),
                          headers={"Content-Type": "application/sparql-update"})
        if resp.status_code >= 400:
            raise SDTQueryError(update, f"server answered {resp.status_code}: {resp.text.strip()[:500]}")

    # -- writing ---------------------------------------------------------------------
    def add(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        check_iri(graph)
        lines = [f"{_n3(s)} {_n3(p)} {_n3(o)} .\n" for s, p, o in triples]
        if not lines:
            return
        body = "".join(lines)
        g = check_iri(graph)  # refused before anything is sent
        self._own.add(g)
        replace = g in self._pending_clear
        self._pending_clear.discard(g)
        if self.store_url:  # one Graph Store request: blank nodes of one add() stay one node each
            send = self.client.put if replace else self.client.post  # PUT replaces the graph atomically
            try:
                resp = send(self.store_url, params={"graph": g}, content=body.encode("utf-8"),
                            headers={"Content-Type": "application/n-triples"})
            except httpx.HTTPError as exc:
                raise RemoteStoreError(f"SPARQL server at {self.store_url} did not answer the graph upload: {exc}") from exc
            if resp.status_code >= 400:
                raise SDTError(f"SPARQL server refused triples for <{g}>: {resp.status_code} {resp.text[:300]}")
        else:
            clear = f"CLEAR SILENT GRAPH {_n3(URIRef(g))} ;\n" if replace else ""
            self.update(f"{clear}INSERT DATA {{ GRAPH {_n3(URIRef(g))} {{\n{body}}} }}")

    def remove(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        ground, blank = [], []
        for t in triples:
            (blank if any(isinstance(x, BNode) for x in t) else ground).append(t)
        if ground:
            body = "".join(f"{_n3(s)} {_n3(p)} {_n3(o)} .\n" for s, p, o in ground)
            self.update(f"DELETE DATA {{ GRAPH {_n3(URIRef(graph))} {{\n{body}}} }}")
        for t in blank:  # DELETE DATA forbids blank nodes; match them as variables instead
            pat = " ".join(f"?b{i}" if isinstance(x, BNode) else _n3(x) for i, x in enumerate(t))
            self.update(f"DELETE WHERE {{ GRAPH {_n3(URIRef(graph))} {{ {pat} }} }}")

    def clear(self, graph: URIRef) -> None:
        # deferred: SDT reloads do clear-then-add, which then becomes one atomic replace
        self._pending_clear.add(check_iri(graph))

    # -- reading ---------------------------------------------------------------------
    def triples(self, graph: URIRef) -> Iterator[Triple]:
        resp = self._query(f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH {_n3(URIRef(graph))} {{ ?s ?p ?o }} }}", None,
                           "application/n-triples", every_graph=True)
        yield from _ntriples(resp, f"the triples of <{graph}>")

    def graphs(self) -> list[URIRef]:
        """Non-empty graphs this store can see: its own with scope "own", else every graph on the server."""
        resp = self._query("SELECT DISTINCT ?g WHERE { GRAPH ?g { ?s ?p ?o } }", None,
                           "application/sparql-results+json", every_graph=True)
        names = [b["g"]["value"] for b in _results(resp, "the graph names")["results"]["bindings"]
                 if b["g"]["type"] == "uri"]
        return [URIRef(g) for g in names if self.scope == "all" or g in self._own]

    def select(self, query: str, bindings: Bindings | None = None) -> tuple[list[str], Rows]:
        data = self._json(query, bindings)
        if "results" not in data:
            raise SDTQueryError(query, "expected a SELECT query")
        names: list[str] = list(data.get("head", {}).get("vars", []))
        rows = [tuple(_term(b.get(n)) for n in names) for b in data["results"].get("bindings", [])]
        return names, rows

    def ask(self, query: str, bindings: Bindings | None = None) -> bool:
        data = self._json(query, bindings)
        if "boolean" not in data:
            raise SDTQueryError(query, "expected an ASK query")
        return bool(data["boolean"])

    #: C_a asks every part of a check in one request (see :meth:`ask_many`)
    batches_asks = True

    def ask_many(self, queries: list[str], bindings: Bindings | None = None) -> list[bool]:
        """Several ASKs in one HTTP round trip: one SELECT binding ``EXISTS { ... }`` of each.

        The merged query is compiled once per (queries, bound variable names) into a
        :class:`_Batch` template that is guarded once; each call only splices in the bound terms
        (through :func:`~sdt_kg.namespaces.sparql_term`), so the text sent is exactly the one
        :func:`substitute` would give. Falls back to one request per ASK for a query whose shape
        the merge cannot hold (its own PREFIX clashing, inline data after the group).
        """
        if not queries:
            return []
        names = tuple(sorted(bindings)) if bindings else ()
        key = (tuple(queries), names, self.allowed_service_hosts)
        batch = self._batches.get(key)
        if batch is None:
            if len(self._batches) >= 4096:  # a bound on distinct templates (C_a has a few dozen)
                self._batches.clear()
            batch = self._batches[key] = _Batch.compile(queries, names, self.allowed_service_hosts)
        if batch.fallback:
            return [self.ask(x, bindings) for x in queries]
        self._flush()
        text = batch.fill(bindings or {})
        resp = self._fast_post(self.query_url, text.encode("utf-8"), self._dataset(),
                               {"Content-Type": "application/sparql-query", "Accept": "application/sparql-results+json"})
        _raise_for_status(resp, text)
        rows = _results(resp, "a C_a check").get("results", {}).get("bindings", [])
        row = rows[0] if rows else {}
        # an EXISTS binding is an xsd:boolean literal; anything else (unbound) is False, as before
        return [_is_true(row.get(f"a{i}")) for i in range(batch.size)]

    def construct(self, query: str, bindings: Bindings | None = None) -> Graph:
        resp = self._query(query, bindings, "application/n-triples")
        if "n-triples" not in resp.headers.get("content-type", "") and resp.text.lstrip().startswith("{"):
            raise SDTQueryError(query, "expected a CONSTRUCT or DESCRIBE query")
        g = _ntriples(resp, "the query's triples")
        for p, iri in PREFIXES.items():
            g.bind(p, iri)
        return g

    def _json(self, query: str, bindings: Bindings | None) -> dict:  # type: ignore[type-arg]
        resp = self._query(query, bindings, "application/sparql-results+json")
        if "json" not in resp.headers.get("content-type", ""):
            raise SDTQueryError(query, f"expected SPARQL JSON results, got {resp.headers.get('content-type')}")
        return _results(resp, "the query's results")

    def __len__(self) -> int:
        _, rows = self.select("SELECT (COUNT(*) AS ?n) WHERE { GRAPH ?g { ?s ?p ?o } }")  # over the scope's graphs
        return int(rows[0][0].toPython()) if rows and rows[0][0] is not None else 0

    def close(self) -> None:
        self.client.close()
        for conn in list(self._conns_all):
            conn.close()


class _Limit(TimeLimit):
    """A :class:`~sdt_kg.store.TimeLimit` that can close the connection its query waits on."""

    def __init__(self, seconds: float) -> None:
        super().__init__(seconds)
        self._lock = threading.Lock()
        self._conn: _Conn | None = None

    def attach(self, conn: "_Conn | None") -> None:
        with self._lock:
            self._conn = conn
            cancelled = self.cancelled
        if cancelled and conn is not None:
            conn.abort()

    def cancel(self) -> None:
        with self._lock:
            self.cancelled = True
            conn = self._conn
        if conn is not None:
            conn.abort()  # the blocked read in the query's thread returns at once


class _Conn:
    """One kept-alive HTTP/1.1 connection: a request is one write; the answer is read by length or chunks."""

    def __init__(self, scheme: str, host: str, port: int | None, deadline: float,
                 registry: "weakref.WeakSet[_Conn]") -> None:
        wait = deadline - time.monotonic()
        if wait <= 0:
            raise TimeoutError("the time limit passed before the connection was made")
        port = port or (443 if scheme == "https" else 80)
        sock = socket.create_connection((host, port), timeout=wait)
        # the server answers small queries in one segment: without this, Nagle + delayed ACK add tens of ms
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if scheme == "https":
            sock = ssl.create_default_context().wrap_socket(sock, server_hostname=host)
        self.sock = sock
        self.rfile = sock.makefile("rb")
        self.used = time.monotonic()
        self._registry = registry
        registry.add(self)

    def stale(self, max_idle_s: float) -> bool:
        """Not to be reused: idle too long, or readable while idle (closed, or an answer nobody asked for)."""
        if time.monotonic() - self.used > max_idle_s:
            return True
        try:
            if select.select([self.sock], [], [], 0)[0]:
                return True
            self.sock.settimeout(0)  # a non-blocking peek: bytes the reader buffered past the last answer
            return bool(self.rfile.peek(1))
        except (BlockingIOError, ssl.SSLWantReadError):  # nothing buffered, nothing to read: reusable
            return False
        except (OSError, ValueError):
            return True

    def _wait(self, deadline: float) -> None:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("the time limit passed while the answer was read")
        self.sock.settimeout(left)

    def _line(self, deadline: float) -> bytes:
        self._wait(deadline)
        line = self.rfile.readline(65537)
        if not line:
            raise ConnectionError("the server closed the connection")
        if len(line) > 65536:
            raise ValueError("an HTTP header line over 64 KB")
        return line

    def _exact(self, n: int, deadline: float) -> bytes:
        out = bytearray()
        while len(out) < n:
            self._wait(deadline)
            chunk = self.rfile.read1(min(n - len(out), 1 << 20))
            if not chunk:
                raise ConnectionError("the server closed the connection in the middle of an answer")
            out += chunk
        return bytes(out)

    def exchange(self, data: bytes, deadline: float) -> "_Resp":
        self._wait(deadline)
        self.sock.sendall(data)
        while True:
            status_line = self._line(deadline)
            version, status_text = status_line.split(b" ", 2)[:2]
            status = int(status_text)
            headers: dict[str, str] = {}
            while True:
                line = self._line(deadline)
                if line in (b"\r\n", b"\n"):
                    break
                name, sep, value = line.decode("latin-1").partition(":")
                if not sep:
                    raise ValueError(f"a malformed HTTP header line {line[:80]!r}")
                headers[name.strip().lower()] = value.strip()
            if not 100 <= status < 200:  # 1xx (100 Continue) heads are followed by the real one
                break
        keep = version.upper() == b"HTTP/1.1" and headers.get("connection", "").lower() != "close"
        if status in (204, 304):
            body = b""
        elif "chunked" in headers.get("transfer-encoding", "").lower():
            parts = []
            while True:
                size = int(self._line(deadline).split(b";", 1)[0].strip(), 16)
                if size < 0:
                    raise ValueError("a negative chunk size")
                if size == 0:
                    while self._line(deadline) not in (b"\r\n", b"\n"):  # trailers
                        pass
                    break
                parts.append(self._exact(size, deadline))
                self._exact(2, deadline)  # the CRLF after each chunk
            body = b"".join(parts)
        elif "content-length" in headers:
            body = self._exact(int(headers["content-length"]), deadline)
        else:  # delimited by the end of the connection
            chunks = []
            while True:
                self._wait(deadline)
                chunk = self.rfile.read1(1 << 20)
                if not chunk:
                    break
                chunks.append(chunk)
            body, keep = b"".join(chunks), False
        self.used = time.monotonic()
        return _Resp(status, body, headers, keep)

    def abort(self) -> None:
        """Shut the socket down from another thread: a read blocked on it returns at once."""
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def close(self) -> None:
        self._registry.discard(self)
        for f in (self.rfile, self.sock):
            try:
                f.close()
            except OSError:
                pass


class _Resp:
    """The little of an HTTP response the store reads."""

    __slots__ = ("status_code", "content", "headers", "keep_alive")

    def __init__(self, status: int, content: bytes, headers: dict[str, str], keep_alive: bool = True) -> None:
        self.status_code, self.content, self.headers, self.keep_alive = status, content, headers, keep_alive

    @property
    def text(self) -> str:
        return self.content.decode("utf-8", errors="replace")


_SLOT = "urn:x-sdt-slot:"  # sentinel IRIs marking where a bound term goes in a compiled template


class _Batch:
    """A compiled :meth:`RemoteStore.ask_many` query: literal segments and the variables between them."""

    __slots__ = ("segments", "slots", "size", "fallback")

    def __init__(self, segments: list[str], slots: list[str], size: int, fallback: bool = False) -> None:
        self.segments, self.slots, self.size, self.fallback = segments, slots, size, fallback

    @classmethod
    def compile(cls, queries: list[str], names: tuple[str, ...], allowed_hosts: frozenset[str]) -> "_Batch":
        """Merge ``queries`` with each bound variable replaced by a sentinel IRI, guard it, split on the sentinels."""
        if any(_SLOT in q for q in queries):
            return cls([], [], len(queries), fallback=True)  # a query naming the sentinel itself: no template
        sentinels = {n: URIRef(_SLOT + n) for n in names}
        groups: list[str] = []
        prolog: dict[str, str] = {}
        for q in queries:
            split = _ask_group(substitute(q, sentinels))
            if split is None or any(prolog.get(k, v) != v for k, v in split[0].items()):
                return cls([], [], len(queries), fallback=True)
            prolog.update(split[0])
            groups.append(split[1])
        head = "".join(f"PREFIX {k} <{v}>\n" for k, v in prolog.items())
        body = " ".join(f"BIND(EXISTS {g} AS ?a{i})" for i, g in enumerate(groups))
        text = guard_query(_PREFIX_HEADER + f"{head}SELECT * WHERE {{ {body} }}", allowed_hosts)
        # a bound term is one token (an IRI, a literal or a blank node label), so guarding once covers every fill
        pieces = re.split(r"<" + re.escape(_SLOT) + r"([^>]*)>", text)
        return cls(pieces[0::2], pieces[1::2], len(queries))

    def fill(self, bindings: Bindings) -> str:
        """The query text for ``bindings`` (the names compiled in), each term quoted by sparql_term."""
        terms = {n: _n3(bindings[n]) for n in set(self.slots)}
        out = [self.segments[0]]
        for slot, seg in zip(self.slots, self.segments[1:]):
            out.append(terms[slot])
            out.append(seg)
        return "".join(out)


_XSD_BOOLEAN = "http://www.w3.org/2001/XMLSchema#boolean"


def _is_true(b: Mapping[str, str] | None) -> bool:
    """Whether a SPARQL JSON binding is the xsd:boolean true (an unbound one is not)."""
    return (b is not None and b.get("type") in ("literal", "typed-literal") and b.get("datatype") == _XSD_BOOLEAN
            and b.get("value") in ("true", "1"))


def _raise_for_status(resp: "_Resp", query: str) -> None:
    """A 4xx is the query's fault (SDTQueryError); a 5xx the server's (RemoteStoreError)."""
    if resp.status_code >= 500:
        raise RemoteStoreError(f"the SPARQL server failed ({resp.status_code}): {resp.text.strip()[:500]}")
    if resp.status_code >= 400:
        raise SDTQueryError(query, f"server answered {resp.status_code}: {resp.text.strip()[:500]}")


_CUT_SHORT = ("a server that stops a query at its own time limit (oxigraph serve --timeout-s) ends a 200 answer "
              "this way: give the server a longer limit than this client's")


def _results(resp: "_Resp", what: str) -> dict:  # type: ignore[type-arg]
    """The SPARQL JSON of a 200 answer; one that does not parse was cut short by the server."""
    try:
        data = json.loads(resp.content)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RemoteStoreError(f"the SPARQL server's answer for {what} is not complete JSON results; {_CUT_SHORT}") from exc
    if not isinstance(data, dict):
        raise RemoteStoreError(f"the SPARQL server's answer for {what} is not SPARQL JSON results")
    return data


def _ntriples(resp: "_Resp", what: str) -> Graph:
    """The N-Triples of a 200 answer; one that does not parse was cut short by the server."""
    g = Graph()
    try:
        g.parse(data=resp.text, format="nt")
    except ParserError as exc:
        raise RemoteStoreError(f"the SPARQL server's answer for {what} is not complete N-Triples; {_CUT_SHORT}") from exc
    return g


def _ask_group(query: str) -> tuple[dict[str, str], str] | None:
    """(PREFIX declarations, the group pattern ``{...}``) of an ASK query, or None if it has more."""
    toks = list(tokens(query))
    prefixes: dict[str, str] = {}
    i = 0
    words = [(k, t) for k, t in toks]
    while i < len(words):
        kind, tok = words[i]
        if kind in ("space", "comment"):
            i += 1
            continue
        if kind == "word" and tok.upper() == "PREFIX":
            rest = [(k, t) for k, t in words[i + 1:] if k not in ("space", "comment")][:2]
            if len(rest) < 2 or rest[1][0] != "iri":
                return None
            prefixes[rest[0][1]] = rest[1][1][1:-1]
            j = i + 1
            seen = 0
            while seen < 2:
                if words[j][0] not in ("space", "comment"):
                    seen += 1
                j += 1
            i = j
            continue
        if kind == "word" and tok.upper() == "ASK":
            break
        return None
    else:
        return None
    i += 1
    while i < len(words) and (words[i][0] in ("space", "comment") or
                              (words[i][0] == "word" and words[i][1].upper() == "WHERE")):
        i += 1
    if i >= len(words) or words[i] != ("other", "{"):
        return None
    depth = 0
    for j in range(i, len(words)):
        k, t = words[j]
        if k == "other" and t == "{":
            depth += 1
        elif k == "other" and t == "}":
            depth -= 1
            if depth == 0:
                if any(k2 not in ("space", "comment") for k2, _ in words[j + 1:]):
                    return None  # inline data or modifiers after the group
                return prefixes, "".join(t2 for _, t2 in words[i:j + 1])
    return None


def _term(b: Mapping[str, str] | None) -> Node | None:
    """A SPARQL JSON binding → rdflib term (plain and xsd:string literals both become plain)."""
    if b is None:
        return None
    kind, value = b.get("type"), b.get("value", "")
    if kind == "uri":
        return URIRef(value)
    if kind == "bnode":
        return BNode(value)
    if "xml:lang" in b:
        return Literal(value, lang=b["xml:lang"])
    dt = b.get("datatype")
    if dt and dt != "http://www.w3.org/2001/XMLSchema#string":
        return Literal(value, datatype=URIRef(dt))
    return Literal(value)


def open_remote(url: str, **kwargs: object) -> RemoteStore:
    """A :class:`RemoteStore` for ``url``: ``http://host:port`` is an Oxigraph server, else a SPARQL endpoint."""
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.netloc:
        raise SDTError(f"not a SPARQL server URL: {url!r} (expected http://host:port or http://host/sparql)")
    if parts.path in ("", "/"):
        base = url.rstrip("/")
        return RemoteStore(base + "/query", base + "/update", base + "/store", **kwargs)  # type: ignore[arg-type]
    return RemoteStore(url, url, None, union_param=False, **kwargs)  # type: ignore[arg-type]


register_store("sparql", lambda url=None, **kw: open_remote(url or "http://localhost:7878", **kw))
