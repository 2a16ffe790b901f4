"""The Semantic Digital Twin ontology files (data only).

The Turtle files in this folder are the source of truth; the RDF/XML ``sdt.owl`` is
generated from them for owlready2, HermiT and Protégé.

Edits must land in a source checkout, where git sees them and a reinstall does not wipe
them: :func:`source_dir` finds the checkout's ``ontology/`` (the one the current directory
is in, else this package's own folder when it is an editable install) and
:func:`is_installed_copy` tells an installed (site-packages) copy apart.
"""
from __future__ import annotations

from pathlib import Path

ONTOLOGY_DIR = Path(__file__).resolve().parent
SDT_NS = "https://w3id.org/sdt-planner/ontology#"

__all__ = ["ONTOLOGY_DIR", "SDT_NS", "source_dir", "is_installed_copy"]


def _is_checkout_ontology(d: Path) -> bool:
    """``d`` is the ``ontology/`` folder of a project checkout (its parent holds pyproject.toml)."""
    return (d / "sdt.ttl").is_file() and (d.parent / "pyproject.toml").is_file()


def is_installed_copy(directory: str | Path) -> bool:
    """True for an ontology folder inside an installation (``site-packages``/``dist-packages``)."""
    return any(part in ("site-packages", "dist-packages") for part in Path(directory).resolve().parts)


def source_dir(cwd: str | Path | None = None, package_dir: str | Path | None = None) -> Path | None:
    """The checkout's ontology folder to edit, or None when only an installed copy exists.

    The checkout the current directory (``cwd``) lies in wins; else this package's folder
    (``package_dir``, default :data:`ONTOLOGY_DIR`) when it is an editable install.
    """
    here = Path(cwd if cwd is not None else Path.cwd()).resolve()
    pkg = Path(package_dir if package_dir is not None else ONTOLOGY_DIR).resolve()
    for d in (*(p / "ontology" for p in (here, *here.parents)), pkg):
        if _is_checkout_ontology(d) and not is_installed_copy(d):
            return d
    return None
