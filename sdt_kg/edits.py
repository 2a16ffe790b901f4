"""Protégé-style ontology edits through the API, validated before they are saved.

Every edit is checked, in order, by (1) name checks with close matches, (2) the SHACL
shapes of ``<ontology dir>/shapes/*.ttl`` (pyshacl) and (3) the reasoner's
consistency and satisfiability check (with ``reasoner="none"`` the structural check of
:func:`sdt_kg.validate.structural_inconsistencies` still runs). Only then is the affected
Turtle module rewritten in the stable sorted form and ``sdt.owl`` regenerated, both in one
transaction (:mod:`sdt_kg.transaction`); a refused edit raises
:class:`~sdt_kg.errors.EditRefused` and leaves every file byte-identical.

Each edit holds the ontology's edit lock from reading the files to writing them, so two
editors take turns: the second reads what the first wrote and applies on top of it, or is
refused (e.g. "class sdt:Thermos already exists"). An installed (site-packages) copy is
refused with :class:`~sdt_kg.transaction.InstalledCopyError`: edit a checkout (``pip
install -e .``) or a folder of your own.

Edit a *copy* of the ontology (``shutil.copytree(ONTOLOGY_DIR, mydir)``), then load
the SDT from it, so the packaged data is never modified:

>>> import shutil, tempfile
>>> from ontology import ONTOLOGY_DIR
>>> d = shutil.copytree(ONTOLOGY_DIR, tempfile.mkdtemp() + "/onto")
>>> ed = OntologyEditor(d, reasoner="none")
>>> ed.add_class("Thermos", parent="ThorObject", label="thermos", synonyms=["flask"],
...              description="A vacuum flask.", affordances=["Pickupable", "CanFillWithLiquid"]).file
'sdt-objects.ttl'
>>> ed.add_affordance("Thermos", "Flyable")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
sdt_kg.errors.EditRefused: unknown disposition 'Flyable'. Did you mean: ...? Valid: Breakable, ...
>>> shutil.rmtree(Path(d).parent)  # the copy is yours to remove
"""
from __future__ import annotations

import functools
import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence, TypeVar

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, RDFS, SKOS
from rdflib.term import Node

from .errors import EditRefused, InconsistentOntologyError, close_matches
from .namespaces import SDT, local_name
from .reasoning import compute_closure
from .transaction import commit, edit_dir, edit_lock
from .turtle import read_header, serialize_sorted

if TYPE_CHECKING:  # pragma: no cover
    from .sdt import SDT as SDTType

log = logging.getLogger("sdt_kg.edits")

_NAME = re.compile(r"^[A-Z][A-Za-z0-9]*$")
#: which module each kind of edit goes to (created if the directory lacks it)
MODULE_FOR = {"class": "sdt-objects.ttl", "affordance": "sdt-objects.ttl",
              "receptacle": "sdt-receptacles.ttl", "rule": "sdt-rules.ttl"}

Triple = tuple[Node, Node, Node]
_F = TypeVar("_F", bound=Callable[..., Any])


def _locked(method: _F) -> _F:
    """Run an edit under the edit lock: it reads the files as the previous editor left them."""

    @functools.wraps(method)
    def run(self: "OntologyEditor", *args: Any, **kwargs: Any) -> Any:
        with edit_lock(self.directory):
            return method(self, *args, **kwargs)

    return run  # type: ignore[return-value]


@dataclass(frozen=True)
class EditResult:
    """A saved edit: the module written, the triples added, and every absolute path the transaction wrote."""

    file: str
    added: int
    reasoner: str
    paths: tuple[Path, ...] = ()


