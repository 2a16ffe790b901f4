"""Bring an ontology edited in Protégé back into the Turtle source (``sdt onto import FILE``).

Protégé edits the generated ``ontology/sdt.owl`` (RDF/XML, one merged ontology). On import:

1. the file is read (RDF/XML; OWL/XML through owlready2; Turtle/N-Triples too);
2. it is compared with the merged export of the Turtle modules, statement by statement
   (a statement is a subject, a predicate and an object, with the object's blank-node
   tree such as a restriction or a list taken as one value);
3. unchanged statements stay where they are, removed ones leave their module, and new ones
   go to the module that already describes their subject (else ``new_module``);
4. the candidate modules are validated (SHACL shapes, reasoner consistency, and the action
   templates must still compile) in a scratch copy; a broken edit raises
   :class:`~sdt_kg.errors.EditRefused` and no file is touched;
5. changed modules are rewritten atomically in the stable sorted Turtle, and ``sdt.owl``
   is regenerated, so the Turtle diff holds exactly the edit.

Module headers (``owl:Ontology`` of each module and its ``owl:imports``) are not part of
the merged export and are kept as they are. Declarations Protégé adds on save
(``owl:NamedIndividual`` types, declarations of external annotation properties such as
``skos:altLabel``) are dropped when the source did not have them.
"""
from __future__ import annotations

import difflib
import logging
import shutil
import tempfile
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, XSD
from rdflib.term import Node

from .errors import EditRefused, InconsistentOntologyError, SDTError
from .namespaces import SDT
from .turtle import rdf_list_items, read_header, serialize_sorted, write_atomic

log = logging.getLogger("sdt_kg.protege")

__all__ = ["ImportReport", "import_ontology_file", "read_ontology_file", "register_cli"]

Triple = tuple[Node, Node, Node]
_DECLARATION_TYPES = {OWL.NamedIndividual, OWL.AnnotationProperty, OWL.ObjectProperty, OWL.DatatypeProperty}


@dataclass
class ImportReport:
    """What an import changed (or, with ``dry_run``, would change)."""

    changed: list[str] = field(default_factory=list)  # module file names
    added: int = 0  # statements
    removed: int = 0
    ignored: int = 0  # Protégé-only declarations dropped
    diff: str = ""  # unified diff of the Turtle files
    written: bool = False

    def text(self) -> str:
        if not self.changed:
            return "no change: the file says what the Turtle source says"
        verb = "updated" if self.written else "would update"
        extra = f"; ignored {self.ignored} declaration(s) Protégé adds on save" if self.ignored else ""
        return f"{verb} {', '.join(self.changed)}: +{self.added} / -{self.removed} statement(s){extra}"


# ---------------------------------------------------------------------------------- reading


def read_ontology_file(path: str | Path) -> Graph:
    """Parse a Protégé-saved file: RDF/XML, OWL/XML (via owlready2), Turtle or N-Triples."""
    p = Path(path)
    if not p.is_file():
        raise SDTError(f"no such file: {p}")
    head = p.read_bytes()[:4096].decode("utf-8", errors="replace")
    g = Graph()
    try:
        if "<Ontology" in head and "http://www.w3.org/2002/07/owl#" in head and "<rdf:RDF" not in head:
            return _plain_strings(_read_owlxml(p))
        if head.lstrip().startswith("<") or "<rdf:RDF" in head:
            g.parse(p, format="xml")
        elif p.suffix in (".nt", ".ntriples"):
            g.parse(p, format="nt")
        else:
            g.parse(p, format="turtle")
    except SDTError:
        raise
    except Exception as exc:  # parsers raise many types; one message naming the file
        raise SDTError(f"cannot read {p.name}: {exc}") from exc
    if len(g) == 0:
        raise SDTError(f"{p.name} holds no triples")
    return _plain_strings(g)


def _plain_strings(g: Graph) -> Graph:
    """``"x"^^xsd:string`` → ``"x"``: the same literal in RDF 1.1, which OWL tools write either way."""
    typed = [(s, p, o) for s, p, o in g if isinstance(o, Literal) and o.datatype == XSD.string]
    for s, p, o in typed:
        g.remove((s, p, o))
        g.add((s, p, Literal(str(o))))
    return g


def _read_owlxml(p: Path) -> Graph:
    """OWL/XML → rdflib graph through owlready2 (which reads OWL/XML and writes N-Triples)."""
    import io

    import owlready2

    import sys

    world = owlready2.World()
    hook, sys.excepthook = sys.excepthook, lambda *exc_info: None  # owlready2 prints the parse error's trace there
    try:
        onto = world.get_ontology(p.resolve().as_uri()).load()
        buf = io.BytesIO()
        onto.save(file=buf, format="ntriples")
    except Exception as exc:
        detail: object = exc.args[-1] if exc.args else exc
        while isinstance(detail, tuple) and detail:  # owlready2 nests the message: ('error', ('... line 2 ...',))
            detail = detail[-1]
        raise SDTError(f"cannot read OWL/XML file {p.name}: {detail}") from exc
    finally:
        sys.excepthook = hook
        world.close()
    g = Graph()
    g.parse(data=buf.getvalue().decode("utf-8"), format="nt")
    return g


