"""Instruction → Goal from the ontology's labels; accuracy against ALFRED pddl_params."""
from __future__ import annotations

import json

import pytest

from planner.goal import accuracy_report, goal_from_pddl, parse_goal, stem
from planner.knowledge import Knowledge
from planner.solver import default_sdt
from sim.alfred.tasks import CHC_MANIFEST
from sim.scenes import load_scene_metadata


@pytest.fixture(scope="module")
def knowledge():
    return Knowledge.of(default_sdt())


@pytest.mark.parametrize("text,goal", [
    ("Set a chilled bottle of wine on the table.", ("WineBottle", ["Cold"], "DiningTable")),
    ("Place a rinsed knife inside a drawer.", ("Knife", ["Clean"], "Drawer")),
    ("Put a cooked piece of potato in the sink.", ("Potato", ["Hot", "Sliced"], "SinkBasin")),
    ("Cool a slice of bread and put it in the microwave.", ("Bread", ["Cold", "Sliced"], "Microwave")),
    ("Put a clean cloth on the back of the toilet.", ("Cloth", ["Clean"], "Toilet")),
])
def test_paper_instructions_parse_from_ontology_labels(knowledge, text, goal):
    g = parse_goal(text, knowledge).goal
    assert (g.object_type, g.states, g.destination_type) == goal


def test_scene_types_resolve_a_generic_word(knowledge):
    g = parse_goal("Place a rinsed knife inside a drawer.", knowledge, {"ButterKnife", "Drawer", "SinkBasin"}).goal
    assert g.object_type == "ButterKnife"


def test_oracle_goal_reads_the_task_type_through_the_same_labels(knowledge):
    g = goal_from_pddl({"object_target": "Apple", "object_sliced": True, "parent_target": "DiningTable"}, "pick_cool_then_place_in_recep", knowledge)
    assert (g.object_type, g.states, g.destination_type) == ("Apple", ["Cold", "Sliced"], "DiningTable")


def test_inflections_share_a_stem():
    assert stem("chilled") == stem("chill") and stem("rinsed") == stem("rinse") and stem("cutting") == stem("cut")


def test_goal_parse_accuracy_on_the_345_chc_instructions(knowledge, capsys):
    items = json.loads(CHC_MANIFEST.read_text())
    types = {fp: {o["objectType"] for o in load_scene_metadata(fp)["objects"]} for fp in {i["floor_plan"] for i in items}}
    r = accuracy_report(items, knowledge, types)
    with capsys.disabled():
        print(f"\ngoal-parse accuracy: {r['exact']}/{r['n']} = {r['accuracy']:.1%}; misses by field {r['by_field']}")
        for kind, n in r["miss_kinds"][:12]:
            print(f"  {n:3d}  {kind}   e.g. {r['examples'][kind][0]!r}")
    assert r["n"] == 345 and r["accuracy"] > 0.6


def test_no_class_label_swallows_a_state_word_of_that_class(knowledge):
    """A label like "cleaning cloth" (= "clean" + "cloth") would hide the state of "a clean cloth"."""
    from planner.goal import Lexicon

    lex = Lexicon.of(knowledge)
    bad = []
    for key, labs in lex.index.items():
        for lab in (x for x in labs if x.kind == "class"):
            for n in range(1, len(key)):
                states = {x.name for x in lex.index.get(key[:n], []) if x.kind == "state"}
                rest = {x.name for x in lex.index.get(key[n:], []) if x.kind == "class"}
                takes = {s for s in states if any(knowledge.rule_applies(r, lab.name) for r in knowledge.rules_producing(s))}
                if takes and lab.name in rest:
                    bad.append((lab.phrase, lab.name, sorted(takes)))
    assert bad == []


@pytest.mark.parametrize("text,goal", [
    ("Get wash rag wet and put it away in drawer.", ("Cloth", ["Clean"], "Drawer")),
    ("Put a clean wash cloth in the tub.", ("Cloth", ["Clean"], "BathtubBasin")),
    ("Put a cleaned washcloth away in a cabinet.", ("Cloth", ["Clean"], "Cabinet")),
])
def test_a_state_word_before_a_cloth_word_is_the_state(knowledge, text, goal):
    g = parse_goal(text, knowledge).goal
    assert (g.object_type, g.states, g.destination_type) == goal


