"""Deterministic ("sorted") Turtle serialization and atomic file writes.

The ontology's Turtle files are the source of truth and are edited by people and
by :mod:`sdt_kg` edits; a stable serialization keeps their diffs readable.
:func:`serialize_sorted` writes

* ``@prefix`` lines sorted by prefix (only prefixes that are used),
* ``owl:Ontology`` headers first, then every other subject sorted by its text,
* ``a`` first, then predicates sorted by their text, then objects sorted,
* blank nodes that are used exactly once as an object inline (``[ ... ]``) and
  well-formed RDF lists as ``( ... )``, both in a canonical order,

so that ``serialize_sorted(parse(serialize_sorted(g))) == serialize_sorted(g)``.

>>> from rdflib import Graph
>>> g = Graph().parse(data="<urn:b> <urn:p> 1 . <urn:a> <urn:p> 'x' .", format="turtle")
>>> print(serialize_sorted(g), end="")
<urn:a> <urn:p> "x" .
<BLANKLINE>
<urn:b> <urn:p> 1 .
"""
from __future__ import annotations

import os
import re
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Callable, Iterable

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.term import Node
from rdflib.compare import to_canonical_graph
from rdflib.namespace import OWL, RDF, XSD

__all__ = ["serialize_sorted", "write_atomic", "read_header", "normalize_file", "DEFAULT_PREFIXES"]

# Prefixes offered to every file; only those actually used are written.
DEFAULT_PREFIXES: dict[str, str] = {
    "dcterms": "http://purl.org/dc/terms/",
    "owl": str(OWL),
    "rdf": str(RDF),
    "rdfs": "http://www.w3.org/2000/01/rdf-schema#",
    "sdt": "https://w3id.org/sdt-planner/ontology#",
    "sh": "http://www.w3.org/ns/shacl#",
    "skos": "http://www.w3.org/2004/02/skos/core#",
    "xsd": str(XSD),
}

# Conservative PN_LOCAL subset: anything else is written as a full <IRI>.
_LOCAL_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_INT_RE = re.compile(r"^[+-]?[0-9]+$")
_LINE_LIMIT = 100  # inline blank nodes longer than this are broken over lines
_INDENT = "    "


def rdf_list_items(
    g: Graph, head: Node, cell_ok: Callable[[Node], bool] | None = None, ignore_list_type: bool = False
) -> list[Node] | None:
    """Items of a well-formed RDF list at ``head`` (each cell only rdf:first/rdf:rest), else None.

    ``cell_ok`` can refuse a cell; ``ignore_list_type`` tolerates the ``rdf:type rdf:List`` that some
    tools (Protégé) add to each cell.

    >>> from rdflib.collection import Collection
    >>> g = Graph(); head = BNode(); _ = Collection(g, head, [Literal(1), Literal(2)])
    >>> [int(x) for x in rdf_list_items(g, head)]
    [1, 2]
    """
    items: list[Node] = []
    node, seen = head, set()
    while node != RDF.nil:
        if not isinstance(node, BNode) or node in seen or (cell_ok is not None and not cell_ok(node)):
            return None
        seen.add(node)
        po = [(p, o) for p, o in g.predicate_objects(node) if not (ignore_list_type and p == RDF.type and o == RDF.List)]
        firsts = [o for p, o in po if p == RDF.first]
        rests = [o for p, o in po if p == RDF.rest]
        if len(po) != 2 or len(firsts) != 1 or len(rests) != 1:
            return None
        items.append(firsts[0])
        node = rests[0]
    return items


