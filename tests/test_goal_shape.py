"""The goal-shape model: fitted to train folds 1-4, it re-shapes a reading only where the SDT allows."""
from __future__ import annotations

import pytest

from planner.goal import parse_goal
from planner.goal.mine import HELD_OUT, scene_types_of
from planner.goal.readers.offline import OfflineReader
from planner.goal.shape import Shape, ShapeModel, fit, goal_shape, load_shape_model, shape_features, SHAPES_FILE
from planner.knowledge import Knowledge
from planner.solver import default_sdt


@pytest.fixture(scope="module")
def k():
    return Knowledge.of(default_sdt())


def types(fp: str) -> set[str]:
    return scene_types_of([fp])[fp]


def always(label: str) -> dict[bool, ShapeModel]:
    """A model that is sure of one shape whatever the words."""
    m = ShapeModel([label, "st=|n=1|c=0|l=0"], {"bias": [9.0, 0.0]})
    return {False: m, True: m}


def test_a_shape_label_round_trips():
    s = Shape(("Hot", "Sliced"), 2, False, True)
    assert Shape.parse(s.label()) == s and s.label() == "st=Hot+Sliced|n=2|c=0|l=1"
    with pytest.raises(ValueError, match="not a goal shape label"):
        Shape.parse("Hot")


def test_fit_learns_which_word_names_which_shape():
    hot, plain = "st=Hot|n=1|c=0|l=0", "st=|n=1|c=0|l=0"
    ex = [(shape_features("microwave the potato and put it on the table", [], plain), hot)] * 20 \
        + [(shape_features("put the potato on the table", [], plain), plain)] * 20
    m = fit(ex, iters=150)
    assert m.predict(shape_features("microwave an egg and put it on the counter", [], plain))[0] == hot
    assert m.predict(shape_features("put an egg on the counter", [], plain))[0] == plain


def test_a_model_with_a_weight_missing_for_a_label_is_refused():
    with pytest.raises(ValueError, match="not one weight per label"):
        ShapeModel(["a", "b"], {"bias": [0.0]})


def test_the_vendored_models_are_fitted_to_the_mined_folds_only():
    import json

    data = json.loads(SHAPES_FILE.read_text(encoding="utf-8"))
    assert HELD_OUT not in data["folds"] and data["tuned_on_fold"] in data["folds"]
    assert 0.0 <= data["threshold"] <= 1.0 and set(data["models"]) == {"summary", "steps"}
    assert load_shape_model(False).threshold == data["threshold"]


def test_water_in_a_bowl_reads_as_a_cleaned_bowl(k):
    """ALFRED's annotators describe a rinsed bowl by its water; no rule is labelled by the words."""
    text = "Put a bowl filled with water in a cabinet."
    assert parse_goal(text, k, types("FloorPlan1")).goal.states == ["Clean"]
    plain = OfflineReader(use_shape=False).read(text, k, types("FloorPlan1")).goal
    assert plain.states != ["Clean"]


def test_a_state_dropped_by_the_shape_frees_the_rules_place_as_destination(k):
    g = parse_goal("Refrigerate a tomato slice in a bowl", k, types("FloorPlan1")).goal
    assert (g.object_type, g.states, g.destination_type) == ("Tomato", ["Sliced"], "Fridge")
    assert [v.type for v in g.variables] == ["Tomato", "Bowl", "Fridge"]


def test_a_shape_the_sdt_cannot_give_the_reading_leaves_it_as_read(k):
    """No rule heats a book: a model sure of a hot object changes nothing."""
    r = OfflineReader(shape_models=always("st=Hot|n=1|c=0|l=0"))
    assert r.read("Put the book on the desk.", k, types("FloorPlan301")).goal.states == []
    g = r.read("Put the apple from the microwave on the table.", k, types("FloorPlan1")).goal
    assert g.states == ["Hot"] and g.destination_type is not None


def test_a_state_no_text_names_is_not_added(k):
    """Neither the state, nor its rule's place, switch or tool is named: no model adds it."""
    r = OfflineReader(shape_models=always("st=Hot|n=1|c=0|l=0"))
    assert r.read("Put the apple on the table.", k, types("FloorPlan1")).goal.states == []


def test_a_state_produced_beside_a_named_one_counts_as_named(k):
    """The sink that fills a bowl with water cleans it: "a bowl filled with water" may be a cleaned bowl."""
    r = OfflineReader(shape_models=always("st=Clean|n=1|c=0|l=0"))
    assert r.read("Put a bowl filled with water in the cabinet.", k, types("FloorPlan1")).goal.states == ["Clean"]


def test_a_singular_noun_is_not_counted_twice_without_steps(k):
    r = OfflineReader(shape_models=always("st=|n=2|c=0|l=0"))
    assert r.read("Store the bread in the cabinet.", k, types("FloorPlan1")).goal.count("Bread") == 1
    assert r.read("Store the breads in the cabinet.", k, types("FloorPlan1")).goal.count("Bread") == 2


def test_an_unsure_model_changes_nothing(k):
    unsure = ShapeModel(["st=Cold|n=1|c=0|l=0", "st=|n=1|c=0|l=0"], {"bias": [0.1, 0.0]})
    r = OfflineReader(shape_models={False: unsure, True: unsure}, shape_threshold=0.6)
    assert r.read("Put the apple on the table.", k, types("FloorPlan1")).goal.states == []


def test_a_look_shape_takes_the_lamp_the_scene_has_when_none_is_named(k):
    r = OfflineReader(shape_models=always("st=|n=1|c=0|l=1"))
    g = r.read("Pick up the vase on the desk.", k, types("FloorPlan303")).goal
    assert g.destination_type is None and any(v.type in ("DeskLamp", "FloorLamp") for v in g.variables)


def test_shape_of_a_frame_counts_two_or_more_as_two():
    assert goal_shape({"states": [], "count": 3, "container": "Mug", "light": None}) == "st=|n=2|c=1|l=0"


@pytest.mark.parametrize("name", ["planner.goal.shape", "planner.goal.mine", "planner.goal.oracle", "planner.goal.reader",
                                  "planner.goal.rank", "planner.goal.scene", "planner.goal.spelling",
                                  "planner.goal.readers.offline", "planner.goal.readers",
                                  "planner.goal.paraphrase"])
def test_goal_docstring_examples_run(name: str) -> None:
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