@pytest.mark.parametrize("text,phrase,name", [
    ("Put the lap top onto the couch.", "lap top", "Laptop"),
    ("turn on the bedside lamp while holding a base ball bat", "base ball bat", "BaseballBat"),
    ("Move keys from the desk shelf to the desk top", "desk", "Desk"),  # a label starts at "desk": its top
    ("Wash cloth then place on counter.", "wash", "Clean"),  # "wash" may be the verb
    ("Putting away CD's in the dresser drawer", "cd", "CD"),  # never across the "s" of "CD's"
    ("place the two sauce pans on the counter", "pans", "Pan"),  # "pans" names a Pan: not the Pot's "saucepan"
])
def test_a_label_written_as_two_words_is_read_only_where_nothing_else_is(knowledge, text, phrase, name):
    from planner.goal import Lexicon

    mentions = {m.phrase: m.names[0] for m in Lexicon.of(knowledge).mentions(text)}
    assert mentions.get(phrase) == name, mentions


def test_a_class_the_scene_lacks_yields_to_one_it_has(knowledge):
    text = "heat the wine glasses with microwave, put it in the cabinet above"
    types = {"Cup", "Microwave", "Cabinet", "CounterTop"}
    g = parse_goal(text, knowledge, types).goal
    assert (g.object_type, g.states, g.destination_type) == ("Cup", ["Hot"], "Cabinet")
    # without scene knowledge the first named pickupable class stays the object
    assert parse_goal(text, knowledge).goal.object_type != "Cup"


def test_an_unreadable_goal_names_misspelt_words_and_what_the_scene_offers() -> None:
    from planner.goal import parse_goal
    from planner.knowledge import Knowledge
    from planner.solver import default_sdt

    k = Knowledge.of(default_sdt())
    p = parse_goal("Put a chilled aple on the tble", k, {"Apple", "Mug", "DiningTable"})
    assert p.goal is None
    why = next(n for n in p.notes if n.startswith("no pickupable object class"))
    assert "'aple' (did you mean apple" in why and "'tble' (did you mean table" in why
    assert "pickupable types in this scene: Apple, Mug" in why
    # a slip the corrector reads ("tabel": five letters, one edit from the label "table") is said, not hidden
    p = parse_goal("Put a chilled aple on the tabel", k, {"Apple", "Mug", "DiningTable"})
    assert p.goal is None and "'tabel' read as 'table'" in p.notes


def test_goal_parse_accuracy_on_the_held_out_train_fold(knowledge, capsys):
    """Every 8th annotation of train fold 0, which no vocabulary or statistic was mined from."""
    from planner.goal.accuracy import measure, render, train_items
    from planner.goal.mine import HELD_OUT

    items = train_items(HELD_OUT)[::8]
    without, with_steps = measure(items, knowledge, steps=False), measure(items, knowledge, steps=True)
    with capsys.disabled():
        print("\n" + render("held-out train fold, without steps", without, top=3))
        print(render("held-out train fold, with steps", with_steps, top=3))
    assert len(items) > 450 and len(without["by_type"]) == 7
    assert without["accuracy"] > 0.55 and with_steps["accuracy"] > 0.55


def test_the_held_out_fold_is_never_mined():
    from planner.goal.mine import FOLDS, HELD_OUT, fold_of, iter_annotations, load_statistics, load_train

    trajs = load_train()
    assert sum(len(t["anns"]) for t in trajs) == 20887
    mined = list(iter_annotations(trajs, folds=[f for f in range(FOLDS) if f != HELD_OUT]))
    assert mined and all(it["fold"] != HELD_OUT for it in mined)
    by_task: dict[str, set[int]] = {}
    for t in trajs:  # all trials of one task share a fold
        by_task.setdefault(t["task"].split("/")[0], set()).add(fold_of(t["task"]))
    assert all(len(f) == 1 for f in by_task.values())
    assert load_statistics()["held_out_fold"] == HELD_OUT


