"""Quad stores behind one small interface (the rdflib "store plugin" idea).

Callers (the SDT, C_a, the CLI, a SPARQL service) only use :class:`Store`; a backend
is chosen by name with :func:`open_store` and a new one is added with
:func:`register_store`, without touching any caller.

Terms crossing the interface are always rdflib terms (``URIRef``, ``Literal``,
``BNode``); query bindings are ``{"var": term}`` (no ``?``) and follow SEP-0007
substitution semantics, so a bound variable must be in scope in the query pattern.
Queries see the union of all named graphs as their default graph, with the
``sdt: rdf: rdfs: owl: xsd: skos:`` prefixes predeclared.

>>> from rdflib import URIRef, Literal
>>> st = open_store("oxigraph")
>>> g = URIRef("https://example.org/g")
>>> st.add(g, [(URIRef("https://example.org/a"), URIRef("https://example.org/p"), Literal(1))])
>>> st.ask("ASK { ?s <https://example.org/p> 1 }")
True
>>> st.select("SELECT ?o WHERE { ?s <https://example.org/p> ?o }")[1]
[(rdflib.term.Literal('1', datatype=rdflib.term.URIRef('http://www.w3.org/2001/XMLSchema#integer')),)]
"""
from __future__ import annotations

import abc
import contextlib
import enum
import functools
import re
import time
import warnings
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence
from urllib.parse import urlsplit

from rdflib import BNode, Dataset, Graph, Literal, URIRef
from rdflib.namespace import RDF, XSD
from rdflib.term import Node

from .errors import SDTError, SDTQueryError
from .namespaces import PREFIXES

Triple = tuple[Node, Node, Node]
Bindings = Mapping[str, Node]
Rows = list[tuple[Node | None, ...]]

# rdflib 7 warns from inside its own SPARQL engine on every union-graph query; not actionable here
warnings.filterwarnings("ignore", message="Dataset.default_context is deprecated", category=DeprecationWarning)

_PREFIX_HEADER = "".join(f"PREFIX {p}: <{iri}>\n" for p, iri in PREFIXES.items())

# rdflib must never fetch a FROM graph from the web: FROM names a graph of the dataset
try:  # pragma: no branch
    import rdflib.plugins.sparql as _rdflib_sparql

    _rdflib_sparql.SPARQL_LOAD_GRAPHS = False
except ImportError:  # pragma: no cover
    pass


# ------------------------------------------------------------------------------------
# the query guard: every query and update passes it before any parser sees the text

# One regex for the lexical pieces that matter: comments, strings, IRIs, variables, words, punctuation.
_TOKEN = re.compile(
    r"""(?P<comment>\#[^\n]*)
      | (?P<string>\"\"\"(?:[^\\]|\\.)*?\"\"\"|'''(?:[^\\]|\\.)*?'''|"(?:[^"\\\n]|\\.)*"|'(?:[^'\\\n]|\\.)*')
      | (?P<iri><[^<>"{}|^`\\\x00-\x20]*>)
      | (?P<var>[?$][A-Za-z0-9_\u00b7\u00c0-\uffff]+)
      | (?P<word>[A-Za-z_][A-Za-z0-9_\-]*(?::[A-Za-z0-9_\-.%]*)?|:[A-Za-z0-9_\-.%]*)
      | (?P<space>\s+)
      | (?P<other>.)""",
    re.X | re.S,
)
_FORMS = ("SELECT", "ASK", "CONSTRUCT", "DESCRIBE")
_UPDATE_WORDS = {"INSERT", "DELETE", "LOAD", "CLEAR", "CREATE", "DROP", "COPY", "MOVE", "ADD", "WITH"}

#: Nesting depth of ``{ ( [`` a query may have (pyoxigraph's recursive parser overflows the
#: stack and kills the process at a few thousand levels; real queries stay under 20).
MAX_QUERY_DEPTH = 64
#: Operators and group-level clauses a query may chain (long chains are parsed recursively too).
MAX_QUERY_OPERATORS = 2000
MAX_QUERY_CLAUSES = 1000
#: Characters of one query or update given to the store API.
MAX_QUERY_CHARS = 1_000_000
_OPERATORS = {"+", "-", "*", "/", "|", "^", "!", "=", "<", ">", "&", ","}
_CLAUSES = {"OPTIONAL", "MINUS", "UNION", "BIND", "FILTER", "GRAPH", "SERVICE", "VALUES", "EXISTS", "LOAD"}
_OPEN, _CLOSE = "{([", "})]"


