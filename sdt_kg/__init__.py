"""sdt_kg: the Semantic Digital Twin knowledge graph of AI2-THOR.

Load the ontology and a scene, query it, and check action preconditions (C_a):

>>> from sdt_kg import SDT
>>> sdt = SDT.load(reasoner="none")
>>> sdt.load_scene({"objects": [{"objectId": "Mug|+00.10|+00.90|-01.00", "objectType": "Mug",
...                              "pickupable": True, "isPickedUp": False}]}, graph="demo")
>>> sdt.check("PickupObject", "Mug").valid
True
>>> sdt.check("SliceObject", "Mug").explanation
'Mug|+00.10|+00.90|-01.00 is a Mug, which cannot be sliced (the ontology gives it no Sliceable disposition)'

Main pieces: :class:`SDT` (load, load_scene, sync, select/ask/construct, check,
action_search_graph), :mod:`sdt_kg.store` (backends), :mod:`sdt_kg.reasoning`
(HermiT / OWL-RL closure), :mod:`sdt_kg.edits` (validated ontology edits),
:mod:`sdt_kg.validate` (SHACL + consistency).
"""
from .conditions import CheckResult
from .errors import EditRefused, InconsistentOntologyError, SDTError, SDTQueryError, UnknownNameError
from .namespaces import INFERRED_GRAPH, SDT as SDT_NS, TBOX_GRAPH, inst_iri, scene_graph
from .sdt import SDT, SyncStats
from .store import Store, open_store, register_store

__all__ = [
    "SDT",
    "SDT_NS",
    "CheckResult",
    "SyncStats",
    "Store",
    "open_store",
    "register_store",
    "SDTError",
    "SDTQueryError",
    "UnknownNameError",
    "EditRefused",
    "InconsistentOntologyError",
    "TBOX_GRAPH",
    "INFERRED_GRAPH",
    "inst_iri",
    "scene_graph",
]