def test_no_label_mined_from_valid_seen_is_left_in_the_ontology(knowledge):
    phrases = {(lab.phrase, lab.name) for lab in knowledge.labels()}
    for phrase, cls in [("white table", "DiningTable"), ("round table", "DiningTable"), ("black table", "SideTable"),
                        ("oven", "Microwave")]:
        assert (phrase, cls) not in phrases


def test_valid_seen_items_are_read_in_their_trajectorys_initial_scene():
    """The development set's reader knows where the trajectory put things, as it does in an episode."""
    from planner.goal.accuracy import valid_seen_items
    from planner.goal.scene import SceneTypes

    items = valid_seen_items()
    assert len(items) == 820 and all(isinstance(i["scene"], SceneTypes) for i in items)
    posed = [i for i in items if any(i["scene"].held_in(t) for t in ("Apple", "Knife", "Mug", "Pencil", "SoapBar"))]
    assert len(posed) > 100  # pickupables stand somewhere in every kind of room
    assert all(isinstance(i, dict) and "scene" not in i for i in valid_seen_items(placements=False))


def test_a_train_floor_plan_has_the_classes_alfreds_own_version_had_learned_from_the_mined_folds_only(monkeypatch):
    """ALFRED's FloorPlan401 had a metal cart that ai2thor 5.0.0's lacks: train texts about "the metal rack" are read
    (and mined) in a scene that has it. Only the mined folds' goals say what a floor plan had."""
    from planner.goal import mine

    assert "Cart" in mine.scene_types_of(["FloorPlan401"])["FloorPlan401"]
    assert "Cart" not in mine.scene_types_of(["FloorPlan401"], as_alfred_had_them=False)["FloorPlan401"]
    kept, bare = mine.scene_types_of(["FloorPlan401"])["FloorPlan401"], mine.scene_types_of(["FloorPlan401"], as_alfred_had_them=False)["FloorPlan401"]
    assert kept.placed == bare.placed and kept.placed and kept - bare == {"Cart"}  # the placements 5.0.0 gives stay
    held_out = [t for t in mine.load_train() if mine.fold_of(t["task"]) == mine.HELD_OUT]
    assert any(t["pddl_params"].get("parent_target") == "Cart" for t in held_out)
    mine.alfred_only_types.cache_clear()
    monkeypatch.setattr(mine, "load_train", lambda: held_out)  # only the held-out fold's goals: nothing is learned
    try:
        assert mine.alfred_only_types() == {}
    finally:
        mine.alfred_only_types.cache_clear()


def test_scene_folds_split_floor_plans_and_keep_every_trial_of_a_floor_plan_together():
    from planner.goal.mine import FOLDS, iter_annotations, load_train, scene_fold_of

    items = list(iter_annotations(load_train()))
    folds = {scene_fold_of(i["floor_plan"]) for i in items}
    assert folds == set(range(FOLDS))
    by_plan = {i["floor_plan"]: scene_fold_of(i["floor_plan"]) for i in items}
    assert all(scene_fold_of(fp) == f for fp, f in by_plan.items())  # a stable hash, not an order
    assert 0.1 < sum(1 for f in by_plan.values() if f == 0) / len(by_plan) < 0.3


def test_the_reader_reads_the_mined_products_of_the_models_directory(tmp_path, knowledge):
    """``use_models`` (or SDT_GOAL_MODELS) swaps every mined product; an absent product is an empty one."""
    from planner.goal.mine import load_statistics, models_dir, use_models
    from planner.goal.rank import load_rankers
    from planner.goal.readers import offline
    from planner.goal.shape import load_shape_model

    vendored = load_statistics()
    assert vendored["ambiguous_phrases"] and load_rankers() and load_shape_model(False) is not None
    (tmp_path / "alfred_train_goal_stats.json").write_text(json.dumps(
        {"ambiguous_phrases": {"zorp": {"Apple": 9}}, "excluded_scene_fold": 3}), encoding="utf-8")
    try:
        use_models(tmp_path)
        assert models_dir() == tmp_path
        assert offline._stats() == {"zorp": {"Apple": 9}}
        assert load_rankers() == {} and load_shape_model(False) is None
    finally:
        use_models(None)
    assert offline._stats() == vendored["ambiguous_phrases"] and load_rankers()


