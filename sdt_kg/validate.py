"""Validation of the SDT: SHACL shapes (pyshacl), the reasoner's consistency check, and whether
the generated ``sdt.owl`` is in step with the Turtle it must have been made from.

Every reasoner setting also runs :func:`structural_inconsistencies`, a check that needs no
DL reasoner, so ``reasoner="none"`` still refuses an explicit contradiction: a class (or an
individual) under two classes stated disjoint, or under ``owl:Nothing``, through the told
hierarchy plus the structural completion. Contradictions that only a DL reasoner derives
(through restrictions, cardinalities, complements) need ``hermit`` or ``owlrl``.

>>> from sdt_kg.validate import validate
>>> report = validate(reasoner="none")
>>> report.shacl_ok, report.consistent
(True, True)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from rdflib import Graph

from .edits import validate_shacl
from .errors import InconsistentOntologyError
from .reasoning import classify

__all__ = ["ValidationReport", "validate", "structural_inconsistencies"]


@dataclass
class ValidationReport:
    """The verdict of :func:`validate`; ``bool(report)`` is ``report.conforms``."""

    shacl_ok: bool
    consistent: bool
    reasoner: str
    messages: list[str] = field(default_factory=list)
    owl_in_step: bool | None = None  # None: the folder has no sdt.owl

    @property
    def conforms(self) -> bool:
        return self.shacl_ok and self.consistent and self.owl_in_step is not False

    def __bool__(self) -> bool:
        return self.conforms

    def text(self) -> str:
        head = "valid" if self.conforms else "INVALID"
        owl = {None: "", True: "; sdt.owl in step", False: "; sdt.owl STALE"}[self.owl_in_step]
        return "\n".join([f"{head}: SHACL {'ok' if self.shacl_ok else 'violated'}; "
                          f"reasoner {self.reasoner}: {'consistent' if self.consistent else 'inconsistent'}{owl}"]
                         + self.messages)


def validate(
    ontology_dir: str | Path | None = None,
    reasoner: str = "hermit",
    scene: Mapping[str, Any] | None = None,
) -> ValidationReport:
    """Validate the ontology in ``ontology_dir`` (default: the packaged one).

    Runs the SHACL shapes of ``<dir>/shapes`` over the merged TBox (plus, with ``scene``
    metadata, its ABox) and classifies the TBox with ``reasoner`` (no cache: a real check).
    """
    from .owl_export import OWL_FILE, source_digest_of
    from .sdt import SDT, default_ontology_dir, tbox_files
    from .transaction import read_lock, texts_digest

    directory = Path(ontology_dir) if ontology_dir is not None else default_ontology_dir()
    tbox = Graph()
    with read_lock(directory):  # never between the renames of an edit
        raw = {f.name: f.read_bytes() for f in tbox_files(directory)}
        owl_path = directory / OWL_FILE
        owl_bytes = owl_path.read_bytes() if owl_path.exists() else None
    for name, data in raw.items():
        tbox.parse(data=data.decode("utf-8"), format="turtle")
    data = Graph()
    for t in tbox:
        data.add(t)
    if scene is not None:  # the ABox as sdt_kg builds it, with its rdf:type closure
        sdt = SDT.load(backend="oxigraph", reasoner=reasoner, ontology_dir=directory)
        sdt.load_scene(scene, graph="validate")
        from .namespaces import scene_graph

        for t in sdt.store.triples(scene_graph("validate")):
            data.add(t)
    messages: list[str] = []
    shacl = validate_shacl(data, directory / "shapes")
    if shacl:
        messages.append("SHACL violations:\n" + shacl)
    try:
        closure = classify(tbox, reasoner)
        consistent, used = True, closure.reasoner
        problems = structural_inconsistencies(tbox, closure.superclasses)
        if problems:
            consistent = False
            messages.append("inconsistent (structural check):\n" + "\n".join(f"  - {p}" for p in problems))
        else:
            messages.append(f"{len(closure.superclasses)} named classes classified")
    except InconsistentOntologyError as exc:
        consistent, used = False, reasoner
        messages.append(str(exc))
    in_step = None
    if owl_bytes is not None:
        try:
            recorded = source_digest_of(Graph().parse(data=owl_bytes, format="xml"))
        except Exception as exc:  # an unreadable sdt.owl is as stale as it gets
            recorded = f"unreadable ({exc})"
        current = texts_digest(raw)
        in_step = recorded == current
        if not in_step:
            made = "records no source digest" if recorded is None else f"was made from Turtle {recorded[:12]}"
            messages.append(f"{OWL_FILE} is stale: it {made}, the Turtle is now {current[:12]}; "
                            "regenerate it with `python -m sdt_kg.owl_export`")
    return ValidationReport(shacl is None, consistent, used, messages, in_step)


def structural_inconsistencies(tbox: Graph, superclasses: Mapping[Any, frozenset]) -> list[str]:
    """Contradictions visible without a DL reasoner: classes or individuals under disjoint classes or owl:Nothing.

    ``superclasses`` is a closure's named-class hierarchy (each class maps to all its superclasses).
    """
    from rdflib import URIRef
    from rdflib.namespace import OWL, RDF

    from .namespaces import local_name
    from .turtle import rdf_list_items

    disjoint: dict[URIRef, set[URIRef]] = {}

    def pair(a: Any, b: Any) -> None:
        if isinstance(a, URIRef) and isinstance(b, URIRef):
            disjoint.setdefault(a, set()).add(b)
            disjoint.setdefault(b, set()).add(a)

    for a, b in tbox.subject_objects(OWL.disjointWith):
        pair(a, b)
    for node in tbox.subjects(RDF.type, OWL.AllDisjointClasses):
        members = rdf_list_items(tbox, tbox.value(node, OWL.members)) or []
        for i, a in enumerate(members):
            for b in members[i + 1:]:
                pair(a, b)
    out: list[str] = []

    def check(what: str, sups: set[Any]) -> None:
        if OWL.Nothing in sups:
            out.append(f"{what} is a subclass of owl:Nothing")
        for a in sorted(sups & set(disjoint)):
            for b in sorted(disjoint[a] & sups):
                if str(a) < str(b):
                    out.append(f"{what} is under both {local_name(a)} and {local_name(b)}, which are disjoint")

    for c, sups in sorted(superclasses.items()):
        check(f"class {local_name(c)}", set(sups) | {c})
    for ind in sorted({s for s in tbox.subjects(RDF.type, None) if isinstance(s, URIRef)}):
        types = {t for t in tbox.objects(ind, RDF.type) if t in superclasses}
        if len(types) > 1 or any(t in disjoint for t in types):
            check(f"individual {local_name(ind)}", set().union(*(superclasses[t] | {t} for t in types)) if types else set())
    return sorted(set(out))