class OntologyEditor:
    """Validated, atomic edits of the Turtle modules in ``directory``."""

    def __init__(self, directory: str | Path | None, sdt: "SDTType | None" = None, reasoner: str | None = None) -> None:
        self.directory = edit_dir(directory)  # None: the checkout's ontology/; an installed copy is refused
        self.sdt = sdt
        self.reasoner = reasoner or (sdt.reasoner if sdt is not None else "hermit")

    # ------------------------------------------------------------------ reading
    def _files(self) -> list[Path]:
        from .sdt import tbox_files

        return tbox_files(self.directory)

    def merged(self) -> Graph:
        """The current TBox of the directory."""
        g = Graph()
        for f in self._files():
            g.parse(f, format="turtle")
        return g

    def _classes(self, g: Graph) -> set[URIRef]:
        return {c for c in g.subjects(RDF.type, OWL.Class) if isinstance(c, URIRef)}

    def _need_class(self, g: Graph, name: str, what: str) -> URIRef:
        iri = SDT[name]
        classes = self._classes(g)
        if iri not in classes:
            names = sorted(local_name(c) for c in classes if str(c).startswith(str(SDT)))
            close = close_matches(name, names)
            hint = f" Did you mean: {', '.join(close)}?" if close else ""
            raise EditRefused(f"unknown {what} {name!r}: it is not a class of the ontology.{hint}")
        return iri

    def _dispositions(self, g: Graph) -> list[str]:
        return sorted(local_name(c) for c in g.subjects(RDFS.subClassOf, SDT.Disposition) if isinstance(c, URIRef))

    def _need_disposition(self, g: Graph, name: str) -> URIRef:
        valid = self._dispositions(g)
        if name not in valid:
            close = close_matches(name, valid)
            hint = f" Did you mean: {', '.join(close)}?" if close else ""
            raise EditRefused(f"unknown disposition {name!r}.{hint} Valid: {', '.join(valid)}.")
        return SDT[name]

    # ------------------------------------------------------------------ edits
    @_locked
    def add_class(
        self,
        name: str,
        parent: str = "ThorObject",
        label: str | None = None,
        synonyms: Sequence[str] = (),
        description: str | None = None,
        affordances: Sequence[str] = (),
        *,
        disjoint_with: Sequence[str] = (),
        thor_type: bool = True,
    ) -> EditResult:
        """Add an object class ``sdt:<name>`` under ``parent`` with label, synonyms, description, dispositions."""
        g = self.merged()
        if not _NAME.match(name):
            raise EditRefused(f"class name {name!r} must be CamelCase letters/digits (it becomes the IRI sdt:{name})")
        if SDT[name] in self._classes(g):
            raise EditRefused(f"class sdt:{name} already exists; use add_affordance/add_receptacle to extend it")
        p = self._need_class(g, parent, "parent class")
        c = SDT[name]
        lang = _label_lang(g)
        new: list[Triple] = [(c, RDF.type, OWL.Class), (c, RDFS.subClassOf, p)]
        new.append((c, RDFS.label, Literal(label if label is not None else _words(name), lang=lang)))
        for s in synonyms:
            new.append((c, SKOS.altLabel, Literal(s, lang=lang)))
        if description:
            new.append((c, RDFS.comment, Literal(description, lang=lang)))
        if thor_type:
            new.append((c, SDT.thorType, Literal(name)))
        for d in affordances:
            new += _restriction(c, SDT.hasDisposition, OWL.someValuesFrom, self._need_disposition(g, d))
        for other in disjoint_with:
            new.append((c, OWL.disjointWith, self._need_class(g, other, "class")))
        return self._apply(new, MODULE_FOR["class"], f"add class {name}")

    @_locked
    def add_affordance(self, type_name: str, disposition: str) -> EditResult:
        """State that instances of ``type_name`` have ``disposition`` (``C ⊑ ∃hasDisposition.D``)."""
        g = self.merged()
        c = self._need_class(g, type_name, "object type")
        d = self._need_disposition(g, disposition)
        return self._apply(_restriction(c, SDT.hasDisposition, OWL.someValuesFrom, d), MODULE_FOR["affordance"],
                           f"add affordance {disposition} to {type_name}")

    @_locked
    def add_receptacle(self, receptacle: str, object_type: str, *, must_be_open: bool = False) -> EditResult:
        """State that ``receptacle`` can contain ``object_type`` (``R ⊑ ∃canContain.T``)."""
        g = self.merged()
        r = self._need_class(g, receptacle, "receptacle type")
        t = self._need_class(g, object_type, "object type")
        new = _restriction(r, SDT.canContain, OWL.someValuesFrom, t)
        if must_be_open:
            new.append((r, RDFS.subClassOf, SDT.MustBeOpenToPlaceReceptacle))
        return self._apply(new, MODULE_FOR["receptacle"], f"add receptacle {receptacle} ⊇ {object_type}")

    @_locked
    def add_rule(
        self,
        name: str,
        *,
        produces: str,
        applies_to: str,
        placed_in: Sequence[str] = (),
        activated_by: str | None = None,
        activator_relation: str | None = None,
        requires_closed: bool | None = None,
        uses_tool: Sequence[str] = (),
        priority: int = 1,
        comment: str,
        kind: str = "InteractionRule",
    ) -> EditResult:
        """Add a contextual rule individual (``sdt:InteractionRule`` or ``sdt:SlicingRule``)."""
        g = self.merged()
        if not _NAME.match(name):
            raise EditRefused(f"rule name {name!r} must be CamelCase letters/digits (it becomes sdt:{name})")
        rule = SDT[name]
        if (rule, None, None) in g:
            raise EditRefused(f"sdt:{name} already exists")
        kind_iri = self._need_class(g, kind, "rule class")
        states = sorted(local_name(s) for s in g.subjects(RDF.type, SDT.ObjectState))
        if produces not in states:
            close = close_matches(produces, states)
            raise EditRefused(f"unknown state {produces!r}." + (f" Did you mean: {', '.join(close)}?" if close else f" Valid: {', '.join(states)}."))
        new: list[Triple] = [(rule, RDF.type, OWL.NamedIndividual), (rule, RDF.type, kind_iri),
                             (rule, SDT.producesState, SDT[produces]),
                             (rule, SDT.appliesTo, self._need_disposition(g, applies_to)),
                             (rule, RDFS.comment, Literal(comment, lang=_label_lang(g))),
                             (rule, RDFS.label, Literal(_words(name), lang=_label_lang(g)))]
        if kind != "SlicingRule":
            new.append((rule, SDT.priority, Literal(int(priority))))
        for c in placed_in:
            new.append((rule, SDT.placedIn, self._need_class(g, c, "class")))
        if activated_by is not None:
            new.append((rule, SDT.activatedBy, self._need_class(g, activated_by, "class")))
        if activator_relation is not None:
            new.append((rule, SDT.activatorRelation, SDT[activator_relation]))
        if requires_closed is not None:
            new.append((rule, SDT.requiresClosed, Literal(bool(requires_closed))))
        for t in uses_tool:
            new.append((rule, SDT.usesTool, self._need_class(g, t, "tool class")))
        return self._apply(new, MODULE_FOR["rule"], f"add rule {name}")

    # ------------------------------------------------------------------ validation + save
    def _apply(self, new: Iterable[Triple], module: str, what: str) -> EditResult:
        new = list(new)
        path = self.directory / module
        old_text = path.read_text(encoding="utf-8") if path.exists() else ""
        module_graph = Graph().parse(data=old_text, format="turtle") if old_text else Graph()
        for t in new:
            module_graph.add(t)
        for p, ns in Graph().parse(data=old_text or "", format="turtle").namespaces():
            module_graph.bind(p, ns, override=False)
        new_text = serialize_sorted(module_graph, header=read_header(old_text) if old_text else None)
        # the candidate TBox exactly as it will be on disk
        texts: dict[str, str] = {f.name: f.read_text(encoding="utf-8") for f in self._files()}
        texts[module] = new_text
        candidate = Graph()
        for text in texts.values():
            candidate.parse(data=text, format="turtle")
        report = validate_shacl(candidate, self.directory / "shapes")
        if report is not None:
            raise EditRefused(f"edit refused ({what}): the SHACL shapes are violated", report)
        content = b"".join(n.encode() + b"\0" + t.encode() + b"\0" for n, t in sorted(texts.items()))
        try:
            closure = compute_closure(candidate, self.reasoner, content=content)  # also primes the cache
        except InconsistentOntologyError as exc:
            raise EditRefused(f"edit refused ({what}): the reasoner finds it inconsistent: {exc}") from exc
        from .validate import structural_inconsistencies

        problems = structural_inconsistencies(candidate, closure.superclasses)
        if problems:
            raise EditRefused(f"edit refused ({what}): it is inconsistent (structural check)",
                              "\n".join(f"  - {p}" for p in problems))
        result = commit(self.directory, {module: new_text}, what=what)
        log.info("saved edit (%s): %s", what, ", ".join(str(p) for p in result.paths()))
        if self.sdt is not None:
            self.sdt.reload_tbox()
        return EditResult(module, len(new), closure.reasoner, tuple(result.paths()))