# ---------------------------------------------------------------------------------- statements


def _list_items(g: Graph, node: Node) -> list[Node] | None:
    """Items of a well-formed RDF list at ``node`` (Protégé may type each cell rdf:List)."""
    return rdf_list_items(g, node, ignore_list_type=True)


def _key(g: Graph, node: Node, path: frozenset[Node] = frozenset()) -> str:
    """A content key of a term; a blank node's key is its (sorted) tree, so equal structures match.

    RDF lists are keyed as their item sequence (iteratively, so long unions are no problem).
    """
    if not isinstance(node, BNode):
        return node.n3()
    if node in path:  # a cycle through blank nodes cannot be keyed structurally
        return "_:cycle"
    inner = path | {node}
    items = _list_items(g, node)
    if items is not None:
        return "(" + " ".join(_key(g, i, inner) for i in items) + ")"
    parts = sorted(f"{p.n3()} {_key(g, o, inner)}" for p, o in g.predicate_objects(node))
    return "[" + " ; ".join(parts) + "]"


def _tree(g: Graph, node: Node, out: list[Triple], seen: set[Node]) -> None:
    """Every triple reachable from a blank node (iterative: lists can be long)."""
    stack = [node]
    while stack:
        n = stack.pop()
        if not isinstance(n, BNode) or n in seen:
            continue
        seen.add(n)
        for p, o in g.predicate_objects(n):
            out.append((n, p, o))
            stack.append(o)


def statements(g: Graph) -> dict[tuple[str, str, str], list[Triple]]:
    """The graph as statements: (subject, predicate, object key) → the triples that make it."""
    out: dict[tuple[str, str, str], list[Triple]] = {}
    referenced = {o for o in g.objects() if isinstance(o, BNode)}
    for s, p, o in g:
        if isinstance(s, BNode):
            continue
        triples: list[Triple] = [(s, p, o)]
        _tree(g, o, triples, set())
        out[(s.n3(), p.n3(), _key(g, o))] = triples
    for s in {s for s in g.subjects() if isinstance(s, BNode) and s not in referenced}:  # e.g. owl:AllDisjointClasses
        triples = []
        _tree(g, s, triples, set())
        out[("_", "_", _key(g, s))] = triples
    return out


def _is_header(g: Graph, s: Node, p: Node) -> bool:
    return p == OWL.imports or ((s, RDF.type, OWL.Ontology) in g and s != _top_iri())


def _top_iri() -> URIRef:
    from .owl_export import TOP_IRI

    return TOP_IRI


# ---------------------------------------------------------------------------------- import