class _Writer:
    """Renders one graph; holds the prefix table and the inlining decisions."""

    def __init__(self, graph: Graph, prefixes: dict[str, str]) -> None:
        self.g = graph
        # Longest namespace first so that nested namespaces pick the most specific prefix.
        self.ns = sorted(((ns, p) for p, ns in prefixes.items()), key=lambda t: -len(t[0]))
        self.used: set[str] = set()
        refs: dict[BNode, int] = defaultdict(int)
        for _, _, o in graph:
            if isinstance(o, BNode):
                refs[o] += 1
        self.inline: set[BNode] = {b for b, n in refs.items() if n == 1}
        # Blank subjects never used as objects (e.g. owl:AllDisjointClasses) are written as `[ ... ] .`.
        self.orphans: set[BNode] = {s for s in graph.subjects() if isinstance(s, BNode) and refs.get(s, 0) == 0}
        self.lists: dict[BNode, list] = {}
        for b in list(self.inline):
            items = self._as_list(b)
            if items is not None:
                self.lists[b] = items
        self._guard: set[BNode] = set()

    def _as_list(self, head: BNode) -> list | None:
        """Items of a well-formed RDF list starting at ``head`` whose cells are all inlined, else None."""
        return rdf_list_items(self.g, head, cell_ok=lambda n: n == head or n in self.inline)

    def is_list_cell(self, node: BNode) -> bool:
        """True for the non-head cells of an inlined list (never written on their own)."""
        return any(p == RDF.rest for p, _ in self.g.subject_predicates(node))

    # ----- terms -------------------------------------------------------------
    def iri(self, u: URIRef, predicate: bool = False) -> str:
        if predicate and u == RDF.type:
            return "a"
        s = str(u)
        for ns, p in self.ns:
            if s.startswith(ns) and _LOCAL_RE.match(s[len(ns):]):
                self.used.add(p)
                return f"{p}:{s[len(ns):]}"
        return "<" + s.replace(">", "%3E") + ">"

    def literal(self, lit: Literal) -> str:
        lex = str(lit)
        dt = lit.datatype
        if dt == XSD.boolean and lex in ("true", "false"):
            return lex
        if dt == XSD.integer and _INT_RE.match(lex):
            return lex
        esc = lex.replace("\\", "\\\\").replace('"', '\\"')
        if "\n" in lex:
            body = '"""' + esc.replace("\r", "\\r") + '"""'
        else:
            body = '"' + esc.replace("\n", "\\n").replace("\r", "\\r").replace("\t", "\\t") + '"'
        if lit.language:
            return f"{body}@{lit.language}"
        if dt is not None and dt != XSD.string:
            return f"{body}^^{self.iri(dt)}"
        return body

    def term(self, t, depth: int) -> str:
        if isinstance(t, URIRef):
            return self.iri(t)
        if isinstance(t, Literal):
            return self.literal(t)
        if isinstance(t, BNode):
            if t in self.lists:
                items = [self.term(i, depth + 1) for i in self.lists[t]]
                flat = "( " + " ".join(items) + " )" if items else "()"
                if len(flat) <= _LINE_LIMIT and "\n" not in flat:
                    return flat
                pad = _INDENT * (depth + 1)
                return "(\n" + "\n".join(pad + i for i in items) + "\n" + _INDENT * depth + ")"
            if t in self.inline:
                return self.bnode_inline(t, depth)
            return f"_:{t}"
        raise TypeError(f"cannot serialize term {t!r}")

    def bnode_inline(self, b: BNode, depth: int) -> str:
        if b in self._guard:  # a cycle through inlined nodes cannot be written inline
            raise ValueError(f"blank-node cycle at {b}")
        self._guard.add(b)
        try:
            pairs = self.pred_objs(b, depth + 1)
        finally:
            self._guard.discard(b)
        if not pairs:
            return "[]"
        flat = "[ " + " ; ".join(f"{p} {', '.join(os_)}" for p, os_ in pairs) + " ]"
        if len(flat) <= _LINE_LIMIT and "\n" not in flat:
            return flat
        pad = _INDENT * (depth + 1)
        lines = [f"{pad}{p} " + f",\n{pad}{_INDENT}".join(os_) for p, os_ in pairs]
        return "[\n" + " ;\n".join(lines) + "\n" + _INDENT * depth + "]"

    def pred_objs(self, s, depth: int) -> list[tuple[str, list[str]]]:
        by_pred: dict[str, list[str]] = defaultdict(list)
        for p, o in self.g.predicate_objects(s):
            by_pred[self.iri(p, predicate=True)].append(self.term(o, depth))
        keys = sorted(by_pred, key=lambda k: ("" if k == "a" else "1" + k))
        return [(k, sorted(set(by_pred[k]))) for k in keys]

    def subject_block(self, s) -> str:
        if s in self.orphans:
            return self.bnode_inline(s, 0) + " ."
        head = self.term(s, 0) if not isinstance(s, BNode) else f"_:{s}"
        pairs = self.pred_objs(s, 1)
        one_line = f"{head} " + " ; ".join(f"{p} {', '.join(o)}" for p, o in pairs) + " ."
        if len(pairs) == 1 and len(pairs[0][1]) == 1 and "\n" not in one_line and len(one_line) <= _LINE_LIMIT:
            return one_line
        lines = [f"{_INDENT}{p} " + f",\n{_INDENT * 2}".join(o) for p, o in pairs]
        return f"{head}\n" + " ;\n".join(lines) + " ."