def validate_shacl(data: Graph, shapes_dir: Path) -> str | None:
    """Run every shapes file of ``shapes_dir`` on ``data``; None if it conforms, else the violation messages."""
    import pyshacl

    files = sorted(Path(shapes_dir).glob("*.ttl")) if Path(shapes_dir).is_dir() else []
    if not files:
        return None
    shapes = Graph()
    for f in files:
        shapes.parse(f, format="turtle")
    conforms, results, _text = pyshacl.validate(data, shacl_graph=shapes, inference="none", advanced=True,
                                                allow_warnings=True)
    if conforms:
        return None
    SH = "http://www.w3.org/ns/shacl#"
    lines = []
    for r in results.subjects(RDF.type, URIRef(SH + "ValidationResult")):
        focus = results.value(r, URIRef(SH + "focusNode"))
        msg = results.value(r, URIRef(SH + "resultMessage"))
        path = results.value(r, URIRef(SH + "resultPath"))
        where = local_name(focus) if isinstance(focus, URIRef) else "(anonymous node)"
        lines.append(f"  - {where}" + (f" [{local_name(path)}]" if isinstance(path, URIRef) else "") + f": {msg}")
    return "\n".join(sorted(set(lines))) or _text


def _restriction(c: URIRef, prop: URIRef, kind: URIRef, filler: URIRef) -> list[Triple]:
    b = BNode()
    return [(c, RDFS.subClassOf, b), (b, RDF.type, OWL.Restriction), (b, OWL.onProperty, prop), (b, kind, filler)]


def _words(name: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", " ", name).lower()


def _label_lang(g: Graph) -> str | None:
    """The language tag the ontology's labels use (so new labels match, e.g. ``@en``)."""
    for o in g.objects(SDT.ThorObject, RDFS.label):
        if isinstance(o, Literal):
            return o.language
    return None


__all__ = ["OntologyEditor", "EditResult", "validate_shacl"]