def import_ontology_file(
    path: str | Path,
    ontology_dir: str | Path,
    *,
    new_module: str = "sdt-objects.ttl",
    reasoner: str = "hermit",
    dry_run: bool = False,
) -> ImportReport:
    """Import a Protégé-saved ontology into the Turtle modules of ``ontology_dir`` (see the module docstring).

    Raises :class:`~sdt_kg.errors.EditRefused` (files untouched) when the result fails
    SHACL, is inconsistent, or breaks an action template; :class:`~sdt_kg.errors.SDTError`
    when the file cannot be read.
    """
    from .owl_export import OWL_FILE, write_owl

    directory = Path(ontology_dir)
    files = sorted(directory.glob("*.ttl"))
    if not files:
        raise SDTError(f"no Turtle modules (*.ttl) in {directory}")
    incoming = read_ontology_file(path)
    texts = {f.name: f.read_text(encoding="utf-8") for f in files}
    modules = {name: Graph().parse(data=text, format="turtle") for name, text in texts.items()}
    if new_module not in modules:
        raise SDTError(f"new_module {new_module!r} is not a module of {directory}: {', '.join(sorted(modules))}")

    mod_stmts = {name: statements(g) for name, g in modules.items()}
    owner: dict[tuple[str, str, str], str] = {}
    subject_home: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for name, st in mod_stmts.items():
        for k in st:
            owner.setdefault(k, name)
            subject_home[k[0]][name] += 1
    header_keys = {k for name, st in mod_stmts.items() for k, ts in st.items()
                   if _is_header(modules[name], ts[0][0], ts[0][1])}
    inc = statements(incoming)
    inc = {k: v for k, v in inc.items() if not (k[1] == OWL.imports.n3())}  # the export never has imports
    src_subjects = {k[0] for k in owner}
    report = ImportReport()

    removed = [k for k in owner if k not in inc and k not in header_keys]
    added: list[tuple[tuple[str, str, str], list[Triple]]] = []
    for k, ts in inc.items():
        if k in owner:
            continue
        s, p, o = ts[0]
        if p == RDF.type and o in _DECLARATION_TYPES | {OWL.Class} and (
                k[0] in src_subjects and o == OWL.NamedIndividual or not str(s).startswith(str(SDT))):
            report.ignored += 1  # Protégé's save-time declarations, not an edit
            continue
        added.append((k, ts))

    new_graphs = {name: Graph() for name in modules}
    for name, g in modules.items():
        for prefix, ns in g.namespaces():
            new_graphs[name].bind(prefix, ns, override=False)
    drop = set(removed)
    for name, st in mod_stmts.items():
        for k, ts in st.items():
            if k not in drop:
                for t in ts:
                    new_graphs[name].add(t)
    touched = {owner[k] for k in removed}
    for k, ts in added:
        homes = subject_home.get(k[0])
        target = max(sorted(homes), key=lambda n: homes[n]) if homes else new_module  # where the subject lives most
        touched.add(target)
        for t in ts:
            new_graphs[target].add(t)
    report.added, report.removed = len(added), len(removed)

    new_texts = dict(texts)
    for name in touched:  # untouched modules keep their bytes, whatever their formatting
        new_texts[name] = serialize_sorted(new_graphs[name], header=read_header(texts[name]))
    report.changed = [n for n in sorted(modules) if new_texts[n] != texts[n]]
    report.diff = "".join(
        "".join(difflib.unified_diff(texts[n].splitlines(True), new_texts[n].splitlines(True), f"a/{n}", f"b/{n}"))
        for n in report.changed)
    if not report.changed:
        return report
    _validate_candidate(directory, {n: new_texts[n] for n in report.changed}, reasoner)
    if dry_run:
        return report
    for n in report.changed:
        write_atomic(directory / n, new_texts[n])
    if (directory / OWL_FILE).exists():
        write_owl(directory)  # keep the generated RDF/XML in step with the source
    report.written = True
    log.info("imported %s: %s", path, report.text())
    return report


def _validate_candidate(directory: Path, changed: dict[str, str], reasoner: str) -> None:
    """SHACL + consistency + action templates on a scratch copy holding the changed modules."""
    from .sdt import SDT
    from .validate import validate

    with tempfile.TemporaryDirectory(prefix="sdt-import-") as tmp:
        scratch = Path(tmp) / "ontology"
        shutil.copytree(directory, scratch, ignore=shutil.ignore_patterns("*.owl", "__pycache__"))
        for n, text in changed.items():
            (scratch / n).write_text(text, encoding="utf-8")
        try:
            report = validate(scratch, reasoner=reasoner)
        except SDTError as exc:
            raise EditRefused(f"import refused: {exc}") from exc
        if not report.conforms:
            raise EditRefused("import refused: the edited ontology does not validate", "\n".join(report.messages))
        try:
            SDT.load(reasoner=reasoner, ontology_dir=scratch)  # the action templates must still compile
        except (SDTError, InconsistentOntologyError) as exc:
            raise EditRefused(f"import refused: the SDT cannot load the edited ontology: {exc}") from exc


# ---------------------------------------------------------------------------------- CLI


def register_cli(onto_subparsers: object) -> None:
    """Add ``import`` to ``sdt onto`` (call from sdt_kg.cli with its ``onto`` subparsers)."""
    p = onto_subparsers.add_parser(  # type: ignore[attr-defined]
        "import", help="bring a Protégé-saved ontology (RDF/XML or OWL/XML) back into the Turtle source",
        description="Validate the file (SHACL + reasoner), refuse a broken edit, and rewrite only the Turtle "
                    "modules it changes, atomically, in the sorted form.")
    p.add_argument("file", type=Path, help="the .owl file Protégé saved")
    p.add_argument("--dir", type=Path, default=None, help="ontology folder to update (default: the packaged one)")
    p.add_argument("--new-module", default="sdt-objects.ttl", help="module for statements about new subjects")
    p.add_argument("--reasoner", default="hermit", choices=["hermit", "owlrl", "none"])
    p.add_argument("--dry-run", action="store_true", help="validate and print the diff; write nothing")
    p.set_defaults(func=_run_import)


def _run_import(args: object) -> int:
    import sys

    from .sdt import default_ontology_dir

    a = args
    try:
        report = import_ontology_file(a.file, a.dir or default_ontology_dir(), new_module=a.new_module,  # type: ignore[attr-defined]
                                      reasoner=a.reasoner, dry_run=a.dry_run)  # type: ignore[attr-defined]
    except EditRefused as exc:
        print(f"refused: {exc}", file=sys.stderr)
        return 1
    except SDTError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if a.dry_run:  # type: ignore[attr-defined]
        sys.stdout.write(report.diff)
    print(report.text(), file=sys.stderr)
    return 0

