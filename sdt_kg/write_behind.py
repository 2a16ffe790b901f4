"""A store whose scene writes wait until a query can see them.

A walk rewrites every object's ``distance`` and many ``isVisible`` flags, but C_a's queries read neither:
writing them to the store at every step was half of a sync. :class:`WriteBehindStore` wraps an embedded
store; the SDT hands it a sync's changes with :meth:`~WriteBehindStore.defer`, and they are written
predicate by predicate just before a query whose patterns can match that predicate
(:func:`~sdt_kg.query_reads.predicates_read`), or before anything else that reads or writes the store.
A change undone before anyone read it (a distance replaced by the next walk's) is never written.

>>> from rdflib import Literal, URIRef
>>> from sdt_kg.store import OxigraphStore
>>> from sdt_kg.namespaces import SDT
>>> st = WriteBehindStore(OxigraphStore())
>>> g, apple = URIRef("urn:scene"), URIRef("urn:apple")
>>> st.defer(g, {(apple, SDT.distance, Literal(1.5)), (apple, SDT.isOpen, Literal(True))}, ())
>>> sorted(st.waiting())
['https://w3id.org/sdt-planner/ontology#distance', 'https://w3id.org/sdt-planner/ontology#isOpen']
>>> st.ask("ASK { ?o sdt:isOpen true }")  # writes isOpen first; distance still waits
True
>>> sorted(st.waiting())
['https://w3id.org/sdt-planner/ontology#distance']
>>> st.ask("ASK { ?s ?p ?d FILTER(?d > 1) }")  # any predicate: everything is written first
True
>>> st.waiting()
set()
"""
from __future__ import annotations

import contextlib
from typing import Any, Iterable, Iterator

from rdflib import Graph, URIRef

from .query_reads import predicates_read
from .store import Bindings, Rows, Store, TimeLimit, Triple

_Pending = dict[Any, dict[int, Triple]]  # predicate term → id(triple) → triple


