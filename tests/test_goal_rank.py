"""The destination ranker: evidence features shared by all classes, fitted to train folds 1-4."""
from __future__ import annotations

import json

import pytest

from planner.goal import parse_goal
from planner.goal.mine import HELD_OUT, scene_types_of
from planner.goal.rank import RANKERS_FILE, Ranker, fit_ranker, load_rankers
from planner.goal.readers.offline import OfflineReader
from planner.knowledge import Knowledge
from planner.solver import default_sdt


@pytest.fixture(scope="module")
def k():
    return Knowledge.of(default_sdt())


def types(fp: str) -> set[str]:
    return scene_types_of([fp])[fp]


def test_fit_learns_that_a_landmark_is_not_where_the_object_goes():
    ex = [({"Sink": {"named": 1.0, "landmark": 1.0, "first": 1.0}, "Cabinet": {"named": 1.0}}, "Cabinet")] * 30 \
        + [({"Sink": {"named": 1.0, "first": 1.0}, "Cabinet": {"named": 1.0}}, "Sink")] * 30
    r = fit_ranker(ex)
    assert r.weights["landmark"] < 0 < r.weights["first"]
    p = r.probabilities({"Toilet": {"named": 1.0, "landmark": 1.0, "first": 1.0}, "Shelf": {"named": 1.0}})
    assert p["Shelf"] > p["Toilet"]  # a class pair train never saw


def test_crossed_features_learn_evidence_that_counts_only_together():
    """Named in the summary and put on in the last step: either alone points away, both together at the class."""
    both = ({"A": {"named": 1.0, "put": 1.0}, "B": {"named": 1.0}, "C": {"put": 1.0}}, "A")
    named = ({"A": {"named": 1.0}, "B": {}}, "B")
    put = ({"A": {"put": 1.0}, "B": {}}, "B")
    examples = [both, named, put] * 20

    def right(r):
        return sum(max(p := r.probabilities(c), key=p.get) == gold for c, gold in (both, named, put))

    assert right(fit_ranker(examples, crosses=True)) == 3
    assert right(fit_ranker(examples)) < 3  # no one weight per feature ranks all three
    r = Ranker(**fit_ranker(examples, crosses=True).to_dict())
    assert r.crosses and right(r) == 3  # the choice travels with the vendored weights


def test_examples_without_their_gold_class_are_refused():
    with pytest.raises(ValueError, match="no example has its gold class"):
        fit_ranker([({"Sink": {"named": 1.0}, "Cabinet": {}}, "Fridge")])


def test_the_reading_is_kept_unless_the_ranker_is_sure_of_another():
    cands = {"Sink": {"x": 1.0}, "Cabinet": {}}
    assert Ranker({"x": 0.5}, margin=0.7).choose(cands, "Cabinet")[0] == "Cabinet"  # p(Sink) = 0.62
    assert Ranker({"x": 0.5}, margin=0.6).choose(cands, "Cabinet")[0] == "Sink"


def test_the_vendored_rankers_are_fitted_to_the_mined_folds_only():
    data = json.loads(RANKERS_FILE.read_text(encoding="utf-8"))
    assert HELD_OUT not in data["folds"] and data["tuned_on_fold"] in data["folds"]
    assert set(data["rankers"]) == {"destination:summary", "destination:steps"}
    r = load_rankers()["destination:summary"]
    assert r.margin == data["rankers"]["destination:summary"]["margin"] and r.weights["reading"] > 0


def test_a_reading_shows_the_evidence_for_each_destination(k):
    p = parse_goal("Put the plunger under the sink.", k, types("FloorPlan401"))
    cands = p.candidates["destination"]
    assert cands[p.goal.destination_type]["reading"] == 1.0
    assert any(f.get("summary_landmark") for f in cands.values())


def test_without_rankers_the_reading_is_the_grammars(k):
    r = OfflineReader(rankers={})
    p = r.read("Put the plunger under the sink.", k, types("FloorPlan401"))
    assert p.candidates["destination"] and not any("train ranker" in n for n in p.notes)