def serialize_sorted(
    graph: Graph,
    header: str | None = None,
    prefixes: dict[str, str] | None = None,
) -> str:
    """Serialize ``graph`` as deterministic Turtle (see module docstring).

    ``header`` is written first as ``# `` comment lines (without the ``# `` in the
    argument). ``prefixes`` (prefix → namespace) extends :data:`DEFAULT_PREFIXES`
    and the graph's own bindings; only prefixes that occur are emitted.
    """
    pmap = dict(DEFAULT_PREFIXES)
    for p, ns in graph.namespaces():
        if p and p not in pmap and str(ns) not in pmap.values():
            pmap[p] = str(ns)
    pmap.update(prefixes or {})
    w = _Writer(graph, pmap)
    # Blank nodes that cannot be inlined get content-derived labels so the output is still stable.
    if any(isinstance(s, BNode) and s not in w.inline and s not in w.orphans for s in graph.subjects()):
        graph = to_canonical_graph(graph)
        w = _Writer(graph, pmap)
    subjects = {s for s in graph.subjects() if not (isinstance(s, BNode) and s in w.inline)}
    ontologies = {s for s in subjects if (s, RDF.type, OWL.Ontology) in graph}
    blocks = [w.subject_block(s) for s in sorted(ontologies, key=str)]
    named = sorted((w.term(s, 0) if not isinstance(s, BNode) else f"_:{s}", s)
                   for s in subjects - ontologies - w.orphans)
    blocks += [w.subject_block(s) for _, s in named]
    blocks += sorted(w.subject_block(s) for s in w.orphans)  # anonymous blocks last, by their text
    out: list[str] = []
    if header:
        out += [("# " + line).rstrip() for line in header.strip("\n").splitlines()]
        out.append("")
    prefix_lines = [f"@prefix {p}: <{pmap[p]}> ." for p in sorted(w.used)]
    if prefix_lines:
        out += prefix_lines + [""]
    out.append("\n\n".join(blocks))
    return "\n".join(out).rstrip("\n") + "\n"


def read_header(text: str) -> str | None:
    """The leading ``#`` comment block of a Turtle text, without the ``# `` markers."""
    lines: list[str] = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line[2:] if line.startswith("# ") else line[1:])
    return "\n".join(lines) if lines else None


def write_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: temp file in the same dir, fsync, os.replace.

    A crash leaves either the old or the new file, never a truncated one.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        # mkstemp creates 0600; keep the old file's mode, else the usual umask-derived one.
        if target.exists():
            mode = target.stat().st_mode & 0o7777
        else:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:  # make the rename itself durable where the platform allows it
        dfd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def normalize_file(path: str | os.PathLike[str]) -> bool:
    """Re-serialize a Turtle file in place with :func:`serialize_sorted`, keeping its header.

    Returns True when the file changed.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    g = Graph()
    g.parse(data=text, format="turtle")
    new = serialize_sorted(g, header=read_header(text))
    if new == text:
        return False
    write_atomic(p, new)
    return True


def normalize_files(paths: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Normalize several files; return those that changed."""
    return [Path(p) for p in paths if normalize_file(p)]


if __name__ == "__main__":  # python -m sdt_kg.turtle FILE.ttl ...: normalize in place
    import sys

    changed = normalize_files(sys.argv[1:])
    for c in changed:
        print(f"normalized {c}")
