"""Validation of the SDT: SHACL shapes (pyshacl) plus the reasoner's consistency check.

>>> from sdt_kg.validate import validate
>>> report = validate(reasoner="none")
>>> report.conforms, report.shacl_ok, report.consistent
(True, True, True)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from rdflib import Graph

from .edits import validate_shacl
from .errors import InconsistentOntologyError
from .reasoning import classify


@dataclass
class ValidationReport:
    """The verdict of :func:`validate`; ``bool(report)`` is ``report.conforms``."""

    shacl_ok: bool
    consistent: bool
    reasoner: str
    messages: list[str] = field(default_factory=list)

    @property
    def conforms(self) -> bool:
        return self.shacl_ok and self.consistent

    def __bool__(self) -> bool:
        return self.conforms

    def text(self) -> str:
        head = "valid" if self.conforms else "INVALID"
        return "\n".join([f"{head}: SHACL {'ok' if self.shacl_ok else 'violated'}; "
                          f"reasoner {self.reasoner}: {'consistent' if self.consistent else 'inconsistent'}"]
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
    from .sdt import SDT, default_ontology_dir, tbox_files

    directory = Path(ontology_dir) if ontology_dir is not None else default_ontology_dir()
    tbox = Graph()
    for f in tbox_files(directory):
        tbox.parse(f, format="turtle")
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
        messages.append(f"{len(closure.superclasses)} named classes classified")
    except InconsistentOntologyError as exc:
        consistent, used = False, reasoner
        messages.append(str(exc))
    return ValidationReport(shacl is None, consistent, used, messages)
