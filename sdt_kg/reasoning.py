"""Reasoning over the TBox: classification, consistency and the inferred closure.

Runs at load and edit time, never per query. The result (:class:`Closure`) goes into
the ``inferred`` named graph:

* ``rdfs:subClassOf`` between named classes (HermiT via owlready2; pure-Python
  OWL-RL via ``owlrl`` plus a structural completion for defined classes when Java is
  absent; ``reasoner="none"`` gives the told hierarchy plus that completion);
* the shortcuts ``C sdt:affords D`` (``C ⊑ ∃hasDisposition.D``) and
  ``R sdt:accepts T`` (``R ⊑ ∃canContain.T``, filtered by any ``∀canContain``),
  taken over the subclass closure so a template needs one triple pattern.

HermiT costs seconds, so the closure is cached on disk keyed by a hash of the TBox
content (``$SDT_CACHE_DIR``, else ``$XDG_CACHE_HOME/sdt-planner``, else
``~/.cache/sdt-planner``); a changed TBox recomputes. Each kind of cache entry keeps its
:data:`CACHE_KEEP` most recently used files (``$SDT_CACHE_KEEP`` overrides); older ones are
deleted when a new one is written.

>>> from rdflib import Graph
>>> tbox = Graph().parse(data='''
... @prefix sdt: <https://w3id.org/sdt-planner/ontology#> .
... @prefix owl: <http://www.w3.org/2002/07/owl#> .
... @prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
... sdt:ThorObject a owl:Class . sdt:Pickupable a owl:Class .
... sdt:PickupableObject owl:equivalentClass [ owl:intersectionOf ( sdt:ThorObject
...     [ a owl:Restriction ; owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Pickupable ] ) ] .
... sdt:Mug a owl:Class ; rdfs:subClassOf sdt:ThorObject ,
...     [ a owl:Restriction ; owl:onProperty sdt:hasDisposition ; owl:someValuesFrom sdt:Pickupable ] .
... ''', format="turtle")
>>> c = compute_closure(tbox, reasoner="none", use_cache=False)
>>> from sdt_kg.namespaces import SDT
>>> SDT.PickupableObject in c.superclasses[SDT.Mug], SDT.Pickupable in c.affords[SDT.Mug]
(True, True)
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from rdflib import BNode, Graph, URIRef
from rdflib.collection import Collection
from rdflib.namespace import OWL, RDF, RDFS
from rdflib.term import Node

from .errors import InconsistentOntologyError, SDTError
from .namespaces import SDT

log = logging.getLogger("sdt_kg.reasoning")

#: bump when the closure format or derivation changes (invalidates caches)
CLOSURE_VERSION = "3"
REASONERS = ("hermit", "owlrl", "none")

_IGNORED = {OWL.Thing, OWL.Nothing, RDFS.Resource, OWL.Class}


@dataclass
class Closure:
    """The inferred knowledge of a TBox."""

    superclasses: dict[URIRef, frozenset[URIRef]]  # named class → named superclasses, itself included
    affords: dict[URIRef, frozenset[URIRef]] = field(default_factory=dict)
    accepts: dict[URIRef, frozenset[URIRef]] = field(default_factory=dict)
    reasoner: str = "none"  # which path computed it: hermit | owlrl | none
    from_cache: bool = False
    consistent: bool = True
    unsatisfiable: list[URIRef] = field(default_factory=list)

    def triples(self) -> Iterable[tuple[Node, Node, Node]]:
        """The triples of the ``inferred`` graph."""
        for c, sups in self.superclasses.items():
            for s in sups:
                if s != c:
                    yield (c, RDFS.subClassOf, s)
        for c, ds in self.affords.items():
            for d in ds:
                yield (c, SDT.affords, d)
        for r, ts in self.accepts.items():
            for t in ts:
                yield (r, SDT.accepts, t)

    def subclasses(self) -> dict[URIRef, set[URIRef]]:
        """Inverse of :attr:`superclasses` (each class included in its own set)."""
        inv: dict[URIRef, set[URIRef]] = {}
        for c, sups in self.superclasses.items():
            for s in sups:
                inv.setdefault(s, set()).add(c)
        return inv


# ------------------------------------------------------------------------------------
# helpers over the told TBox


def named_classes(tbox: Graph) -> set[URIRef]:
    """Named classes declared or used as classes in the TBox."""
    out: set[URIRef] = set()
    for s in tbox.subjects(RDF.type, OWL.Class):
        if isinstance(s, URIRef):
            out.add(s)
    for s, o in tbox.subject_objects(RDFS.subClassOf):
        for x in (s, o):
            if isinstance(x, URIRef):
                out.add(x)
    for s, o in tbox.subject_objects(OWL.equivalentClass):
        for x in (s, o):
            if isinstance(x, URIRef):
                out.add(x)
    return out - _IGNORED


def _told_closure(tbox: Graph, classes: set[URIRef]) -> dict[URIRef, set[URIRef]]:
    """Reflexive-transitive closure of told named subClassOf/equivalentClass."""
    direct: dict[URIRef, set[URIRef]] = {c: set() for c in classes}
    for s, o in tbox.subject_objects(RDFS.subClassOf):
        if isinstance(s, URIRef) and isinstance(o, URIRef) and o not in _IGNORED:
            direct.setdefault(s, set()).add(o)
    for s, o in tbox.subject_objects(OWL.equivalentClass):
        if isinstance(s, URIRef) and isinstance(o, URIRef):
            direct.setdefault(s, set()).add(o)
            direct.setdefault(o, set()).add(s)
    return _transitive(direct)


def _transitive(direct: dict[URIRef, set[URIRef]]) -> dict[URIRef, set[URIRef]]:
    out: dict[URIRef, set[URIRef]] = {}
    for c in direct:
        seen = {c}
        stack = [c]
        while stack:
            x = stack.pop()
            for y in direct.get(x, ()):
                if y not in seen:
                    seen.add(y)
                    stack.append(y)
        out[c] = seen
    return out


def _restrictions(tbox: Graph, node: Node) -> list[tuple[URIRef, URIRef, Node]]:
    """(property, kind, filler) of the restrictions a class is told to be a subclass of."""
    out = []
    for r in tbox.objects(node, RDFS.subClassOf):
        if isinstance(r, BNode):
            p = tbox.value(r, OWL.onProperty)
            for kind in (OWL.someValuesFrom, OWL.allValuesFrom):
                f = tbox.value(r, kind)
                if p is not None and f is not None:
                    out.append((p, kind, f))
    return out


def _filler_classes(tbox: Graph, filler: Node) -> set[URIRef]:
    """A named filler, or the named members of an ``owl:unionOf`` filler."""
    if isinstance(filler, URIRef):
        return {filler}
    members = tbox.value(filler, OWL.unionOf)
    if members is not None:
        return {m for m in Collection(tbox, members) if isinstance(m, URIRef)}
    return set()


def _definitions(tbox: Graph) -> dict[URIRef, tuple[set[URIRef], list[tuple[URIRef, URIRef]]]]:
    """Defined classes ``E ≡ A ⊓ … ⊓ ∃p.D ⊓ …`` → (named conjuncts, existential conjuncts)."""
    defs = {}
    for e, x in tbox.subject_objects(OWL.equivalentClass):
        if not isinstance(e, URIRef) or not isinstance(x, BNode):
            continue
        lst = tbox.value(x, OWL.intersectionOf)
        if lst is None:
            continue
        named, exists = set(), []
        ok = True
        for m in Collection(tbox, lst):
            if isinstance(m, URIRef):
                named.add(m)
            elif tbox.value(m, OWL.someValuesFrom) is not None and isinstance(tbox.value(m, OWL.someValuesFrom), URIRef):
                exists.append((tbox.value(m, OWL.onProperty), tbox.value(m, OWL.someValuesFrom)))
            else:
                ok = False  # a conjunct we do not handle structurally: leave it to HermiT
        if ok:
            defs[e] = (named, exists)
    return defs


def structural_completion(tbox: Graph, sup: dict[URIRef, set[URIRef]]) -> dict[URIRef, set[URIRef]]:
    """EL-style subsumption by defined classes: ``C ⊑ E`` when C's supers meet every conjunct of E.

    OWL-RL cannot classify under ``≡ A ⊓ ∃p.D`` definitions; this pass adds exactly
    those subsumptions (sound; complete for the SDT's disposition-style definitions).
    """
    defs = _definitions(tbox)
    for e, (named, _) in defs.items():  # E ≡ A ⊓ … gives E ⊑ A
        sup.setdefault(e, {e}).update(*(sup.get(a, {a}) for a in named))
    told_exists: dict[URIRef, set[tuple[URIRef, URIRef]]] = {}
    for c in sup:
        told_exists[c] = {(p, f) for p, k, f in _restrictions(tbox, c) if k == OWL.someValuesFrom and isinstance(f, URIRef)}
    changed = True
    while changed:
        changed = False
        for c in list(sup):
            exists = set().union(*(told_exists.get(s, set()) for s in sup[c]))
            for e, (named, needs) in defs.items():
                if e in sup[c] or e == c:
                    continue
                if not named <= sup[c]:
                    continue
                if all(any(p == q and d in sup.get(f, {f}) for q, f in exists) for p, d in needs):
                    sup[c] |= sup.get(e, {e})
                    changed = True
        if changed:
            sup = {c: set().union(*(sup.get(s, {s}) for s in sups)) for c, sups in sup.items()}
    return sup


def shortcuts(tbox: Graph, sup: dict[URIRef, set[URIRef]]) -> tuple[dict[URIRef, frozenset[URIRef]], dict[URIRef, frozenset[URIRef]]]:
    """Derive ``affords`` and ``accepts`` from the restrictions over the subclass closure."""
    subs: dict[URIRef, set[URIRef]] = {}
    for c, sups in sup.items():
        for s in sups:
            subs.setdefault(s, set()).add(c)
    disp_root = SDT.Disposition
    affords: dict[URIRef, frozenset[URIRef]] = {}
    accepts: dict[URIRef, frozenset[URIRef]] = {}
    restr = {c: _restrictions(tbox, c) for c in sup}
    for c, sups in sup.items():
        ds: set[URIRef] = set()
        some: set[URIRef] = set()
        alls: list[set[URIRef]] = []
        for s in sups:
            for p, kind, f in restr.get(s, ()):
                fill = _filler_classes(tbox, f)
                if p == SDT.hasDisposition and kind == OWL.someValuesFrom:
                    for d in fill:
                        ds |= {x for x in sup.get(d, {d}) if x != disp_root}
                elif p == SDT.canContain:
                    expanded = set().union(*(subs.get(t, {t}) for t in fill)) if fill else set()
                    if kind == OWL.someValuesFrom:
                        some |= expanded
                    else:
                        alls.append(expanded)
        if ds:
            affords[c] = frozenset(ds)
        if alls:
            allowed = set.intersection(*alls)
            acc = (some & allowed) if some else allowed
        else:
            acc = some
        if acc:
            accepts[c] = frozenset(acc)
    return affords, accepts


# ------------------------------------------------------------------------------------
# reasoners


def java_available() -> bool:
    """Whether a Java runtime (needed by HermiT) is on the PATH."""
    return shutil.which("java") is not None


#: JVM flags for HermiT's one-shot process: the client compiler only and the serial collector finish a
#: classification of this TBox in 1.0-1.3 s instead of 1.6 s. ``$SDT_HERMIT_JVM_OPTIONS`` replaces them ("" for none)
HERMIT_JVM_OPTIONS = "-XX:TieredStopAtLevel=1 -XX:+UseSerialGC"
_JVM_LOCK = threading.Lock()


@contextlib.contextmanager
def _hermit_jvm_options() -> Iterator[str]:
    """Run owlready2's HermiT call inside the block with :data:`HERMIT_JVM_OPTIONS` added to ``JDK_JAVA_OPTIONS``.

    owlready2 has no setting for JVM flags; the flags reach the java launcher through the environment of
    that one subprocess (owlready2's keyword arguments for it), never through this process's environment.
    Yields the options in effect ("" when none could be given).
    """
    import owlready2.reasoning as reasoning

    opts = os.environ.get("SDT_HERMIT_JVM_OPTIONS", HERMIT_JVM_OPTIONS).strip()
    kargs = getattr(reasoning, "_subprocess_kargs", None)
    if not opts or not isinstance(kargs, dict):  # turned off, or an owlready2 without that hook
        yield ""
        return
    with _JVM_LOCK:  # one dict for the whole process: one HermiT call at a time sets it
        if "env" in kargs:  # somebody else's environment for owlready2's java: leave it alone
            yield ""
            return
        user = os.environ.get("JDK_JAVA_OPTIONS")
        kargs["env"] = {**os.environ, "JDK_JAVA_OPTIONS": f"{user} {opts}" if user else opts}
        try:
            yield opts
        finally:
            kargs.pop("env", None)


def _hermit(tbox: Graph) -> tuple[dict[URIRef, set[URIRef]], list[URIRef]]:
    """Classify with HermiT through owlready2; raise InconsistentOntologyError if inconsistent."""
    import owlready2

    with tempfile.TemporaryDirectory(prefix="sdt-hermit-") as tmp:
        path = Path(tmp) / "tbox.nt"
        merged = Graph()
        for t in tbox:
            if t[1] != OWL.imports:  # every module is already merged in; owlready2 would fetch imports online
                merged.add(t)
        merged.serialize(destination=str(path), format="nt", encoding="utf-8")
        world = owlready2.World()
        onto = world.get_ontology(path.as_uri()).load()
        try:
            with onto, _hermit_jvm_options():
                owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
        except owlready2.OwlReadyInconsistentOntologyError as exc:
            raise InconsistentOntologyError(f"HermiT: the ontology is inconsistent ({exc})") from exc
        unsat = [URIRef(c.iri) for c in world.inconsistent_classes() if hasattr(c, "iri")]
        sup: dict[URIRef, set[URIRef]] = {}
        for cls in world.classes():
            iri = URIRef(cls.iri)
            anc = {URIRef(a.iri) for a in cls.ancestors(include_self=True) if hasattr(a, "iri")}
            for eq in cls.equivalent_to:
                if hasattr(eq, "iri"):
                    anc.add(URIRef(eq.iri))
            sup[iri] = anc - _IGNORED
        return sup, unsat


def _owlrl(tbox: Graph) -> dict[URIRef, set[URIRef]]:
    """Pure-Python OWL-RL closure; named subClassOf pairs are read back from it."""
    import owlrl

    g = Graph()
    for t in tbox:
        g.add(t)
    owlrl.DeductiveClosure(owlrl.OWLRL_Semantics, axiomatic_triples=False, datatype_axioms=False).expand(g)
    classes = named_classes(tbox)
    sup: dict[URIRef, set[URIRef]] = {c: {c} for c in classes}
    for s, o in g.subject_objects(RDFS.subClassOf):
        if s in sup and isinstance(o, URIRef) and o not in _IGNORED:
            sup[s].add(o)
    for s in classes:  # OWL-RL marks unsatisfiable classes as ⊑ owl:Nothing
        if (s, RDFS.subClassOf, OWL.Nothing) in g and s != OWL.Nothing:
            raise InconsistentOntologyError(f"OWL-RL: class {s} is unsatisfiable")
    return sup


def classify(tbox: Graph, reasoner: str = "hermit") -> Closure:
    """Run a reasoner (no cache) and derive the closure; logs which path ran."""
    if reasoner not in REASONERS:
        raise SDTError(f"unknown reasoner {reasoner!r}: choose one of {', '.join(REASONERS)}")
    classes = named_classes(tbox)
    unsat: list[URIRef] = []
    used = reasoner
    if reasoner == "hermit" and not java_available():
        log.warning("Java not found: HermiT is unavailable, falling back to pure-Python OWL-RL (owlrl)")
        used = "owlrl"
    if used == "hermit":
        log.info("classifying the TBox with HermiT (owlready2)")
        sup, unsat = _hermit(tbox)
        told = _told_closure(tbox, classes)
        for c, s in told.items():  # classes HermiT did not list (e.g. only punned) keep their told supers
            sup.setdefault(c, set()).update(s)
    elif used == "owlrl":
        log.warning("classifying the TBox with OWL-RL (owlrl) plus structural completion; not a full DL reasoner")
        sup = _owlrl(tbox)
        for c, s in _told_closure(tbox, classes).items():
            sup.setdefault(c, set()).update(s)
    else:
        log.info("no reasoner: told class hierarchy plus structural completion")
        sup = _told_closure(tbox, classes)
    sup = structural_completion(tbox, _transitive({c: set(s) for c, s in sup.items()}))
    if unsat:
        raise InconsistentOntologyError(
            "unsatisfiable classes: " + ", ".join(sorted(str(u) for u in unsat))
        )
    affords, accepts = shortcuts(tbox, sup)
    return Closure(
        superclasses={c: frozenset(s) for c, s in sup.items()},
        affords=affords,
        accepts=accepts,
        reasoner=used,
        unsatisfiable=unsat,
    )


# ------------------------------------------------------------------------------------
# cache


def cache_dir() -> Path:
    """Where closures are cached: ``$SDT_CACHE_DIR`` or the user cache dir."""
    env = os.environ.get("SDT_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "sdt-planner"


#: cache files kept per kind (closure-*.json, tbox-*.nq): the newest by last use
CACHE_KEEP = 8


def _keep() -> int:
    try:
        return max(1, int(os.environ.get("SDT_CACHE_KEEP", CACHE_KEEP)))
    except ValueError:
        return CACHE_KEEP


def prune_cache(directory: Path | None = None, pattern: str = "closure-*.json", keep: int | None = None) -> list[Path]:
    """Delete all but the ``keep`` most recently used cache files matching ``pattern``; return the deleted."""
    directory = directory or cache_dir()
    keep = _keep() if keep is None else keep
    try:
        files = sorted(directory.glob(pattern), key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return []
    gone = []
    for old in files[keep:]:
        try:
            old.unlink()
            gone.append(old)
        except OSError:  # another process pruned it first, or a read-only cache
            pass
    return gone


def touch(path: Path) -> None:
    """Mark a cache file as just used (its mtime orders pruning)."""
    try:
        now = time.time()
        os.utime(path, (now, now))
    except OSError:
        pass


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so a concurrent reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def tbox_hash(tbox: Graph | bytes | str, reasoner: str) -> str:
    """Hash of the TBox content (file bytes, or a canonical N-Triples dump of a graph)."""
    h = hashlib.sha256(f"closure-v{CLOSURE_VERSION}|{reasoner}|".encode())
    if isinstance(tbox, Graph):
        from rdflib.compare import to_canonical_graph

        lines = sorted(to_canonical_graph(tbox).serialize(format="nt").splitlines())
        h.update("\n".join(lines).encode())
    else:
        h.update(tbox.encode() if isinstance(tbox, str) else tbox)
    return h.hexdigest()


def _save(path: Path, c: Closure) -> None:
    data = {
        "reasoner": c.reasoner,
        "superclasses": {str(k): sorted(str(x) for x in v) for k, v in c.superclasses.items()},
        "affords": {str(k): sorted(str(x) for x in v) for k, v in c.affords.items()},
        "accepts": {str(k): sorted(str(x) for x in v) for k, v in c.accepts.items()},
    }
    write_atomic(path, json.dumps(data, sort_keys=True).encode("utf-8"))
    prune_cache(path.parent, "closure-*.json")


def _load(path: Path) -> Closure | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    touch(path)

    def conv(d: dict[str, list[str]]) -> dict[URIRef, frozenset[URIRef]]:
        return {URIRef(k): frozenset(URIRef(x) for x in v) for k, v in d.items()}

    return Closure(
        superclasses=conv(data["superclasses"]),
        affords=conv(data["affords"]),
        accepts=conv(data["accepts"]),
        reasoner=data["reasoner"],
        from_cache=True,
    )


def effective_reasoner(reasoner: str) -> str:
    """``reasoner``, or ``"owlrl"`` where HermiT was asked for and Java is absent."""
    return "owlrl" if reasoner == "hermit" and not java_available() else reasoner


def cached_closure(content: Graph | bytes | str, reasoner: str) -> Closure | None:
    """The cached closure of a TBox (its content bytes, or the graph), or None; never reasons."""
    reasoner = effective_reasoner(reasoner)
    path = cache_dir() / f"closure-{tbox_hash(content, reasoner)}.json"
    cached = _load(path) if path.exists() else None
    if cached is not None:
        log.info("inferred closure loaded from cache %s (reasoner %s)", path, cached.reasoner)
    return cached


def compute_closure(
    tbox: Graph,
    reasoner: str = "hermit",
    *,
    use_cache: bool = True,
    content: bytes | str | None = None,
) -> Closure:
    """The inferred closure of ``tbox``, from the on-disk cache when the TBox is unchanged.

    ``content`` (e.g. the concatenated TBox files) is hashed instead of the graph when given,
    which avoids canonicalizing the graph.
    """
    if reasoner == "hermit" and not java_available():
        log.warning("Java not found: HermiT is unavailable, falling back to pure-Python OWL-RL (owlrl)")
        reasoner = "owlrl"
    if not use_cache:
        return classify(tbox, reasoner)
    key = tbox_hash(content if content is not None else tbox, reasoner)
    path = cache_dir() / f"closure-{key}.json"
    cached = cached_closure(content if content is not None else tbox, reasoner)
    if cached is not None:
        return cached
    closure = classify(tbox, reasoner)
    try:
        _save(path, closure)
    except OSError as exc:  # a read-only home must not break loading
        log.warning("cannot write the closure cache %s: %s", path, exc)
    return closure


def check_consistency(tbox: Graph, reasoner: str = "hermit") -> tuple[bool, str]:
    """Run the reasoner (no cache); return (consistent, message)."""
    try:
        c = classify(tbox, reasoner)
    except InconsistentOntologyError as exc:
        return False, str(exc)
    return True, f"consistent ({c.reasoner}; {len(c.superclasses)} named classes)"
