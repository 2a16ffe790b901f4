"""Bring an ontology edited in Protégé back into the Turtle source (``sdt onto import FILE``).

Protégé edits the generated ``ontology/sdt.owl`` (RDF/XML, one merged ontology). On import:

1. the file is read: RDF/XML, OWL/XML (through owlready2), Turtle or N-Triples, the format
   decided by the content and checked against the extension; its size, its XML entity
   expansion and the time spent parsing are bounded (:data:`MAX_BYTES`,
   :data:`MAX_ENTITY_EXPANSION`, :data:`PARSE_TIMEOUT_S`);
2. under the ontology's edit lock, it is compared with the Turtle it was exported from,
   statement by statement (a statement is a subject, a predicate and an object, with the
   object's blank-node tree such as a restriction or a list taken as one value). The file
   names that Turtle by its digest (``sdt:sourceTurtleDigest``); when the Turtle has changed
   since (another edit, a hand edit), the import is a three-way merge: only what the file
   changed relative to its base is applied on top of the current Turtle, so an edit the file
   does not contain is never reverted, and a statement both sides changed is refused, named;
3. unchanged statements stay where they are, removed ones leave their module, and new ones
   go to the module that already describes their subject (else ``new_module``);
4. the candidate modules are validated (SHACL shapes, reasoner consistency plus the
   structural check, and the action templates must still compile) in a scratch copy; a
   broken edit raises :class:`~sdt_kg.errors.EditRefused` and no file is touched;
5. the changed modules (stable sorted Turtle) and the regenerated ``sdt.owl`` are written in
   one transaction (:mod:`sdt_kg.transaction`), so the Turtle diff holds exactly the edit
   and an interrupted import leaves all old or all new files.

Module headers (``owl:Ontology`` of each module and its ``owl:imports``) are not part of
the merged export and are kept as they are. Declarations Protégé adds on save
(``owl:NamedIndividual`` types, declarations of external annotation properties such as
``skos:altLabel``) are dropped when the source did not have them.
"""
from __future__ import annotations

import contextlib
import difflib
import logging
import os
import re
import shutil
import signal
import tempfile
import threading
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, XSD
from rdflib.term import Node

from .errors import EditRefused, InconsistentOntologyError, SDTError
from .namespaces import SDT
from .transaction import EditConflict, commit, edit_dir, edit_lock, load_base, module_texts, texts_digest
from .turtle import rdf_list_items, read_header, serialize_sorted

log = logging.getLogger("sdt_kg.protege")

__all__ = ["ImportReport", "ImportPlan", "import_ontology_file", "plan_import", "apply_plan", "read_ontology_file",
           "detect_format", "register_cli", "MAX_BYTES", "MAX_ENTITY_EXPANSION", "PARSE_TIMEOUT_S"]

Triple = tuple[Node, Node, Node]
Key = tuple[str, str, str]
_DECLARATION_TYPES = {OWL.NamedIndividual, OWL.AnnotationProperty, OWL.ObjectProperty, OWL.DatatypeProperty}

#: largest file read (bytes); the merged export is under 1 MB
MAX_BYTES = int(os.environ.get("SDT_IMPORT_MAX_BYTES", 64 * 1024 * 1024))
#: most characters XML entity references may expand to, in total
MAX_ENTITY_EXPANSION = 4 * 1024 * 1024
#: longest a parse may take (seconds; enforced in the main thread)
PARSE_TIMEOUT_S = float(os.environ.get("SDT_IMPORT_TIMEOUT_S", 120))


@dataclass
class ImportReport:
    """What an import changed (or, with ``dry_run``, would change)."""

    changed: list[str] = field(default_factory=list)  # module file names
    added: int = 0  # statements
    removed: int = 0
    ignored: int = 0  # Protégé-only declarations dropped
    diff: str = ""  # unified diff of the Turtle files
    written: bool = False
    merged: bool = False  # the file was stale: merged three-way against the Turtle it came from
    paths: list[Path] = field(default_factory=list)  # absolute paths written (modules and sdt.owl)

    def text(self) -> str:
        if not self.changed:
            return "no change: the file says what the Turtle source says"
        verb = "updated" if self.written else "would update"
        extra = f"; ignored {self.ignored} declaration(s) Protégé adds on save" if self.ignored else ""
        merged = "; merged on top of edits made since the file was exported" if self.merged else ""
        where = ("\n" + "\n".join(f"  wrote {p}" for p in self.paths)) if self.paths else ""
        return f"{verb} {', '.join(self.changed)}: +{self.added} / -{self.removed} statement(s){extra}{merged}{where}"