class RefusalReason(enum.Enum):
    """Why the guard refused a query before parsing it."""

    TOO_LONG = "too_long"
    TOO_DEEP = "too_deep"
    TOO_COMPLEX = "too_complex"
    FEDERATION = "federation"


class QueryRefused(SDTQueryError):
    """A query or update the guard refuses before any parser sees it (``reason`` says why)."""

    def __init__(self, query: str, reason: RefusalReason, message: str) -> None:
        self.reason = reason
        super().__init__(query, message)


def tokens(text: str) -> Iterator[tuple[str, str]]:
    """(kind, text) lexical tokens of a SPARQL string; kinds: comment string iri var word space other."""
    for m in _TOKEN.finditer(text):
        yield m.lastgroup or "other", m.group()


def query_form(text: str) -> str:
    """``SELECT``/``ASK``/``CONSTRUCT``/``DESCRIBE`` for a query, ``UPDATE`` for an update, else ``""``.

    >>> query_form("PREFIX x: <urn:x#> # a comment\\n ask { ?s ?p ?o }")
    'ASK'
    >>> query_form("INSERT DATA { <urn:a> <urn:b> 1 }")
    'UPDATE'
    """
    for kind, tok in tokens(text):
        if kind == "word":
            up = tok.upper()
            if up in _FORMS:
                return up
            if up in _UPDATE_WORDS:
                return "UPDATE"
            if up not in ("PREFIX", "BASE") and ":" not in tok:
                return ""
    return ""


def _host_allowed(iri: str, allowed: frozenset[str]) -> bool:
    try:
        parts = urlsplit(iri[1:-1])
        host, port = (parts.hostname or "").lower(), parts.port
    except ValueError:
        return False
    return bool(host) and (host in allowed or (port is not None and f"{host}:{port}" in allowed))


@functools.lru_cache(maxsize=4096)
def guard_query(text: str, allowed_hosts: frozenset[str] = frozenset(), max_chars: int = MAX_QUERY_CHARS) -> str:
    """``text`` if it may be parsed, else :class:`QueryRefused`: size, nesting depth and chain
    length are bounded before parsing (a deep query would overflow the parser's stack), and
    ``SERVICE`` / ``LOAD`` (the store fetching a URL) are refused unless their host is in
    ``allowed_hosts`` (``"host"`` or ``"host:port"``).

    >>> guard_query("ASK { ?s ?p ?o }")
    'ASK { ?s ?p ?o }'
    >>> guard_query("SELECT * { SERVICE <http://10.0.0.1/sparql> { ?s ?p ?o } }")
    Traceback (most recent call last):
    ...
    sdt_kg.store.QueryRefused: SPARQL error: SERVICE <http://10.0.0.1/sparql> is refused: ...
    ...
    """
    if len(text) > max_chars:
        raise QueryRefused(text[:200], RefusalReason.TOO_LONG, f"the query has {len(text)} characters, over the limit of {max_chars}")
    depth = deepest = ops = clauses = 0
    fetch: str | None = None  # the clause (SERVICE / LOAD) whose IRI comes next
    for kind, tok in tokens(text):
        if kind in ("space", "comment"):
            continue
        if fetch is not None:
            if kind == "word" and tok.upper() == "SILENT":
                continue
            where = tok if kind == "iri" else f"{tok} (a variable or non-IRI endpoint)"
            if kind != "iri" or not _host_allowed(tok, allowed_hosts):
                hint = (f"this store federates only to {', '.join(sorted(allowed_hosts))}" if allowed_hosts else
                        "federation is off (start `sdt serve --allow-service HOST[,HOST]` to allow named hosts)")
                raise QueryRefused(text[:200], RefusalReason.FEDERATION,
                                   f"{fetch} {where} is refused: it would make the store fetch a URL; {hint}")
            fetch = None
        if kind == "other":
            if tok in _OPEN:
                depth += 1
                deepest = max(deepest, depth)
                if deepest > MAX_QUERY_DEPTH:
                    raise QueryRefused(text[:200], RefusalReason.TOO_DEEP,
                                       f"the query nests brackets deeper than {MAX_QUERY_DEPTH} levels; flatten it")
                clauses += tok == "{"
            elif tok in _CLOSE:
                depth = max(0, depth - 1)
            elif tok in _OPERATORS:
                ops += 1
        elif kind == "word":
            up = tok.upper()
            if up in _CLAUSES:
                clauses += 1
                if up in ("SERVICE", "LOAD"):
                    fetch = up
        if ops > MAX_QUERY_OPERATORS or clauses > MAX_QUERY_CLAUSES:
            raise QueryRefused(text[:200], RefusalReason.TOO_COMPLEX,
                               f"the query chains more than {MAX_QUERY_OPERATORS} operators or {MAX_QUERY_CLAUSES} "
                               "groups/clauses; split it")
    if fetch is not None:
        raise QueryRefused(text[:200], RefusalReason.FEDERATION, f"{fetch} without an endpoint IRI is refused")
    return text


