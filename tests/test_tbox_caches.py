"""What the planner reads from the TBox once per ontology: cached by the ontology's content, never by the SDT object."""
from __future__ import annotations

from planner.model.compile import action_models, implicit_actions

EDIT = """
@prefix sdt: <https://w3id.org/sdt-planner/ontology#> .
sdt:LookDown sdt:effectTemplate "DELETE { ?agent sdt:cameraHorizon ?h } WHERE { ?agent sdt:cameraHorizon ?h }" .
sdt:Crouch sdt:implicitBefore true .
"""


def test_action_models_and_implicit_actions_follow_the_ontology_content() -> None:
    from planner.solver import default_sdt
    from sdt_kg import SDT

    base = default_sdt()
    names = [m.name for m in action_models(base)]
    assert "LookDown" not in names and implicit_actions(base) == {"GoToObject"}
    edited = SDT.load(extra_turtle=[EDIT])
    assert edited.tbox_key is not None and edited.tbox_key != base.tbox_key
    assert "LookDown" in [m.name for m in action_models(edited)]
    assert implicit_actions(edited) == {"GoToObject", "Crouch"}
    assert [m.name for m in action_models(base)] == names and implicit_actions(base) == {"GoToObject"}
    again = SDT.load()  # another SDT of the same files: the same key, the same models
    assert again.tbox_key == base.tbox_key and action_models(again) == action_models(base)