def test_mining_without_a_scene_fold_never_overwrites_the_vendored_products():
    from planner.goal.mine import main

    for argv in (["--exclude-scene-fold", "0"], ["--exclude-scene-fold", "7", "--out", "elsewhere"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2


def test_a_scene_fold_is_called_unseen_only_when_the_products_were_mined_without_it(tmp_path):
    from planner.goal.accuracy import scene_note
    from planner.goal.mine import use_models

    assert "IN-SAMPLE" in scene_note(0)  # the vendored products saw every train scene
    (tmp_path / "alfred_train_goal_stats.json").write_text(json.dumps({"ambiguous_phrases": {}, "excluded_scene_fold": 2}),
                                                           encoding="utf-8")
    try:
        use_models(tmp_path)
        assert "never mined" in scene_note(2) and "IN-SAMPLE" in scene_note(0)
    finally:
        use_models(None)


@pytest.mark.parametrize("text,types,goal", [
    ("Put a heated tray in the cabinet.", {"Plate", "Apple", "Mug", "Microwave", "Cabinet"}, ("Plate", ["Hot"], "Cabinet")),
    ("look at the disk under the lamp", {"CD", "Pen", "Book", "DeskLamp", "Desk"}, ("CD", [], None)),
    ("Slice a green vegetable and put it in the fridge.", {"Lettuce", "Apple", "Tomato", "Knife", "Fridge"},
     ("Lettuce", ["Sliced"], "Fridge")),
])
def test_a_word_no_label_covers_reads_the_object_it_stood_for_in_train(knowledge, text, types, goal):
    p = parse_goal(text, knowledge, types)
    assert (p.goal.object_type, p.goal.states, p.goal.destination_type) == goal
    assert any("read from the word" in n for n in p.notes)


def test_an_object_word_reads_only_a_class_the_scene_has_and_the_states_allow(knowledge):
    # "tray" stood for a Plate most often; with no Plate here the word gives nothing, and the goal is refused
    p = parse_goal("Put a heated tray in the cabinet.", knowledge, {"Apple", "Microwave", "Cabinet", "Book"})
    assert p.goal is None or p.goal.object_type != "Plate"
    # a navigation word stands for no object: the refusal still names what the scene offers
    p = parse_goal("Walk to the counter and turn around.", knowledge, {"Apple", "Mug", "CounterTop"})
    assert p.goal is None and "pickupable types in this scene" in p.notes[-1]


def test_object_words_are_mined_from_texts_that_name_no_pickupable_class(knowledge):
    from planner.goal.mine import mine_object_words

    def item(text, obj):
        return {"task_desc": text, "high_descs": [], "pddl_params": {"object_target": obj}}

    items = [item("heat the zorp", "Plate")] * 6 + [item("heat the plate", "Apple")] * 20 + [item("walk away", "Mug")] * 6
    got = mine_object_words(items, knowledge, min_support=5, min_lift=2.0)
    assert got["words"]["zorp"] == {"Plate": 6}
    assert "plate" not in got["words"]  # a text naming a pickupable class is not counted
    assert got["prior"] == {"Plate": 6, "Mug": 12}  # "heat" is a state label, so only "zorp"; "walk" and "away"


def test_a_place_word_no_label_covers_reads_the_destination_it_stood_for_in_train(knowledge):
    bathroom = {"SprayBottle", "SoapBar", "Toilet", "CounterTop", "SinkBasin", "GarbageCan", "Cabinet"}
    p = parse_goal("put a spray bottle on top of the water tank", knowledge, bathroom)
    assert (p.goal.object_type, p.goal.destination_type) == ("SprayBottle", "Toilet")
    assert any("read from the word 'tank'" in n for n in p.notes)
    # a receptacle the scene lacks is no reading: without a Toilet, "tank" gives nothing and the goal is refused
    p = parse_goal("put a spray bottle on top of the water tank", knowledge, bathroom - {"Toilet"})
    assert p.goal is None or p.goal.destination_type != "Toilet"


def test_a_place_phrase_that_names_a_receptacle_is_no_place_word(knowledge):
    from planner.goal.reader import Lexicon
    from planner.goal.readers.offline import _text, place_phrases

    t = _text(Lexicon.of(knowledge), "Put the spray bottle on the counter of the water tank, then on the flusher", knowledge)
    assert place_phrases(t, knowledge) == [["flusher"]]


def test_the_summary_word_for_the_object_comes_before_a_class_a_step_names_by_the_way(knowledge):
    scene = {"Book", "TissueBox", "Bed", "Desk", "Pen"}
    steps = ["Turn around and move to the long edge of the bed.", "Pick up the first textbook nearest to you.",
             "Turn around and move to the desk.", "Place the first textbook down on the desk to the left of the tissue box."]
    g = parse_goal("Move the two textbooks from the bed to the desk.", knowledge, scene, steps=steps).goal
    assert (g.object_type, g.destination_type) == ("Book", "Desk")


def test_a_class_a_step_picks_up_is_the_object_rather_than_one_it_walks_to(knowledge):
    scene = {"Book", "Pen", "Desk", "DeskLamp"}
    steps = ["Go to the desk with the book.", "Pick up the pen.", "Turn on the lamp."]
    p = parse_goal("Turn on the desk lamp while looking at something.", knowledge, scene, steps=steps)
    assert p.goal.object_type == "Pen" and any("a step picks it up" in n for n in p.notes)


def test_a_landmark_below_a_place_is_its_own_statistics_key():
    from planner.goal.reader import Mention
    from planner.goal.readers.offline import slot_keys

    sink = Mention(4, 5, "sink", "class", ("SinkBasin",))
    assert slot_keys(sink, None, "under") == ["@under sink", "sink"]
    assert slot_keys(sink, None, "beneath") == ["@under sink", "sink"]
    assert slot_keys(sink, None, "next") == ["@near sink", "sink"]
    assert slot_keys(sink, None, False) == ["sink"]


def test_a_landmark_key_that_always_meant_one_class_is_kept_when_mined(knowledge):
    """"@under sink" meant the Cabinet every time: unlike a phrase whose own class is always meant, it says something."""
    from planner.goal.mine import mine_slot_rates

    scene = {"FloorPlan401": {"Plunger", "Cabinet", "SinkBasin", "CounterTop", "Toilet"}}
    items = [{"task_desc": "Put the plunger under the sink.", "high_descs": [], "task_type": "pick_and_place_simple",
              "floor_plan": "FloorPlan401", "pddl_params": {"object_target": "Plunger", "parent_target": "Cabinet"}}] * 6
    rates = mine_slot_rates(items, knowledge, scene)
    assert rates["phrases"]["destination"]["@under sink"]["classes"] == {"Cabinet": [12, 12]}


def test_under_the_sink_reads_the_cabinet_there_and_next_to_it_the_counter(knowledge):
    from planner.goal.mine import scene_types_of

    bathroom = scene_types_of(["FloorPlan414"])["FloorPlan414"]
    assert parse_goal("Put the plunger under the sink.", knowledge, bathroom).goal.destination_type == "Cabinet"
    assert parse_goal("Put the soap next to the sink.", knowledge, bathroom).goal.destination_type == "CounterTop"


def test_word_slots_are_chosen_on_a_mined_fold_and_leave_the_vendored_products_alone(knowledge):
    from planner.goal.mine import iter_annotations, load_statistics, load_train, models_dir, scene_types_of, select_word_slots

    before, where = load_statistics(), models_dir()
    items = [i for i in iter_annotations(load_train(), folds=[1, 2]) if i["floor_plan"] in ("FloorPlan1", "FloorPlan401")]
    scores = select_word_slots(items, knowledge, scene_types_of(["FloorPlan1", "FloorPlan401"]), tune_folds=[1],
                               choices=[(), ("destination",)])
    assert set(scores) == {(), ("destination",)} and all(0.0 < a <= 1.0 for a in scores.values())
    assert models_dir() == where and load_statistics() == before


def test_the_word_weight_is_cross_validated_per_mode_on_mined_folds_only(knowledge):
    from planner.goal.mine import iter_annotations, load_statistics, load_train, models_dir, scene_types_of, select_word_weight

    before, where = load_statistics(), models_dir()
    items = [i for i in iter_annotations(load_train(), folds=[1, 2]) if i["floor_plan"] in ("FloorPlan1", "FloorPlan401")]
    scores = select_word_weight(items, knowledge, scene_types_of(["FloorPlan1", "FloorPlan401"]), tune_folds=[2],
                                choices=[1.0, 0.0])
    assert set(scores) == {1.0, 0.0} and all(0.0 < a <= 1.0 and 0.0 < b <= 1.0 for a, b in scores.values())
    assert models_dir() == where and load_statistics() == before


def test_a_carried_box_the_text_puts_the_object_in_is_the_container_where_train_put_the_goal_elsewhere(knowledge):
    from planner.goal.mine import scene_types_of
    from planner.goal.reader import goal_frame

    living_room = scene_types_of(["FloorPlan214"])["FloorPlan214"]
    p = parse_goal("Put the cell phone in the box.", knowledge, living_room)
    frame = goal_frame(p.goal)
    # the box holds the phone; the goal's place is the fixed receptacle train readings of "box" meant
    assert (frame["object"], frame["container"]) == ("CellPhone", "Box")
    assert frame["destination"] in living_room and "Pickupable" not in knowledge.affords(frame["destination"])
    assert any(n.startswith("container Box on the") for n in p.notes)


def test_only_a_carried_receptacle_that_takes_the_object_becomes_the_container(knowledge):
    from planner.goal.reader import Mention
    from planner.goal.readers.offline import _Cls, _container_left_in_place

    def cls(name):
        return _Cls(Mention(0, 1, name.lower(), "class", (name,)), name, None)

    assert _container_left_in_place(cls("Box"), cls("Sofa"), cls("CellPhone"), knowledge).cls == "Box"
    assert _container_left_in_place(cls("Pot"), cls("CounterTop"), cls("AppleSliced"), knowledge).cls == "Pot"
    assert _container_left_in_place(cls("Sofa"), cls("ArmChair"), cls("CellPhone"), knowledge) is None  # fixed: a destination
    assert _container_left_in_place(cls("Box"), cls("Box"), cls("CellPhone"), knowledge) is None  # the rates kept it
    assert _container_left_in_place(cls("Mug"), cls("CounterTop"), cls("Laptop"), knowledge) is None  # a mug takes no laptop


def test_each_word_counts_in_the_word_model_by_its_weight():
    from planner.goal.readers.offline import _log_score

    row = {"n": 10, "SprayBottle": 5, "SoapBottle": 5}
    spray, soap = {"docs": 10, "words": {"spray": 9}}, {"docs": 10, "words": {}}
    vocab = frozenset({"spray"})

    def lead(weight):
        doc = frozenset({"spray"})
        return _log_score(row, spray, "SprayBottle", doc, vocab, weight) - _log_score(row, soap, "SoapBottle", doc, vocab, weight)

    assert lead(0.0) == 0.0 < lead(0.15) < lead(1.0)
    assert abs(lead(1.0) - 0.15 ** -1 * lead(0.15)) < 1e-9  # the log likelihood scales with the weight


def test_the_whole_reader_is_cross_validated_on_folds_whose_products_never_saw_them(knowledge):
    from planner.goal.mine import cross_validate_products, iter_annotations, load_statistics, load_train, models_dir, scene_types_of

    before, where = load_statistics(), models_dir()
    plans = ("FloorPlan1", "FloorPlan401")
    items = [i for i in iter_annotations(load_train(), folds=[1, 2, 3]) if i["floor_plan"] in plans]
    got = cross_validate_products(items, knowledge, scene_types_of(plans), tune_folds=[3])
    assert list(got) == [3] and got[3]["n"] == sum(1 for i in items if i["fold"] == 3)
    assert 0 < got[3]["summary"] <= got[3]["n"] and 0 < got[3]["steps"] <= got[3]["n"]
    assert models_dir() == where and load_statistics() == before  # the vendored products were read again after