class TimeLimit:
    """The time limit of the store calls one thread makes inside :meth:`Store.time_limit`."""

    def __init__(self, seconds: float) -> None:
        self.deadline = time.monotonic() + seconds
        self.cancelled = False

    def remaining(self) -> float:
        """Seconds left (0 once cancelled or past the deadline)."""
        return 0.0 if self.cancelled else max(0.0, self.deadline - time.monotonic())

    def cancel(self) -> None:
        """Stop the call in flight, if the store can (see :attr:`Store.stoppable`), and any later one."""
        self.cancelled = True


class Store(abc.ABC):
    """A quad store holding the TBox, the inferred closure and scene ABoxes as named graphs."""

    #: registry name of the backend (``"rdflib"``, ``"oxigraph"``, ...)
    name: str = "abstract"
    #: hosts SERVICE / LOAD may reach (empty: none; see :func:`guard_query`)
    allowed_service_hosts: frozenset[str] = frozenset()
    #: whether :meth:`time_limit` stops a call that is running (a remote store closes its connection);
    #: an embedded store computes in this process, so only a forked worker can be stopped
    stoppable: bool = False
    #: whether only this process writes to the store (an embedded one): a graph then holds exactly what the
    #: SDT wrote, and reloading a scene may write just the difference (:meth:`SDT.load_scene`)
    private: bool = False
    #: whether the store lives in this process's memory only (nothing outlives the process)
    in_memory: bool = False

    @contextlib.contextmanager
    def time_limit(self, seconds: float) -> Iterator[TimeLimit]:
        """Bound the store calls this thread makes inside the block; ``cancel()`` on what it yields stops them."""
        yield TimeLimit(seconds)

    # -- writing -----------------------------------------------------------------
    @abc.abstractmethod
    def add(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        """Add triples to the named graph ``graph``."""

    @abc.abstractmethod
    def remove(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        """Remove triples (absent ones are ignored) from the named graph ``graph``."""

    @abc.abstractmethod
    def clear(self, graph: URIRef) -> None:
        """Remove every triple of the named graph ``graph``."""

    def load_turtle(self, data: str, graph: URIRef) -> None:
        """Parse Turtle text into the named graph ``graph``."""
        g = Graph()
        try:
            g.parse(data=data, format="turtle")
        except Exception as exc:  # rdflib raises many parser types; give one
            raise SDTError(f"cannot parse Turtle for graph <{graph}>: {exc}") from exc
        self.add(graph, g)

    def load_nquads(self, data: bytes) -> None:
        """Add N-Quads (each quad into its named graph), e.g. a cached TBox snapshot."""
        ds = Dataset()
        with warnings.catch_warnings():  # rdflib's nquads parser uses its own deprecated API
            warnings.simplefilter("ignore", DeprecationWarning)
            ds.parse(data=data.decode("utf-8"), format="nquads")
        for g in ds.graphs():
            if isinstance(g.identifier, URIRef) and len(g):
                self.add(g.identifier, g)

    # -- reading -----------------------------------------------------------------
    @abc.abstractmethod
    def triples(self, graph: URIRef) -> Iterator[Triple]:
        """Iterate over the triples of one named graph."""

    @abc.abstractmethod
    def graphs(self) -> list[URIRef]:
        """Names of the non-empty named graphs."""

    def graph(self, graph: URIRef) -> Graph:
        """A copy of one named graph as an rdflib ``Graph``."""
        g = Graph()
        for p, iri in PREFIXES.items():
            g.bind(p, iri)
        for t in self.triples(graph):
            g.add(t)
        return g

    @abc.abstractmethod
    def select(self, query: str, bindings: Bindings | None = None) -> tuple[list[str], Rows]:
        """Run a SELECT; return (variable names, rows of terms or None)."""

    @abc.abstractmethod
    def ask(self, query: str, bindings: Bindings | None = None) -> bool:
        """Run an ASK and return its boolean."""

    @abc.abstractmethod
    def construct(self, query: str, bindings: Bindings | None = None) -> Graph:
        """Run a CONSTRUCT (or DESCRIBE) and return an rdflib ``Graph``."""

    #: whether :meth:`ask_many` saves work over asking one by one (a remote store: round trips)
    batches_asks: bool = False

    def ask_many(self, queries: list[str], bindings: Bindings | None = None) -> list[bool]:
        """Several ASKs with the same bindings; a remote store answers them in one round trip."""
        return [self.ask(q, bindings) for q in queries]

    def update(self, update: str) -> None:
        """Run a SPARQL Update (guarded like queries); backends without updates refuse."""
        raise SDTError(f"the {self.name} store does not support SPARQL Update")

    def __len__(self) -> int:
        return sum(sum(1 for _ in self.triples(g)) for g in self.graphs())

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources (files, connections); the default does nothing."""


# ------------------------------------------------------------------------------------
# rdflib


def _quiet(fn):  # type: ignore[no-untyped-def]
    """Silence rdflib 7's DeprecationWarning raised from inside its own Dataset code."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):  # type: ignore[no-untyped-def]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            return fn(*args, **kwargs)

    return wrapper


class RdflibStore(Store):
    """rdflib ``Dataset`` in memory; queries are parsed once (``prepareQuery``) and cached."""

    name = "rdflib"
    private = True
    in_memory = True

    def __init__(self) -> None:
        self.ds = Dataset(default_union=True)  # union default graph, as the templates expect
        for p, iri in PREFIXES.items():
            self.ds.bind(p, iri)

    def _g(self, graph: URIRef) -> Graph:
        return self.ds.graph(URIRef(graph))

    @_quiet
    def add(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        g = self._g(graph)
        g.addN((s, p, o, g) for s, p, o in triples)

    @_quiet
    def remove(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        g = self._g(graph)
        for t in list(triples):
            g.remove(t)

    @_quiet
    def clear(self, graph: URIRef) -> None:
        self._g(graph).remove((None, None, None))

    def load_turtle(self, data: str, graph: URIRef) -> None:
        try:
            self._g(graph).parse(data=data, format="turtle")
        except Exception as exc:
            raise SDTError(f"cannot parse Turtle for graph <{graph}>: {exc}") from exc

    @_quiet
    def load_nquads(self, data: bytes) -> None:
        self.ds.parse(data=data.decode("utf-8"), format="nquads")

    @_quiet
    def triples(self, graph: URIRef) -> Iterator[Triple]:
        return iter(list(self._g(graph).triples((None, None, None))))

    @_quiet
    def graphs(self) -> list[URIRef]:
        return [URIRef(g.identifier) for g in self.ds.graphs() if isinstance(g.identifier, URIRef) and len(g) and str(g.identifier) != "urn:x-rdflib:default"]

    @_quiet
    def update(self, update: str) -> None:
        guard_query(update, self.allowed_service_hosts)
        try:
            self.ds.update(update, initNs=PREFIXES)
        except Exception as exc:  # rdflib's parser raises pyparsing errors
            raise SDTQueryError(update, str(exc)) from exc

    @staticmethod
    @functools.lru_cache(maxsize=1024)
    def _prepare(query: str):  # type: ignore[no-untyped-def]
        from rdflib.plugins.sparql import prepareQuery

        try:
            return prepareQuery(query, initNs=PREFIXES)
        except Exception as exc:
            raise SDTQueryError(query, str(exc)) from exc

    def _run(self, query: str, bindings: Bindings | None):  # type: ignore[no-untyped-def]
        guard_query(query, self.allowed_service_hosts)
        prepared = self._prepare(query)
        try:
            with warnings.catch_warnings():  # rdflib's engine warns about its own deprecated API
                warnings.simplefilter("ignore", DeprecationWarning)
                return self.ds.query(prepared, initBindings=dict(bindings) if bindings else None)
        except SDTQueryError:
            raise
        except Exception as exc:
            raise SDTQueryError(query, str(exc)) from exc

    @_quiet
    def select(self, query: str, bindings: Bindings | None = None) -> tuple[list[str], Rows]:
        res = self._run(query, bindings)
        if res.type != "SELECT":
            raise SDTQueryError(query, f"expected a SELECT query, got {res.type}")
        names = [str(v) for v in res.vars or []]
        return names, [tuple(row) for row in res]

    @_quiet
    def ask(self, query: str, bindings: Bindings | None = None) -> bool:
        res = self._run(query, bindings)
        if res.type != "ASK":
            raise SDTQueryError(query, f"expected an ASK query, got {res.type}")
        return bool(res.askAnswer)

    @_quiet
    def construct(self, query: str, bindings: Bindings | None = None) -> Graph:
        res = self._run(query, bindings)
        if res.type not in ("CONSTRUCT", "DESCRIBE"):
            raise SDTQueryError(query, f"expected a CONSTRUCT or DESCRIBE query, got {res.type}")
        g = Graph()
        for p, iri in PREFIXES.items():
            g.bind(p, iri)
        for t in res.graph:
            g.add(t)
        return g


# ------------------------------------------------------------------------------------
# pyoxigraph


BULK_ADD_MIN = 256  # triples in one add from which the in-memory store is written as N-Triples text (a scene load)
_NT_ESCAPES = str.maketrans({"\\": "\\\\", '"': '\\"', "\n": "\\n", "\r": "\\r"})
_NT_UNSAFE_IRI = re.compile(r'[\x00-\x20<>"{}|^`\\]')  # what an N-Triples IRI may not hold unescaped
_XSD_STRING = str(XSD.string)
REBUILD_AFTER_WRITES = 50_000  # about 25 episodes' scene loads and syncs: clearing a scene then stays about a millisecond


def _by_id(cache: dict[int, tuple[Any, Any]], t: Any, build: Callable[[Any], Any]) -> Any:
    """``build(t)``, remembered by ``id(t)`` (rdflib's Literal.__hash__ is slow); the entry keeps ``t`` alive,
    so its id stays its own, and the memory is emptied when it grows past 200,000 terms."""
    hit = cache.get(id(t))
    if hit is not None and hit[0] is t:
        return hit[1]
    if len(cache) > 200_000:
        cache.clear()
    out = build(t)
    cache[id(t)] = (t, out)
    return out


def _nt_form(t: Any) -> str | None:
    """``t`` in N-Triples, or None where it must go through pyoxigraph's own terms (a blank node, an odd IRI)."""
    if isinstance(t, URIRef):
        return None if _NT_UNSAFE_IRI.search(t) else f"<{t}>"
    if not isinstance(t, Literal):
        return None
    lex = '"' + str(t).translate(_NT_ESCAPES) + '"'
    if t.language:
        return f"{lex}@{t.language}"
    if t.datatype is not None and str(t.datatype) != _XSD_STRING:
        return None if _NT_UNSAFE_IRI.search(t.datatype) else f"{lex}^^<{t.datatype}>"
    return lex


class OxigraphStore(Store):
    """pyoxigraph ``Store`` (Rust, in memory or on disk at ``path``); bindings via substitutions."""

    name = "oxigraph"
    private = True

    def __init__(self, path: str | None = None) -> None:
        import pyoxigraph as ox

        self._ox = ox
        self.store = ox.Store(path) if path else ox.Store()
        self.in_memory = not path
        self._writes = 0  # quads added or removed since the in-memory store was built (see :meth:`clear`)
        self._var_cache: dict[str, object] = {}
        self._iri_cache: dict[str, object] = {}  # URIRef → NamedNode for bindings (hot path)
        self._term_cache: dict[int, tuple[Node, object]] = {}  # id(term) → (term, pyoxigraph term) for writes
        self._nt_cache: dict[int, tuple[Node, str | None]] = {}  # id(term) → (term, its N-Triples form) for bulk writes
        self._written: dict[Any, dict[int, tuple[Triple, object]]] = {}  # graph → id(triple) → (triple, its quad), see add
        self._xsd_string = str(XSD.string)
        self._lang_string = str(RDF.langString)

    # term conversion (rdflib ⇄ pyoxigraph), kept tiny because it is on the hot path
    def _to_ox(self, t: Node):  # type: ignore[no-untyped-def]
        ox = self._ox
        if isinstance(t, URIRef):
            return ox.NamedNode(str(t))
        if isinstance(t, BNode):
            return ox.BlankNode(str(t))
        if isinstance(t, Literal):
            if t.language:
                return ox.Literal(str(t), language=t.language)
            if t.datatype is not None:
                return ox.Literal(str(t), datatype=ox.NamedNode(str(t.datatype)))
            return ox.Literal(str(t))
        raise SDTError(f"cannot store term {t!r} of type {type(t).__name__}")

    def _from_ox(self, t):  # type: ignore[no-untyped-def]
        ox = self._ox
        if t is None:
            return None
        if isinstance(t, ox.NamedNode):
            return URIRef(t.value)
        if isinstance(t, ox.BlankNode):
            return BNode(t.value)
        if isinstance(t, ox.Literal):
            if t.language:
                return Literal(t.value, lang=t.language)
            dt = t.datatype.value
            # rdflib keeps plain and xsd:string literals apart; plain is the idiom
            return Literal(t.value) if dt == self._xsd_string else Literal(t.value, datatype=URIRef(dt))
        raise SDTError(f"unsupported term from oxigraph: {t!r}")

    def _quads(self, graph: URIRef, triples: Iterable[Triple]):  # type: ignore[no-untyped-def]
        g = self._ox.NamedNode(str(graph))
        Q = self._ox.Quad
        conv = self._to_ox_cached
        return [Q(conv(s), conv(p), conv(o), g) for s, p, o in triples]

    def _to_ox_cached(self, t: Node):  # type: ignore[no-untyped-def]
        # sync writes the same term objects again and again (the ABox caches its IRIs and literals)
        return _by_id(self._term_cache, t, self._to_ox)

    def _nt(self, t: Node) -> str | None:
        """A term in N-Triples, or None for one that must go through pyoxigraph's own terms (a blank node, an odd IRI)."""
        return _by_id(self._nt_cache, t, _nt_form)

    def _bulk_add(self, graph: URIRef, triples: Iterable[Triple]) -> bool:
        """Write many triples as N-Triples text that pyoxigraph parses and indexes in Rust (a scene load: some
        2,000 triples, where building a Quad object per triple took half the time); False when a term needs
        the quad path or the text was refused."""
        nt = self._nt
        lines = []
        for s, p, o in triples:
            a, b, c = nt(s), nt(p), nt(o)
            if a is None or b is None or c is None:
                return False
            lines.append(f"{a} {b} {c} .\n")
        try:  # one transaction: text pyoxigraph refuses writes nothing, and the quad path then says what is wrong
            self.store.load("".join(lines).encode("utf-8"), format=self._ox.RdfFormat.N_TRIPLES,
                            to_graph=self._ox.NamedNode(str(graph)))
        except (SyntaxError, ValueError):
            return False
        return True

    def add(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        triples = triples if isinstance(triples, (list, tuple, set, frozenset)) else list(triples)
        if self.in_memory and len(triples) >= BULK_ADD_MIN and self._bulk_add(graph, triples):
            self._writes += len(triples)  # a removal later builds its quad (sync removes a few triples a step)
            return
        quads = self._quads(graph, triples)
        self._writes += len(quads)
        self.store.extend(quads)
        # sync removes the very triple objects it added: keep their quads, so a removal builds none (~2 µs each)
        written = self._written.setdefault(graph, {})
        if len(written) > 200_000:  # triples removed by other means (an update, a rebuilt store) are never popped
            written.clear()
        for t, q in zip(triples, quads):
            written[id(t)] = (t, q)

    def remove(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        written = self._written.get(graph, {})
        rm = self.store.remove
        n = 0
        for t in triples:
            hit = written.pop(id(t), None)
            # the entry holds its triple, so an id found belongs to that very object
            q = hit[1] if hit is not None else self._quads(graph, (t,))[0]
            rm(q)
            n += 1
        self._writes += n

    def clear(self, graph: URIRef) -> None:
        self._written.pop(graph, None)
        g = self._ox.NamedNode(str(graph))
        if g in set(self.store.named_graphs()):
            if self.in_memory and self._writes > REBUILD_AFTER_WRITES:
                self._rebuild_without(g)
            else:
                self.store.clear_graph(g)

    def _rebuild_without(self, g: Any) -> None:
        """A fresh in-memory store with every quad but those of ``g`` (which stays, empty, as clear_graph leaves it).

        pyoxigraph's in-memory store keeps the history of removed quads, so clearing a graph (a scene, once
        per episode) slows down with every write before it; copying the live quads is a few milliseconds."""
        old = self.store
        new = self._ox.Store()
        new.extend(q for q in old if q.graph_name != g)
        for name in old.named_graphs():
            new.add_graph(name)
        self.store, self._writes = new, 0

    def load_turtle(self, data: str, graph: URIRef) -> None:
        ox = self._ox
        try:
            self.store.load(data, format=ox.RdfFormat.TURTLE, to_graph=ox.NamedNode(str(graph)))
        except SyntaxError as exc:
            raise SDTError(f"cannot parse Turtle for graph <{graph}>: {exc}") from exc

    def load_nquads(self, data: bytes) -> None:
        self.store.load(data, format=self._ox.RdfFormat.N_QUADS)  # native parser: no term conversion

    def triples(self, graph: URIRef) -> Iterator[Triple]:
        g = self._ox.NamedNode(str(graph))
        for q in self.store.quads_for_pattern(None, None, None, g):
            yield (self._from_ox(q.subject), self._from_ox(q.predicate), self._from_ox(q.object))

    def graphs(self) -> list[URIRef]:
        out = []
        for g in self.store.named_graphs():
            if isinstance(g, self._ox.NamedNode) and next(iter(self.store.quads_for_pattern(None, None, None, g)), None) is not None:
                out.append(URIRef(g.value))
        return out

    def _subs(self, bindings: Bindings | None):  # type: ignore[no-untyped-def]
        if not bindings:
            return None
        subs = {}
        for k, v in bindings.items():
            var = self._var_cache.get(k)
            if var is None:  # Variable objects are reused: bindings are on the hot path
                var = self._var_cache[k] = self._ox.Variable(k)
            if isinstance(v, URIRef):
                node = self._iri_cache.get(v)
                if node is None:
                    if len(self._iri_cache) > 100_000:
                        self._iri_cache.clear()
                    node = self._iri_cache[v] = self._ox.NamedNode(str(v))
                subs[var] = node
            else:
                subs[var] = self._to_ox(v)
        return subs

    def update(self, update: str) -> None:
        guard_query(update, self.allowed_service_hosts)
        try:
            self.store.update(update, prefixes=PREFIXES)
        except (SyntaxError, RuntimeError, OSError, ValueError, TypeError) as exc:
            raise SDTQueryError(update, str(exc)) from exc

    def _run(self, query: str, bindings: Bindings | None):  # type: ignore[no-untyped-def]
        guard_query(query, self.allowed_service_hosts)
        try:
            return self.store.query(
                query, prefixes=PREFIXES, use_default_graph_as_union=True, substitutions=self._subs(bindings)
            )
        except SyntaxError as exc:
            raise SDTQueryError(query, str(exc)) from exc
        except (RuntimeError, OSError, ValueError, TypeError) as exc:
            if bindings and "does not contains variable" in str(exc):
                # SELECT substitutions must be projected; join the values inline instead
                return self._run(inline_bindings(query, bindings), None)
            raise SDTQueryError(query, str(exc)) from exc

    def select(self, query: str, bindings: Bindings | None = None) -> tuple[list[str], Rows]:
        res = self._run(query, bindings)
        if not isinstance(res, self._ox.QuerySolutions):
            raise SDTQueryError(query, "expected a SELECT query")
        names = [v.value for v in res.variables]
        conv = self._from_ox
        return names, [tuple(conv(sol[n]) for n in names) for sol in res]

    def ask(self, query: str, bindings: Bindings | None = None) -> bool:
        res = self._run(query, bindings)
        if not isinstance(res, self._ox.QueryBoolean):
            raise SDTQueryError(query, "expected an ASK query")
        return bool(res)

    def construct(self, query: str, bindings: Bindings | None = None) -> Graph:
        res = self._run(query, bindings)
        if not isinstance(res, self._ox.QueryTriples):
            raise SDTQueryError(query, "expected a CONSTRUCT or DESCRIBE query")
        g = Graph()
        for p, iri in PREFIXES.items():
            g.bind(p, iri)
        conv = self._from_ox
        for t in res:
            g.add((conv(t.subject), conv(t.predicate), conv(t.object)))
        return g


# ------------------------------------------------------------------------------------
# registry

_REGISTRY: dict[str, Callable[..., Store]] = {}

#: The default backend, chosen by benchmarks/bench_ca.py (C_a median latency).
DEFAULT_BACKEND = "oxigraph"


def register_store(name: str, factory: Callable[..., Store]) -> None:
    """Make a backend available to :func:`open_store` (e.g. a remote SPARQL endpoint)."""
    _REGISTRY[name] = factory


def store_names() -> list[str]:
    """Names of the registered backends."""
    return sorted(set(_REGISTRY) | set(_LAZY_PLUGINS))


def open_store(spec: str | Store | None = None, **kwargs: object) -> Store:
    """Open a backend by name, ``"name:argument"`` (e.g. ``"oxigraph:/path/to/dir"``), or pass a Store through.

    ``"memory"`` is an alias of the default in-memory backend.
    """
    if isinstance(spec, Store):
        return spec
    spec = spec or DEFAULT_BACKEND
    name, _, arg = spec.partition(":")
    if name == "memory":
        name = DEFAULT_BACKEND
    factory = _REGISTRY.get(name)
    if factory is None and name in _LAZY_PLUGINS:  # plugins that register themselves on import
        import importlib

        importlib.import_module(_LAZY_PLUGINS[name])
        factory = _REGISTRY.get(name)
    if factory is None:
        import difflib

        close = difflib.get_close_matches(name, store_names(), n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise SDTError(f"unknown store backend {name!r}: known are {', '.join(store_names())}{hint}")
    return factory(arg, **kwargs) if arg else factory(**kwargs)


# Plugins living in their own module, imported on first use (keeps httpx off the embedded path).
_LAZY_PLUGINS: dict[str, str] = {"sparql": "sdt_kg.remote_store"}

register_store("rdflib", lambda **kw: RdflibStore())
register_store("oxigraph", lambda path=None, **kw: OxigraphStore(path))


def bindings_as_values(bindings: Bindings | None, node_to_sparql: Callable[[Node], str] | None = None) -> str:
    """A ``VALUES`` clause equal to ``bindings``: for backends without substitutions (remote endpoints)."""
    if not bindings:
        return ""
    n3 = node_to_sparql or (lambda n: n.n3())
    names: Sequence[str] = list(bindings)
    return "VALUES (" + " ".join("?" + n for n in names) + ") { (" + " ".join(n3(bindings[n]) for n in names) + ") }"


def inline_bindings(query: str, bindings: Bindings) -> str:
    """``query`` with a VALUES clause for ``bindings`` as the first element of its WHERE group."""
    i = query.find("{")
    if i < 0:
        raise SDTQueryError(query, "query has no group pattern to bind variables in")
    return query[: i + 1] + " " + bindings_as_values(bindings) + " " + query[i + 1 :]