class WriteBehindStore(Store):
    """An embedded store (``inner``) that writes deferred scene changes when a query needs them.

    Everything but :meth:`defer` and the queries it can prove independent of what waits behaves as on
    ``inner``, with all waiting writes made first.
    """

    def __init__(self, inner: Store) -> None:
        self.inner = inner
        self.name = inner.name
        self._adds: dict[URIRef, _Pending] = {}
        self._removes: dict[URIRef, _Pending] = {}
        self._waiting: set[str] = set()  # IRIs of the predicates with a write waiting (or an emptied entry) somewhere
        self._terms: dict[str, Any] = {}  # predicate IRI → the term its waiting writes are kept under

    # -- deferred writes ---------------------------------------------------------------
    def defer(self, graph: URIRef, added: Iterable[Triple], removed: Iterable[Triple]) -> None:
        """Remember a change of ``graph`` (its removals before its additions) until something reads it.

        A removed triple is the very object an earlier :meth:`defer` added (the SDT's ABox removes what it
        wrote): if that addition still waits, the two cancel.
        """
        adds, removes = self._adds.setdefault(graph, {}), self._removes.setdefault(graph, {})
        for t in removed:  # runs for every changed triple of every step: kept to plain dict operations
            p = t[1]
            waiting = adds.get(p)
            if waiting is not None and waiting.pop(id(t), None) is not None:
                continue  # its addition never reached the store
            pend = removes.get(p)
            if pend is None:
                pend = removes[p] = {}
                self._wait(p)
            pend[id(t)] = t
        for t in added:
            p = t[1]
            pend = adds.get(p)
            if pend is None:
                pend = adds[p] = {}
                self._wait(p)
            pend[id(t)] = t

    def _wait(self, p: Any) -> None:
        name = str(p)
        self._waiting.add(name)
        self._terms[name] = p

    def waiting(self) -> set[str]:
        """The predicates with a write still waiting."""
        return {name for name in self._waiting
                if any(pend.get(self._terms[name]) for pend in (*self._adds.values(), *self._removes.values()))}

    def flush(self, predicates: Iterable[str] | None = None, graph: URIRef | None = None) -> None:
        """Write what waits: for ``predicates`` (IRIs; None: all), in ``graph`` only (None: every graph)."""
        if not self._waiting:
            return
        keys = None if predicates is None else [self._terms[n] for n in predicates if n in self._terms]
        for g in [graph] if graph is not None else list(self._adds):
            adds, removes = self._adds.get(g, {}), self._removes.get(g, {})
            out_rm: list[Triple] = []
            out_add: list[Triple] = []
            for p in list(removes) if keys is None else [p for p in keys if p in removes]:
                out_rm.extend(removes.pop(p).values())
            for p in list(adds) if keys is None else [p for p in keys if p in adds]:
                out_add.extend(adds.pop(p).values())
            if out_rm:  # every removal before any addition: a triple removed and added again ends up present
                self.inner.remove(g, out_rm)
            if out_add:
                self.inner.add(g, out_add)
        self._rewait()

    def _rewait(self) -> None:
        self._waiting = {str(p) for pend in (*self._adds.values(), *self._removes.values()) for p in pend}

    def _before_query(self, query: str) -> None:
        if self._waiting:
            reads = predicates_read(query)
            if reads is None:
                self.flush()
            elif not reads.isdisjoint(self._waiting):
                self.flush(reads & self._waiting)

    def settled(self) -> Store:
        """The inner store with every waiting write made (for a caller that must use it directly)."""
        self.flush()
        return self.inner

    # -- the Store interface: reads and other writes see everything written -------------------
    @property
    def private(self) -> bool:  # type: ignore[override]
        return self.inner.private

    @property
    def stoppable(self) -> bool:  # type: ignore[override]
        return self.inner.stoppable

    @property
    def batches_asks(self) -> bool:  # type: ignore[override]
        return self.inner.batches_asks

    @property
    def allowed_service_hosts(self) -> frozenset[str]:  # type: ignore[override]
        return self.inner.allowed_service_hosts

    @allowed_service_hosts.setter
    def allowed_service_hosts(self, hosts: frozenset[str]) -> None:
        self.inner.allowed_service_hosts = hosts

    @contextlib.contextmanager
    def time_limit(self, seconds: float) -> Iterator[TimeLimit]:
        with self.inner.time_limit(seconds) as limit:
            yield limit

    def add(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        self.flush(graph=graph)
        self.inner.add(graph, triples)

    def remove(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        self.flush(graph=graph)
        self.inner.remove(graph, triples)

    def clear(self, graph: URIRef) -> None:
        self._adds.pop(graph, None)  # what waited for the graph is moot
        self._removes.pop(graph, None)
        self._rewait()
        self.inner.clear(graph)

    def load_turtle(self, data: str, graph: URIRef) -> None:
        self.flush()
        self.inner.load_turtle(data, graph)

    def load_nquads(self, data: bytes) -> None:
        self.flush()
        self.inner.load_nquads(data)

    def triples(self, graph: URIRef) -> Iterator[Triple]:
        self.flush(graph=graph)
        return self.inner.triples(graph)

    def graphs(self) -> list[URIRef]:
        self.flush()
        return self.inner.graphs()

    def graph(self, graph: URIRef) -> Graph:
        self.flush(graph=graph)
        return self.inner.graph(graph)

    def select(self, query: str, bindings: Bindings | None = None) -> tuple[list[str], Rows]:
        self._before_query(query)
        return self.inner.select(query, bindings)

    def ask(self, query: str, bindings: Bindings | None = None) -> bool:
        self._before_query(query)
        return self.inner.ask(query, bindings)

    def construct(self, query: str, bindings: Bindings | None = None) -> Graph:
        self._before_query(query)
        return self.inner.construct(query, bindings)

    def ask_many(self, queries: list[str], bindings: Bindings | None = None) -> list[bool]:
        for q in queries:
            self._before_query(q)
        return self.inner.ask_many(queries, bindings)

    def update(self, update: str) -> None:
        self.flush()
        self.inner.update(update)

    def __len__(self) -> int:
        self.flush()
        return len(self.inner)

    def close(self) -> None:
        self.flush()
        self.inner.close()

    def __getattr__(self, name: str) -> Any:  # the backend's own API (e.g. pyoxigraph's store): all written first
        if name.startswith("__") or name in ("inner", "_adds", "_removes", "_waiting", "_terms"):
            raise AttributeError(name)
        self.flush()
        return getattr(self.inner, name)


__all__ = ["WriteBehindStore"]