# ---------------------------------------------------------------------------------- reading

_XML_START = re.compile(r"<[A-Za-z_][\w.-]*(?::[A-Za-z_][\w.-]*)?[\s/>]")
_NT_START = re.compile(r"(<[^<>\s]*>|_:\S+)\s+<[^<>\s]*>\s")
_EXT = {".nt": "nt", ".ntriples": "nt", ".ttl": "turtle", ".turtle": "turtle", ".owx": "owlxml",
        ".rdf": "xml", ".xml": "xml"}


def detect_format(name: str, data: bytes) -> str:
    """``"xml"``, ``"owlxml"``, ``"nt"`` or ``"turtle"``, from the content, checked against the extension.

    >>> detect_format("a.nt", b"<urn:a> <urn:b> <urn:c> .")
    'nt'
    >>> detect_format("a.owl", b'<?xml version="1.0"?><rdf:RDF/>')
    'xml'
    """
    head = data[:8192].decode("utf-8", errors="replace").lstrip("\ufeff \t\r\n")
    first = next((ln.strip() for ln in head.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")
    is_xml = head.startswith(("<?xml", "<!DOCTYPE", "<!--", "<rdf:RDF", "<Ontology")) or (
        bool(_XML_START.match(head)) and not _NT_START.match(first))
    if is_xml:
        found = "owlxml" if "<Ontology" in head and "<rdf:RDF" not in head else "xml"
    elif re.match(r"(Prefix|Ontology)\(", first):
        raise SDTError(f"{name} is in OWL functional syntax, which is not read; save it as RDF/XML")
    else:
        found = "nt" if _NT_START.match(first) and "@prefix" not in head and "PREFIX" not in head else "turtle"
    expected = _EXT.get(Path(name).suffix.lower())
    if expected is None:
        return found
    if (expected in ("xml", "owlxml")) != (found in ("xml", "owlxml")):
        say = {"xml": "RDF/XML", "owlxml": "OWL/XML", "nt": "N-Triples", "turtle": "Turtle"}
        raise SDTError(f"{name}: the name says {say[expected]} but the content is {say[found]}; "
                       "rename the file to match what it holds")
    return "turtle" if expected == "nt" and found == "turtle" else expected if expected != "xml" else found


_DOCTYPE = re.compile(rb"<!DOCTYPE[^\[>]*\[(.*?)\]\s*>", re.S)
_ENTITY = re.compile(rb"<!ENTITY\s+(%\s+)?([^\s%\"']+)\s+(?:\"([^\"]*)\"|'([^']*)'|(SYSTEM|PUBLIC)\b)\s*[^>]*>", re.S)


def _check_entities(data: bytes, name: str, limit: int = MAX_ENTITY_EXPANSION) -> None:
    """Refuse XML whose entities could blow up: nested, parameter or external ones, or too much expansion."""
    if b"<!ENTITY" not in data:
        return
    subset = _DOCTYPE.search(data)
    declared = subset.group(1) if subset else b""
    if data.count(b"<!ENTITY") != declared.count(b"<!ENTITY"):
        raise SDTError(f"{name}: entity declarations outside the DOCTYPE's internal subset are not read")
    entities = list(_ENTITY.finditer(declared))
    if len(entities) != declared.count(b"<!ENTITY"):
        raise SDTError(f"{name}: an entity declaration could not be read; only simple internal entities are allowed")
    total = 0
    for m in entities:
        ent = m.group(2).decode(errors="replace")
        value = m.group(3) if m.group(3) is not None else m.group(4)
        if m.group(1) or m.group(5):
            raise SDTError(f"{name}: parameter and external entities are refused (entity {ent!r})")
        if b"&" in value or b"%" in value:
            raise SDTError(f"{name}: entity {ent!r} refers to other entities; nested entity expansion "
                           "(a 'billion laughs' file) is refused")
        total += len(value) * data.count(b"&" + m.group(2) + b";")
    if total > limit:
        raise SDTError(f"{name}: its entities expand to {total:,} characters, over the limit of {limit:,}")


class _ParseTimeout(Exception):
    pass


@contextlib.contextmanager
def _deadline(seconds: float, name: str) -> Iterator[None]:
    """Raise SDTError when the block runs longer than ``seconds`` (main thread only: it uses SIGALRM)."""
    if seconds <= 0 or threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def expired(signum: int, frame: object) -> None:
        raise _ParseTimeout()

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    except _ParseTimeout:
        raise SDTError(f"reading {name} took longer than {seconds:g} s; refusing it "
                       "(set SDT_IMPORT_TIMEOUT_S for a larger file)") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def read_ontology_file(path: str | Path, *, max_bytes: int | None = None, timeout_s: float | None = None) -> Graph:
    """Parse a Protégé-saved file (RDF/XML, OWL/XML via owlready2, Turtle or N-Triples), bounded in size and time."""
    p = Path(path)
    if not p.is_file():
        raise SDTError(f"no such file: {p}")
    limit = MAX_BYTES if max_bytes is None else max_bytes
    size = p.stat().st_size
    if size > limit:
        raise SDTError(f"{p.name} is {size:,} bytes, over the import limit of {limit:,} (SDT_IMPORT_MAX_BYTES)")
    data = p.read_bytes()
    fmt = detect_format(p.name, data)
    if fmt in ("xml", "owlxml"):
        _check_entities(data, p.name)
    g = Graph()
    try:
        with _deadline(PARSE_TIMEOUT_S if timeout_s is None else timeout_s, p.name):
            if fmt == "owlxml":
                return _plain_strings(_read_owlxml(p))
            g.parse(data=data, format=fmt, publicID=p.resolve().as_uri())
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


@dataclass
class ImportPlan:
    """A validated import, ready to be written: the new module texts and the Turtle digest they apply to."""

    directory: Path
    source: Path
    incoming: Graph
    new_module: str
    reasoner: str
    based_on: str  # digest of the Turtle the plan was computed on
    new_texts: dict[str, str]  # changed modules only
    report: ImportReport
    owl_text: str | None = None  # sdt.owl of the result, generated once at planning


def _show(k: Key) -> str:
    """A statement key in words, with the usual prefixes."""
    text = " ".join(k)
    for prefix, ns in (("sdt:", str(SDT)), ("rdfs:", "http://www.w3.org/2000/01/rdf-schema#"),
                       ("owl:", str(OWL)), ("rdf:", str(RDF)), ("skos:", "http://www.w3.org/2004/02/skos/core#"),
                       ("xsd:", str(XSD))):
        text = re.sub("<" + re.escape(ns) + r"([^>\s]*)>", prefix + r"\1", text)
    return text


def _module_statements(texts: dict[str, str]) -> tuple[dict[str, Graph], dict[str, dict[Key, list[Triple]]], set[Key]]:
    modules = {name: Graph().parse(data=text, format="turtle") for name, text in texts.items()}
    stmts = {name: statements(g) for name, g in modules.items()}
    headers = {k for name, st in stmts.items() for k, ts in st.items() if _is_header(modules[name], ts[0][0], ts[0][1])}
    return modules, stmts, headers


def plan_import(incoming: Graph, ontology_dir: str | Path, *, source: str | Path = "(graph)",
                new_module: str = "sdt-objects.ttl", reasoner: str = "hermit") -> ImportPlan:
    """Compare ``incoming`` with the Turtle of ``ontology_dir`` (three-way when it is stale) and validate the result.

    Call it under :func:`sdt_kg.transaction.edit_lock` so the Turtle cannot change before :func:`apply_plan`.
    """
    from .owl_export import SOURCE_DIGEST, source_digest_of

    directory = Path(ontology_dir)
    texts = module_texts(directory)
    if not texts:
        raise SDTError(f"no Turtle modules (*.ttl) in {directory}")
    digest = texts_digest(texts)
    modules, mod_stmts, header_keys = _module_statements(texts)
    if new_module not in modules:
        raise SDTError(f"new_module {new_module!r} is not a module of {directory}: {', '.join(sorted(modules))}")
    owner: dict[Key, str] = {}
    subject_home: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for name, st in mod_stmts.items():
        for k in st:
            owner.setdefault(k, name)
            subject_home[k[0]][name] += 1
    inc = {k: v for k, v in statements(incoming).items()
           if k[1] not in (OWL.imports.n3(), SOURCE_DIGEST.n3()) and k[0] != SOURCE_DIGEST.n3()}
    report = ImportReport()

    # the base: the Turtle the file was exported from (the current one unless the file is stale)
    made_from = source_digest_of(incoming)
    base_keys: set[Key] = set(owner) - header_keys
    stale_without_base = False
    if made_from is not None and made_from != digest:
        base_texts = load_base(directory, made_from)
        if base_texts is None:
            stale_without_base = True
        else:
            _, base_stmts, base_headers = _module_statements(base_texts)
            base_keys = {k for st in base_stmts.values() for k in st} - base_headers
            report.merged = True
    elif made_from is None:
        log.warning("%s names no source digest: compared with the current Turtle (two-way)", source)
    src_subjects = {k[0] for k in owner} | {k[0] for k in base_keys}

    user_added: list[tuple[Key, list[Triple]]] = []
    for k, ts in inc.items():
        if k in base_keys or k in owner and not report.merged:
            continue
        s, p, o = ts[0]
        if p == RDF.type and o in _DECLARATION_TYPES | {OWL.Class} and (
                k[0] in src_subjects and o == OWL.NamedIndividual or not str(s).startswith(str(SDT))):
            report.ignored += 1  # Protégé's save-time declarations, not an edit
            continue
        user_added.append((k, ts))
    user_removed = [k for k in base_keys if k not in inc]
    if stale_without_base:  # cannot tell the file's deletions from edits made since it was exported
        reverted = sorted(k for k in user_removed if k in owner)
        if reverted:
            raise EditConflict(
                f"import refused: {Path(source).name} was exported from Turtle {made_from[:12]}, the Turtle is now "
                f"{digest[:12]}, and that base is not kept, so its {len(reverted)} missing statement(s) may be edits "
                "made since; importing would revert them. Export sdt.owl again, redo the edit, and import that",
                [_show(k) for k in reverted[:20]] + ([f"... and {len(reverted) - 20} more"] if len(reverted) > 20 else []))
    if report.merged:
        _refuse_conflicts(set(base_keys), set(owner) - header_keys, {k for k, _ in user_added}, set(user_removed))
    removed = [k for k in user_removed if k in owner and k not in header_keys]
    added = [(k, ts) for k, ts in user_added if k not in owner]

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
    changed = {n: new_texts[n] for n in report.changed}
    owl_text = None
    if changed:
        _validate_candidate(directory, changed, reasoner)
        from .owl_export import owl_document

        owl_text = owl_document(new_texts)
    return ImportPlan(directory, Path(source), incoming, new_module, reasoner, digest, changed, report, owl_text)


def _refuse_conflicts(base: set[Key], current: set[Key], user_added: set[Key], user_removed: set[Key]) -> None:
    """Refuse when the file and the edits made since it was exported changed the same (subject, predicate) differently.

    Additions on both sides merge; a removal or replacement on either side that meets any change on the other
    is a conflict, since applying one would silently undo the other.
    """
    def by_sp(keys: set[Key]) -> dict[tuple[str, str], set[Key]]:
        out: dict[tuple[str, str], set[Key]] = defaultdict(set)
        for k in keys:
            out[k[:2]].add(k)
        return out

    theirs_add, theirs_del = by_sp(current - base), by_sp(base - current)
    mine_add, mine_del = by_sp(user_added), by_sp(user_removed)
    lines = []
    for sp in sorted(set(mine_add) | set(mine_del)):
        if sp not in theirs_add and sp not in theirs_del:
            continue
        if not (mine_del.get(sp) or theirs_del.get(sp)):
            continue  # both only add: keep both
        if mine_add.get(sp, set()) == theirs_add.get(sp, set()) and mine_del.get(sp, set()) == theirs_del.get(sp, set()):
            continue  # the same change made twice
        for k in sorted(mine_del.get(sp, ())):
            lines.append(f"this file removes   {_show(k)}")
        for k in sorted(mine_add.get(sp, ())):
            lines.append(f"this file adds      {_show(k)}")
        for k in sorted(theirs_del.get(sp, ())):
            lines.append(f"since export, removed {_show(k)}")
        for k in sorted(theirs_add.get(sp, ())):
            lines.append(f"since export, added   {_show(k)}")
    if lines:
        raise EditConflict("import refused: the file and an edit made since it was exported change the same "
                           "statements; resolve them in a fresh export", lines)


def apply_plan(plan: ImportPlan) -> ImportReport:
    """Write a planned import as one transaction; if the Turtle changed since the plan, plan again on top of it."""
    with edit_lock(plan.directory):
        if texts_digest(module_texts(plan.directory)) != plan.based_on:  # another editor was first
            plan = plan_import(plan.incoming, plan.directory, source=plan.source, new_module=plan.new_module,
                               reasoner=plan.reasoner)
        report = plan.report
        if not plan.new_texts:
            return report
        result = commit(plan.directory, plan.new_texts, what=f"import {plan.source.name}", owl_text=plan.owl_text)
    report.written = True
    report.paths = result.paths()
    log.info("imported %s: %s", plan.source, report.text())
    return report


def import_ontology_file(
    path: str | Path,
    ontology_dir: str | Path | None = None,
    *,
    new_module: str = "sdt-objects.ttl",
    reasoner: str = "hermit",
    dry_run: bool = False,
) -> ImportReport:
    """Import a Protégé-saved ontology into the Turtle modules of ``ontology_dir`` (see the module docstring).

    ``ontology_dir`` None means the checkout's ``ontology/``; an installed copy is refused
    (:class:`~sdt_kg.transaction.InstalledCopyError`). Raises :class:`~sdt_kg.errors.EditRefused`
    (files untouched) when the result fails SHACL, is inconsistent, breaks an action template or
    conflicts with an edit made since the file was exported (:class:`~sdt_kg.transaction.EditConflict`);
    :class:`~sdt_kg.errors.SDTError` when the file cannot be read.
    """
    directory = edit_dir(ontology_dir)
    incoming = read_ontology_file(path)
    with edit_lock(directory):  # read, validate and write with no other editor in between
        plan = plan_import(incoming, directory, source=path, new_module=new_module, reasoner=reasoner)
        if dry_run or not plan.new_texts:
            return plan.report
        return apply_plan(plan)


def _validate_candidate(directory: Path, changed: dict[str, str], reasoner: str) -> None:
    """SHACL + consistency + action templates on a scratch copy holding the changed modules."""
    from .sdt import SDT
    from .transaction import EDIT_DIR
    from .validate import validate

    with tempfile.TemporaryDirectory(prefix="sdt-import-") as tmp:
        scratch = Path(tmp) / "ontology"
        shutil.copytree(directory, scratch, ignore=shutil.ignore_patterns("*.owl", "__pycache__", EDIT_DIR))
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
                    "modules it changes, with sdt.owl, in one transaction. Writes to the checkout's ontology/ "
                    "(run it from your clone after `pip install -e .`) or to --dir.")
    p.add_argument("file", type=Path, help="the .owl file Protégé saved")
    p.add_argument("--dir", type=Path, default=None,
                   help="ontology folder to update (default: the ontology/ of the checkout you are in)")
    p.add_argument("--new-module", default="sdt-objects.ttl", help="module for statements about new subjects")
    p.add_argument("--reasoner", default="hermit", choices=["hermit", "owlrl", "none"],
                   help="consistency check; 'none' still runs the structural check (disjoint classes, owl:Nothing)")
    p.add_argument("--dry-run", action="store_true", help="validate and print the diff; write nothing")
    p.set_defaults(func=_run_import)


def _run_import(args: object) -> int:
    import sys

    a = args
    try:
        directory = edit_dir(a.dir)  # type: ignore[attr-defined]
        report = import_ontology_file(a.file, directory, new_module=a.new_module,  # type: ignore[attr-defined]
                                      reasoner=a.reasoner, dry_run=a.dry_run)  # type: ignore[attr-defined]
    except EditRefused as exc:
        print(f"refused: {exc}", file=sys.stderr)
        return 1
    except SDTError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if a.dry_run:  # type: ignore[attr-defined]
        sys.stdout.write(report.diff)
        print(f"(dry run on {directory})", file=sys.stderr)
    print(report.text(), file=sys.stderr)
    return 0
