"""The Semantic Digital Twin ontology files (data only).

The Turtle files in this folder are the source of truth; the RDF/XML ``sdt.owl`` is
generated from them for owlready2, HermiT and Protégé.
"""
from pathlib import Path

ONTOLOGY_DIR = Path(__file__).resolve().parent
SDT_NS = "https://w3id.org/sdt-planner/ontology#"

__all__ = ["ONTOLOGY_DIR", "SDT_NS"]
