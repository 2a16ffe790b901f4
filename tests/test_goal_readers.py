"""Goal readers: the offline reader's seven task types, steps, scene-aware words, refusals, the shared
validation, the reader registry, and the classes of goal-parse misses (each on a real annotation)."""
from __future__ import annotations

import pytest

from planner.goal import Goal, GoalError, Held, InReceptacle, State
from planner.goal.language import Near
from planner.goal.oracle import goal_from_pddl
from planner.goal.reader import (GoalParse, Lexicon, ReadFailure, UnreadableGoal, accuracy_report, compare_goals, miss_class,
                                 parse_goal, read_goal, words)
from planner.goal.readers.offline import located_compounds
from planner.goal.readers import get_reader, reader_names, register_reader
from planner.goal.validate import GoalRefused, RefusalKind, affordable_states, validate_goal
from planner.knowledge import Knowledge
from planner.solver import default_sdt
from sim.scenes import load_scene_metadata


@pytest.fixture(scope="module")
def k() -> Knowledge:
    return Knowledge.of(default_sdt())


def types(fp: str) -> set[str]:
    return {o["objectType"] for o in load_scene_metadata(fp)["objects"]}


# -- the seven task types, in words that are not ALFRED's ------------------------------------------
def test_a_count_word_gives_distinct_objects_in_one_receptacle(k):
    g = parse_goal("put two pencils in the drawer", k, types("FloorPlan301")).goal
    assert g == Goal.build({"o1": "Pencil", "o2": "Pencil", "r": "Drawer"}, [InReceptacle("o1", "r"), InReceptacle("o2", "r")])


def test_a_plural_object_noun_counts_as_two(k):
    """A plural counts two as often as train summaries meant two by it: "books" nearly always, "keys" (one key chain) not."""
    assert parse_goal("Put the CDs on the desk.", k, types("FloorPlan301")).goal.count("CD") == 2
    assert parse_goal("Put the CD on the desk.", k, types("FloorPlan301")).goal.count("CD") == 1
    assert parse_goal("Put the books on the bed.", k, types("FloorPlan301")).goal.count("Book") == 2
    assert parse_goal("Put the keys on the desk.", k, types("FloorPlan301")).goal.count("KeyChain") == 1
    # a word ending in s that is no plural of a label ("tennis"), or a plural after "a", is one object
    assert parse_goal("Put the tennis on the bed.", k, types("FloorPlan301")).goal.count("TennisRacket") == 1


def test_a_thing_located_on_a_place_is_the_compound_of_the_two(k):
    """"the lamp on the small table" is the table lamp (a DeskLamp), "the lamp on the floor" the floor lamp."""
    for where, lamp in (("that is on the small table", "DeskLamp"), ("on the floor", "FloorLamp"), ("sitting on the desk", "DeskLamp")):
        g = parse_goal(f"Examine a box by the light of the lamp {where}.", k, types("FloorPlan201")).goal
        assert [v.type for v in g.variables] == ["Box", lamp], where
    lex = Lexicon.of(k)
    text = "turn on the lamp on the couch"  # no "couch lamp" label: the lamp stays as named
    assert [m.names for m in located_compounds(lex.mentions(text), words(text), lex) if m.phrase == "lamp"] == \
        [m.names for m in lex.mentions(text) if m.phrase == "lamp"]


def test_the_head_of_a_measure_label_carries_its_number(k):
    """"bars of soap" is the label "bar of soap" in the plural: its number is on "bars", not on "soap"."""
    bathroom = types("FloorPlan417")
    assert parse_goal("Organize the bars of soap on top of the toilet.", k, bathroom).goal.count("SoapBar") == 2
    assert parse_goal("Put the bar of soap on top of the toilet.", k, bathroom).goal.count("SoapBar") == 1
    assert parse_goal("Put a bar of soap on top of the toilet.", k, bathroom).goal.count("SoapBar") == 1


def test_an_of_phrase_inverts_a_compound_label_and_nothing_else(k):
    """"a bottle of cleaning spray" is a spray bottle; "a pot of water" no watering pot, "the knife of the table"
    no table knife, and "a loaf of cold bread" stays cold."""
    bathroom = types("FloorPlan418")
    assert parse_goal("Place a bottle of cleaning spray on the toilet.", k, bathroom).goal.object_type == "SprayBottle"
    assert parse_goal("Put two bottles of spray on the toilet.", k, bathroom).goal.count("SprayBottle") == 2
    assert parse_goal("Put a roll of toilet paper on the toilet.", k, None).goal.object_type == "ToiletPaperRoll"
    assert parse_goal("Put a clean pot of water on a shelf.", k, None).goal.object_type == "Pot"
    assert parse_goal("Put the knife of the table in the sink.", k, None).goal.object_type == "Knife"
    cold = parse_goal("Place a loaf of cold bread on a table.", k, None).goal
    assert cold.object_type == "Bread" and "Cold" in cold.states


def test_a_state_said_of_the_object_picks_a_class_its_phrase_names_that_can_be_so(k):
    """"a rinsed towel": the scene's hand towel is never cleaned, the rag ALFRED's annotators also call a towel is."""
    bathroom = types("FloorPlan413")
    assert {"HandTowel", "Cloth"} <= set(bathroom)
    g = parse_goal("Place a rinsed towel in a tub.", k, bathroom).goal
    assert g is not None and g.object_type == "Cloth" and "Clean" in g.states
    assert parse_goal("Place a towel in a tub.", k, bathroom).goal.object_type == "HandTowel"  # nothing said of it


def test_a_grocers_apostrophe_is_a_plural_and_a_possessive_is_not(k):
    assert parse_goal("put candle's into the cabinet", k, types("FloorPlan401")).goal.count("Candle") == 2
    assert parse_goal("put the candle's wick in the cabinet", k, types("FloorPlan401")).goal.count("Candle") == 1


def test_a_plural_counts_by_the_label_it_was_read_from_after_a_re_read(k):
    """"pans" first resolves to Pot in a scene with both, the train rates re-read it as Pan: still a plural of a label."""
    assert parse_goal("Place the pans on the counter", k, types("FloorPlan1")).goal.count("Pan") == 2


def test_examine_under_the_lamp_is_holding_it_while_the_lamp_is_on(k):
    g = parse_goal("examine the book under the lamp", k, types("FloorPlan301")).goal
    assert g == Goal.build({"o": "Book", "l": "DeskLamp"}, [Held("o"), State("l", "On"), Near("l")])


def test_a_lamp_named_by_its_label_is_the_light_rather_than_a_generic_light(k):
    scene = types("FloorPlan205")
    assert {"DeskLamp", "FloorLamp"} <= scene
    g = parse_goal("Examine the box under the light of the table lamp", k, scene).goal
    assert {v.type for v in g.variables} == {"Box", "DeskLamp"}


def test_the_light_of_a_lamp_is_the_lamp_the_scene_has(k):
    scene = (types("FloorPlan301") - {"DeskLamp"}) | {"FloorLamp"}
    g = parse_goal("Look at a watch by the light of a lamp.", k, scene).goal
    assert {v.type for v in g.variables} == {"Watch", "FloorLamp"}


def test_a_container_carried_onto_a_receptacle(k):
    g = parse_goal("put a potato in a bowl and put the bowl in the fridge", k, types("FloorPlan1")).goal
    assert g == Goal.build({"o": "Potato", "m": "Bowl", "r": "Fridge"}, [InReceptacle("o", "m"), InReceptacle("m", "r")])


def test_a_container_with_the_object_in_it(k):
    g = parse_goal("Place a bowl with a spoon in it on the table", k, types("FloorPlan1")).goal
    assert (g.object_type, g.var("m").type, g.destination_type) == ("Spoon", "Bowl", "DiningTable")


def test_a_container_the_object_is_put_in_afterwards(k):
    """"put a credit card in it": the object is the card, not the box (with nothing else named, the box is where it goes)."""
    g = parse_goal("Fetch a cardboard box and place a credit card in it.", k, types("FloorPlan301")).goal
    assert (g.object_type, g.destination_type) == ("CreditCard", "Box")


def test_a_step_names_the_container_with_the_object_in_it(k):
    steps = ["Pick up the knife.", "Slice the apple.", "Put the knife in the bowl.", "Pick up the bowl.",
             "Place the bowl with the apple in the fridge."]
    g = parse_goal("Put a sliced apple in the fridge.", k, types("FloorPlan1"), steps=steps).goal
    assert (g.object_type, g.var("m").type, g.destination_type) == ("Apple", "Bowl", "Fridge")


@pytest.mark.parametrize("text,goal", [
    ("Microwave a slice of potato, then leave it in the sink", ("Potato", ["Hot", "Sliced"], "SinkBasin")),
    ("Cut up an apple, microwave a piece, and put it on the counter", ("Apple", ["Hot", "Sliced"], "CounterTop")),
    ("refrigerate the apple and put it on the table", ("Apple", ["Cold"], "DiningTable")),
    ("Rinse the mug and put it in the coffee machine", ("Mug", ["Clean"], "CoffeeMachine")),
])
def test_an_appliance_or_state_verb_means_its_rule(k, text, goal):
    g = parse_goal(text, k, types("FloorPlan1")).goal
    assert (g.object_type, g.states, g.destination_type) == goal


def test_an_appliance_named_as_a_verb_reads_its_rule_from_the_sdt(k):
    """'microwave' is no state label: the state comes from the rule placed in the class so labelled."""
    from planner.goal.reader import Lexicon

    assert not [m for m in Lexicon.of(k).mentions("microwave") if m.kind == "state"]
    assert parse_goal("microwave the egg and put it in the fridge", k).goal.states == ["Hot"]
    assert parse_goal("put the egg in the microwave", k).goal.states == []  # a place, not a verb


def test_a_toggle_goal_without_a_pickupable_object(k):
    assert parse_goal("turn on the desk lamp", k, types("FloorPlan301")).goal == Goal.build({"o": "DeskLamp"}, [State("o", "On")])


# -- steps and the scene ----------------------------------------------------------------------------
def test_the_steps_name_the_object_the_summary_leaves_out(k):
    steps = ["Turn left and face the dresser.", "Pick up the alarm clock from the dresser.", "Turn the lamp on."]
    assert parse_goal("Turn on the desk lamp.", k, types("FloorPlan301")).goal.object_type == "DeskLamp"
    g = parse_goal("Turn on the desk lamp.", k, types("FloorPlan301"), steps=steps).goal
    assert g == Goal.build({"o": "AlarmClock", "l": "DeskLamp"}, [Held("o"), State("l", "On"), Near("l")])


def test_the_steps_decide_an_ambiguous_head_noun(k):
    scene = types("FloorPlan1")
    assert {"Knife", "ButterKnife"} <= scene
    # alone, "knife" is what ALFRED's train annotators meant where both were there, given the words: a rinsed
    # knife for a drawer was the Knife more often
    p = parse_goal("Place a rinsed knife inside a drawer.", k, scene)
    assert p.goal.object_type == "Knife" and any("the words" in n for n in p.notes)
    steps = ["Pick up the bread knife.", "Rinse the bread knife in the sink.", "Put the knife in the drawer."]
    assert parse_goal("Place a rinsed knife inside a drawer.", k, scene, steps=steps).goal.object_type == "Knife"
    assert parse_goal("Place a rinsed knife inside a drawer.", k, scene, steps=["Pick up the butter knife."]).goal.object_type \
        == "ButterKnife"


def test_two_placements_in_the_steps_count_two_objects(k):
    steps = ["Pick up the candle.", "Put the candle in the cabinet.", "Pick up the candle on the toilet.", "Put the candle in the cabinet."]
    assert parse_goal("Put the candle in the cabinet", k, types("FloorPlan401")).goal.count("Candle") == 1
    assert parse_goal("Put the candle in the cabinet", k, types("FloorPlan401"), steps=steps).goal.count("Candle") == 2


def test_the_steps_say_what_a_named_container_carries(k):
    steps = ["Pick up the remote control.", "Put the remote control in the box on the couch.", "Pick up the box.",
             "Put the box on the armchair."]
    g = parse_goal("Put a box in a chair.", k, types("FloorPlan201"), steps=steps).goal
    assert (g.object_type, g.var("m").type) == ("RemoteControl", "Box")


def test_a_state_the_steps_carry_out(k):
    steps = ["Pick up the apple.", "Put the apple in the fridge, then take it out.", "Put the apple on the counter."]
    assert parse_goal("Put an apple on the counter.", k, types("FloorPlan1")).goal.states == []
    assert parse_goal("Put an apple on the counter.", k, types("FloorPlan1"), steps=steps).goal.states == ["Cold"]


def test_a_landmark_only_locates_the_destination(k):
    g = parse_goal("Put a spoon on the counter next to the sink.", k, types("FloorPlan1")).goal
    assert g.destination_type == "CounterTop"
    steps = ["Pick up the plunger.", "Open the cabinet under the sink and put the plunger in the cabinet."]
    # FloorPlan402 has cabinets (FloorPlan401 has none: there the train rates read "cabinet" as its Shelf)
    assert parse_goal("Put the plunger under the sink.", k, types("FloorPlan402"), steps=steps).goal.destination_type == "Cabinet"


def test_a_destination_reads_as_the_class_its_phrase_meant_in_train_among_the_rivals_present(k):
    """Train folds 1-4: where a CoffeeTable and a SideTable were both there, "table" meant the CoffeeTable more often."""
    from planner.goal.readers.offline import OfflineReader

    scene = types("FloorPlan202")
    assert scene & {"CoffeeTable", "Desk", "DiningTable", "Dresser", "SideTable"} == {"CoffeeTable", "SideTable"}
    p = parse_goal("Put a credit card down on a table.", k, scene)
    assert p.goal.destination_type == "CoffeeTable"
    assert p.slots["destination"] == ["tabl"] and any("train readings of 'table'" in n for n in p.notes)
    without = parse_goal("Put a credit card down on a table.", k, scene, reader=OfflineReader(learned_slots=()))
    assert without.goal.destination_type == "SideTable"


def test_a_noun_compound_names_its_last_noun(k):
    assert parse_goal("Put a pen in the desk drawer.", k, types("FloorPlan301")).goal.destination_type == "Drawer"
    assert parse_goal("Put a cup in the sink cabinet.", k, types("FloorPlan1")).goal.destination_type == "Cabinet"
    # a pickupable first noun is the object ("the toilet paper tube"), a label of the first class keeps it ("bath tub basin")
    assert parse_goal("Put a toilet paper tube on the toilet.", k, types("FloorPlan402")).goal.object_type == "ToiletPaper"
    assert parse_goal("put two soap bars in bath tub basin", k, types("FloorPlan402")).goal.destination_type == "BathtubBasin"
    # a comma ends the compound: "slice a tomato, microwave it" still names the tomato
    assert parse_goal("Slice a tomato, microwave it, and bring it to a table.", k, types("FloorPlan17")).goal.object_type == "Tomato"


@pytest.mark.parametrize("text,scene,frame", [
    ("Put toilet paper on the holder.", "FloorPlan402", ("ToiletPaper", "ToiletPaperHanger")),
    ("Throw away a spray bottle.", "FloorPlan402", ("SprayBottle", "GarbageCan")),
    ("Pick up a pillow and place it on a foot rest.", "FloorPlan201", ("Pillow", "Ottoman")),
])
def test_a_synonym_mined_from_train_summaries_names_its_class(k, text, scene, frame):
    """skos:altLabels with a provenance note (ontology/sdt-objects.ttl), counted on train folds 1-4 summaries."""
    g = parse_goal(text, k, types(scene)).goal
    assert (g.object_type, g.destination_type) == frame


def test_a_place_named_as_a_landmark_reads_as_what_train_meant_by_it(k):
    """"next to the sink" alone: train folds 1-4 put the object on the counter more often than in the basin."""
    p = parse_goal("Put a mug next to the sink.", k, types("FloorPlan1"))
    assert p.slots["destination"][0] == "@near sink" and p.goal.destination_type == "CounterTop"


def test_a_word_names_the_class_the_scene_has(k):
    g = parse_goal("Place a cell phone on a chair.", k, (types("FloorPlan201") - {"Chair"}) | {"ArmChair"}).goal
    assert g.destination_type == "ArmChair"


# -- refusals -----------------------------------------------------------------------------------------
def test_an_unreadable_instruction_names_the_words_and_the_nearest_readings(k):
    p = parse_goal("Put a chilled aple on the tabel", k, {"Apple", "Mug", "DiningTable"})
    assert p.goal is None and p.failure is ReadFailure.NO_OBJECT
    assert "'aple' (did you mean apple" in p.notes[-1] and "pickupable types in this scene: Apple, Mug" in p.notes[-1]
    with pytest.raises(UnreadableGoal) as e:
        read_goal("Put a chilled aple on the tabel", k)
    assert e.value.failure is ReadFailure.NO_OBJECT


def test_a_state_the_object_cannot_take_is_refused_with_the_reason(k):
    p = parse_goal("put a hot book on the desk", k, types("FloorPlan301"))
    assert p.goal is None and p.failure is ReadFailure.REFUSED and p.refused.kind is RefusalKind.UNAFFORDABLE_STATE
    assert "Book cannot be Hot" in p.notes[-1] and p.reading is not None


def test_a_descriptive_word_is_not_a_goal_state(k):
    g = parse_goal("Put an empty toilet paper roll on the toilet paper holder.", k).goal
    assert g is not None and "Empty" not in g.states


# -- the validation every reader goes through --------------------------------------------------------
def test_affordable_states_come_from_rules_and_action_effects(k):
    assert {"Hot", "Cold", "Clean", "Sliced"} <= set(affordable_states("Apple", k))
    assert "On" in affordable_states("DeskLamp", k) and "Hot" not in affordable_states("Book", k)


@pytest.mark.parametrize("goal,kind", [
    (Goal("Flarnbulator", ["Hot"], "Desk"), RefusalKind.UNKNOWN_CLASS),
    (Goal("Apple", ["Toasty"], "Desk"), RefusalKind.UNKNOWN_STATE),
    (Goal("Book", ["Cold"], "Desk"), RefusalKind.UNAFFORDABLE_STATE),
    (Goal("Apple", [], "Painting"), RefusalKind.NOT_A_RECEPTACLE),
])
def test_validation_refuses_with_a_typed_reason(k, goal, kind):
    with pytest.raises(GoalRefused) as e:
        validate_goal(goal, k)
    assert e.value.kind is kind and isinstance(e.value, GoalError)


class _FixedReader:
    name = "fixed"

    def __init__(self, goal: Goal | None = None) -> None:
        self.goal = goal or Goal("Book", ["Hot"], "Desk")

    def read(self, instruction, knowledge, scene_types=None, steps=()):
        return GoalParse(self.goal)


def test_a_users_reader_is_validated_like_the_offline_one(k):
    p = parse_goal("anything", k, reader=_FixedReader())
    assert p.goal is None and p.refused.kind is RefusalKind.UNAFFORDABLE_STATE


def test_readers_are_registered_by_name(k):
    assert get_reader().name == "offline" and {"offline", "claude"} <= set(reader_names())
    register_reader("fixed-test", __name__, "_FixedReader")
    try:
        assert parse_goal("anything", k, reader="fixed-test").goal is None
    finally:
        from planner.goal.readers import READERS

        READERS.pop("fixed-test")
    with pytest.raises(ValueError, match="unknown goal reader 'ofline'.*did you mean offline"):
        get_reader("ofline")


def test_a_clause_saying_where_the_object_stands_names_no_destination(k):
    scene = types("FloorPlan1")
    for text in ("Put the apple that is in the fridge on the counter.", "Put the apple that's in the fridge on the counter."):
        assert parse_goal(text, k, scene).goal.destination_type == "CounterTop", text
    assert parse_goal("Put the mug sitting on the counter in the sink.", k, scene).goal.destination_type == "SinkBasin"
    # a grocer's apostrophe is no "that's"
    assert parse_goal("Put two CD's in the drawer.", k, types("FloorPlan301")).goal.destination_type == "Drawer"


def test_handing_something_over_is_holding_it(k):
    assert parse_goal("Hand me the remote.", k, types("FloorPlan201")).goal == Goal.build({"o": "RemoteControl"}, [Held("o")])
    assert parse_goal("Give me a mug.", k, types("FloorPlan1")).goal == Goal.build({"o": "Mug"}, [Held("o")])


def test_a_number_before_the_pieces_counts_them(k):
    g = parse_goal("Slice an apple and put two slices in the fridge.", k, types("FloorPlan1")).goal
    assert g.count("Apple") == 2 and "Sliced" in g.states
    assert parse_goal("Slice an apple and put a slice in the fridge.", k, types("FloorPlan1")).goal.count("Apple") == 1


# -- whose goals: ALFRED's task prior, or a user's own words ------------------------------------------
def test_a_class_named_by_its_own_precise_label_is_never_re_read_as_another(k):
    """ALFRED's annotators called the pepper shaker "salt shaker" often enough for the train rates to prefer
    it; a text that says "salt shaker" in a scene with a salt shaker still means that one."""
    scene = types("FloorPlan1")
    assert {"SaltShaker", "PepperShaker"} <= scene
    assert parse_goal("Put the salt shaker next to the stove.", k, scene).goal.object_type == "SaltShaker"
    assert parse_goal("Put the pepper shaker in the drawer.", k, scene).goal.object_type == "PepperShaker"


def test_a_handful_of_train_readings_does_not_outweigh_the_label_of_a_class_alfred_never_meant(k):
    """No ALFRED goal has a paper towel roll: two noisy train readings of the phrase (a WineBottle, a Pot) are
    no habit, and the SDT's label decides."""
    scene = types("FloorPlan1")
    for text in ("Put the paper towel roll on the counter top.", "put the roll of paper towels on the counter"):
        assert parse_goal(text, k, scene).goal.object_type == "PaperTowelRoll", text
    assert parse_goal("Put the bread knife in the sink.", k, types("FloorPlan29")).goal.object_type == "Knife"


@pytest.mark.parametrize("scene,text,alfred,open_", [
    # ALFRED's annotators said "microwave" for the side table it stands on here; the user means the oven
    ("FloorPlan21", "Put the apple in the microwave.", "a Apple in a SideTable", "a Apple in a Microwave"),
    # no ALFRED goal is in a toaster or a plate left where it is
    ("FloorPlan1", "Put a slice of bread in the toaster.", "a Hot Sliced Bread in a CounterTop", "a Sliced Bread in a Toaster"),
    ("FloorPlan1", "Put the apple on the plate.", "a Apple in a Plate and a Plate in a Shelf", "a Apple in a Plate"),
    # ALFRED's seven task types have no state beside a container; a user's goal keeps the cold it asks for
    ("FloorPlan1", "put a cold slice of tomato in a bowl and put the bowl on the counter",
     "a Sliced Tomato in a Bowl and a Bowl in a CounterTop", "a Cold Sliced Tomato in a Bowl and a Bowl in a CounterTop"),
])
def test_the_open_reader_reads_a_users_words_where_the_alfred_prior_reads_an_annotators(k, scene, text, alfred, open_):
    assert parse_goal(text, k, types(scene)).goal.describe() == alfred
    assert parse_goal(text, k, types(scene), reader="offline-open").goal.describe() == open_


def test_the_open_reader_still_chooses_among_the_classes_a_word_may_name(k):
    """"a table" in a room with a coffee table and a side table is one of the two, by the train rates."""
    from planner.goal.readers.offline import OfflineReader

    scene = types("FloorPlan202")
    assert parse_goal("Put a credit card down on a table.", k, scene, reader="offline-open").goal.destination_type == "CoffeeTable"
    assert get_reader("offline-open").name == "offline-open" and OfflineReader(prior="open").open
    with pytest.raises(ValueError, match="unknown goal prior 'users'.*alfred, open"):
        OfflineReader(prior="users")


# -- miss classes, each on an annotation of valid_seen ------------------------------------------------
@pytest.mark.parametrize("text,task_type,params,scene,cls", [
    # the annotation never says the apple was cooled
    ("Get an apple and place it on the counter", "pick_cool_then_place_in_recep",
     {"object_target": "Apple", "parent_target": "CounterTop"}, "FloorPlan1", "missing state"),
    # no object is named, so the lamp's own state is read as the goal
    ("Turn on the living room lamp.", "look_at_obj_in_light",
     {"object_target": "KeyChain", "toggle_target": "FloorLamp"}, "FloorPlan204", "extra state"),
    # "spoon" names ALFRED's Ladle here
    ("Place a rinsed spoon on a counter.", "pick_clean_then_place_in_recep",
     {"object_target": "Ladle", "parent_target": "CounterTop"}, "FloorPlan1", "object"),
    # the summary names a landmark, the target is the cabinet under it
    ("Put the plunger under the sink.", "pick_and_place_simple",
     {"object_target": "Plunger", "parent_target": "Cabinet"}, "FloorPlan401", "destination"),
    # "watches" for one watch... the task moves two
    ("Put a watch on the TV stand.", "pick_two_obj_and_place",
     {"object_target": "Watch", "parent_target": "Dresser"}, "FloorPlan201", "count"),
    # a look task annotated as a placing task
    ("Put a CD on a desk", "look_at_obj_in_light", {"object_target": "CD", "toggle_target": "DeskLamp"}, "FloorPlan301", "held"),
    # "a small lamp" where a DeskLamp and a FloorLamp are both there: in train, "lamp" meant the FloorLamp more often
    ("Examine a statue by the light of a small lamp.", "look_at_obj_in_light",
     {"object_target": "Statue", "toggle_target": "DeskLamp"}, "FloorPlan216", "light"),
    # the container is not mentioned
    ("Put a spoon on the counter.", "pick_and_place_with_movable_recep",
     {"object_target": "Spoon", "mrecep_target": "Cup", "parent_target": "CounterTop"}, "FloorPlan1", "container"),
    # no object at all: "game" is no label, and no train text without a class label used it for one
    ("Move a game from the bed to the bedside table", "pick_and_place_simple",
     {"object_target": "Book", "parent_target": "SideTable"}, "FloorPlan329", "no goal"),
])
def test_each_miss_class_on_an_example(k, text, task_type, params, scene, cls):
    oracle = goal_from_pddl(params, task_type, k)
    diffs = compare_goals(parse_goal(text, k, types(scene)).goal, oracle)
    assert cls in {miss_class(d) for d in diffs}, diffs


def test_a_miss_whose_alfred_class_no_text_names_is_counted_apart(k):
    """"the shelf" names no Cart: the reading can only guess it; "the cart" names it, so missing it is a misreading."""
    from planner.goal.reader import _gold_unnamed

    oracle = goal_from_pddl({"object_target": "Candle", "parent_target": "Cart"}, "pick_and_place_simple", k)
    read = goal_from_pddl({"object_target": "Candle", "parent_target": "Shelf"}, "pick_and_place_simple", k)
    lex = Lexicon.of(k)
    assert _gold_unnamed(read, oracle, ["Put a candle on the shelf."], lex, k)
    assert not _gold_unnamed(read, oracle, ["Put a candle on the shelf.", "Place the candle on the cart."], lex, k)
    assert not _gold_unnamed(oracle, oracle, ["Put a candle on the shelf."], lex, k)  # no class is wrong
    items = [{"task_desc": "Put a candle on the shelf.", "pddl_params": {"object_target": "Candle", "parent_target": "Cart"},
              "task_type": "pick_and_place_simple", "floor_plan": "FloorPlan401"}]
    assert accuracy_report(items, k, {"FloorPlan401": types("FloorPlan401")})["gold_unnamed"] == 1


def test_a_final_e_does_not_make_a_word_another_label(k):
    """"tube" is no "tub": only the stemmer's dropped "e" made them one."""
    g = parse_goal("Put a toilet paper tube on the toilet.", k, types("FloorPlan401")).goal
    assert g.object_type == "ToiletPaper" and g.destination_type == "Toilet"
    assert parse_goal("Put the soap in the tub.", k, types("FloorPlan401")).goal.destination_type == "BathtubBasin"
    assert parse_goal("Put a sliced apple in the fridge.", k, types("FloorPlan1")).goal.states == ["Sliced"]


# -- where things stand in the scene -------------------------------------------------------------
def _knife_scene(knife_at: str, butter_knife_at: str):
    from planner.goal.scene import SceneTypes

    return SceneTypes(types("FloorPlan3"), {"Knife": {knife_at}, "ButterKnife": {butter_knife_at}})


def test_the_class_that_stands_where_a_step_picks_the_object_up_is_read(k):
    """"knife" names Knife and ButterKnife in FloorPlan3; the one on the counter is the one meant."""
    steps = ["Pick up the knife from the counter.", "Put the knife in the sink."]
    on_counter = parse_goal("Put a knife in the sink.", k, _knife_scene("CounterTop", "Drawer"), steps=steps)
    assert on_counter.goal.object_type == "Knife"
    assert any("stands where the texts say" in n for n in on_counter.notes)
    in_drawer = parse_goal("Put a knife in the sink.", k, _knife_scene("Drawer", "CounterTop"), steps=steps)
    assert in_drawer.goal.object_type == "ButterKnife"


def test_where_the_object_stood_is_the_first_place_a_text_takes_it_from(k):
    """Taking the knife back out of the sink after washing it says nothing of where it stood (valid_seen FloorPlan16)."""
    from planner.goal.scene import SceneTypes

    scene = SceneTypes(types("FloorPlan16"), {"ButterKnife": {"CounterTop", "Drawer"}, "Knife": {"Drawer", "SinkBasin"}})
    steps = ["Pick up the knife on the counter.", "Wash the knife in the sink and remove it.", "Place the knife on the kitchen table."]
    p = parse_goal("To wash a knife and place it on the kitchen table.", k, scene, steps=steps)
    assert p.goal.object_type == "ButterKnife" and any("stands where the texts say" in n for n in p.notes)


def test_the_class_with_an_instance_by_the_landmark_a_pick_names_is_read(k):
    """"the knife to the right of the toaster" (paper task 3, FloorPlan30): the butter knife stands by the toaster."""
    from planner.goal.scene import SceneTypes

    here = types("FloorPlan30")
    placed = {"Knife": {"CounterTop"}, "ButterKnife": {"CounterTop"}}
    by_toaster = SceneTypes(here, placed, positions={"Knife": [(1.3, 0.9, 0.0)], "ButterKnife": [(0.35, 0.9, 0.1)],
                                                     "Toaster": [(0.0, 0.9, 0.0)]})
    steps = ["Walk to the counter ahead with the toaster.", "Pick up the knife to the right of the toaster on the counter.",
             "Rinse the knife in the sink.", "Put the rinsed knife inside the far right drawer."]
    p = parse_goal("Place a rinsed knife inside a drawer.", k, by_toaster, steps=steps)
    assert p.goal.object_type == "ButterKnife" and any("from the Toaster" in n for n in p.notes)
    # both as near: the reading stays; so it does where positions are not known
    even = SceneTypes(here, placed, positions={"Knife": [(0.4, 0.9, 0.0)], "ButterKnife": [(0.35, 0.9, 0.1)],
                                               "Toaster": [(0.0, 0.9, 0.0)]})
    plain = parse_goal("Place a rinsed knife inside a drawer.", k, SceneTypes(here, placed), steps=steps).goal.object_type
    assert parse_goal("Place a rinsed knife inside a drawer.", k, even, steps=steps).goal.object_type == plain
    # only the first pick of the object locates it: a later one takes it from where a step put it
    late = ["Pick up the knife.", "Rinse the knife in the sink.", "Pick up the knife next to the toaster."]
    assert parse_goal("Place a rinsed knife inside a drawer.", k, by_toaster, steps=late).goal.object_type == \
        parse_goal("Place a rinsed knife inside a drawer.", k, SceneTypes(here, placed), steps=late).goal.object_type


def test_the_lamp_a_text_locates_by_a_landmark_is_the_one_standing_by_it(k):
    """"turn on the lamp next to the couch" (valid_seen FloorPlan216): the lamp class with an instance by the sofa."""
    from planner.goal.reader import goal_frame
    from planner.goal.scene import SceneTypes

    here = types("FloorPlan216")
    text = "To pick up the statue and turn on the lamp next to the couch."
    for near, far in (("DeskLamp", "FloorLamp"), ("FloorLamp", "DeskLamp")):
        scene = SceneTypes(here, positions={near: [(1.0, 0.0, 0.0)], far: [(5.0, 0.0, 0.0)], "Sofa": [(0.0, 0.0, 0.0)]})
        assert goal_frame(parse_goal(text, k, scene).goal)["light"] == f"{near}:On"


def test_the_scene_a_reader_gets_knows_where_instances_stand():
    from planner.goal.scene import SceneTypes
    from planner.knowledge import ObjState, SceneState
    import pickle

    s = SceneState({"k": ObjState("k", "Knife", pos=(0.0, 0.0, 0.0)), "t": ObjState("t", "Toaster", pos=(0.3, 0.0, 0.4))}).goal_scene()
    assert s.distance("Knife", "Toaster") == 0.5 and s.distance("Knife", "Apple") is None
    assert pickle.loads(pickle.dumps(s)).distance("Knife", "Toaster") == 0.5
    fixed = SceneTypes.of_objects(load_scene_metadata("FloorPlan30")["objects"], fixed_only=True)
    assert fixed.distance("Knife", "Toaster") is None and fixed.distance("Toaster", "Sink") is not None


def test_a_plain_set_of_types_or_a_place_no_candidate_stands_in_leaves_the_reading(k):
    steps = ["Pick up the knife from the counter.", "Put the knife in the sink."]
    plain = parse_goal("Put a knife in the sink.", k, types("FloorPlan3"), steps=steps).goal
    elsewhere = parse_goal("Put a knife in the sink.", k, _knife_scene("Drawer", "Cabinet"), steps=steps).goal
    assert plain.object_type == elsewhere.object_type
    # "put the knife on the counter" says where it goes, not where it stood
    put = parse_goal("Put a knife in the sink.", k, _knife_scene("CounterTop", "Drawer"),
                     steps=["Go to the sink.", "Put the knife on the counter."]).goal
    assert put.object_type == plain.object_type


def test_only_a_class_of_the_read_ones_kind_can_stand_in_for_it(k):
    """A watering can picked up from the floor stays one: the garbage can there cannot be picked up."""
    from planner.goal.scene import SceneTypes

    here = types("FloorPlan3") | {"WateringCan", "GarbageCan"}
    scene = SceneTypes(here, {"GarbageCan": {"Floor"}, "WateringCan": {"Floor"}})
    steps = ["Walk to the watering can on the floor.", "Pick up the watering can from the floor.", "Put it in the sink."]
    g = parse_goal("Put a watering can in the sink.", k, scene, steps=steps)
    assert g.goal.object_type == "WateringCan" and not any("rather than" in n for n in g.notes)
    lone = SceneTypes(here, {"GarbageCan": {"Floor"}})  # the watering can stands elsewhere: still no garbage can
    assert parse_goal("Put a watering can in the sink.", k, lone, steps=steps).goal.object_type == "WateringCan"


def test_a_source_in_the_summary_picks_the_container_class_standing_there(k):
    from planner.goal.scene import SceneTypes

    scene = SceneTypes(types("FloorPlan3"), {"Pan": {"CounterTop"}, "Pot": {"StoveBurner"}})
    assert parse_goal("Put the pan from the stove on the table.", k, scene).goal.object_type == "Pot"


def test_a_count_the_read_class_cannot_meet_reads_the_rival_the_scene_has_enough_of(k):
    """"two knives" in FloorPlan18 (valid_seen: one ButterKnife, two Knives) is the Knives; unknown counts leave the reading."""
    from planner.goal.scene import SceneTypes

    here = types("FloorPlan18")
    plain = parse_goal("Put two knives in a drawer.", k, SceneTypes(here)).goal
    assert plain.object_type == "ButterKnife"  # the train statistics' reading, where nothing says how many there are
    two_knives = parse_goal("Put two knives in a drawer.", k, SceneTypes(here, counts={"Knife": 2, "ButterKnife": 1}))
    assert two_knives.goal.object_type == "Knife" and two_knives.goal.count("Knife") == 2
    assert any("the goal needs 2" in n for n in two_knives.notes)
    neither = parse_goal("Put two knives in a drawer.", k, SceneTypes(here, counts={"Knife": 1, "ButterKnife": 1})).goal
    assert neither.object_type == "ButterKnife"  # no rival does better: the planner's refusal will say why
    one = parse_goal("Put a knife in a drawer.", k, SceneTypes(here, counts={"Knife": 1, "ButterKnife": 2})).goal
    assert one.object_type == parse_goal("Put a knife in a drawer.", k, SceneTypes(here)).goal.object_type  # one is met by either


def test_a_destination_the_scene_lacks_gives_way_to_the_receptacle_the_texts_point_at(k):
    """FloorPlan2 has no Shelf: the counter the steps put the mug on is the only place the goal can mean."""
    here = types("FloorPlan2")
    assert "Shelf" not in here
    steps = ["Pick up the mug from the sink.", "Put the mug on the counter to the left of the stove."]
    p = parse_goal("Put a mug on the shelf.", k, here, steps=steps)
    assert p.goal.destination_type == "CounterTop" and any("the scene has no Shelf" in n for n in p.notes)
    # with no receptacle of the scene in the texts the reading stays, and the planner's refusal names the missing Shelf
    assert parse_goal("Put a mug on the shelf.", k, here).goal.destination_type == "Shelf"


def test_a_put_whose_place_no_label_names_goes_where_the_agent_went_for_it(k):
    """"the flusher" is no label: the toilet the step before walks to is where the soap goes."""
    steps = ["Go to the sink.", "Pick up the soap in the sink.", "Turn around and go to the toilet.", "Put the soap on the flusher."]
    p = parse_goal("Put the soap on the flusher.", k, types("FloorPlan417"), steps=steps)
    assert p.goal is not None and p.goal.destination_type == "Toilet"
    # the summary alone names no place by a label: without the train statistics nothing is read, with them the word
    from planner.goal.readers.offline import OfflineReader

    assert parse_goal("Put the soap on the flusher.", k, types("FloorPlan417"), reader=OfflineReader(use_statistics=False)).goal is None
    alone = parse_goal("Put the soap on the flusher.", k, types("FloorPlan417"))
    assert alone.goal.destination_type == "Toilet" and any("from the word 'flusher'" in n for n in alone.notes)
    # a pronoun for a receptacle of the same step: "open the cupboard and place the plate in it"
    steps = ["Walk to the table.", "Pick up the plate.", "Walk to the other side of the room.", "Open the cupboard and place the plate in it."]
    assert parse_goal("Put away the plate.", k, types("FloorPlan27"), steps=steps).goal.destination_type == "Cabinet"
    # the last put is read before an earlier step's "move left ... the microwave" (paper task 10)
    steps = ["Walk to the coffee maker.", "Get the dirty mug from under the coffee maker's spout.",
             "Turn left and walk to the counter then move left until you're facing the spot between the microwave and sink.",
             "Wash the mug off in the sink then pick it back up.", "Walk back to the coffee maker.",
             "Put the mug back where you got it from."]
    assert parse_goal("Put a clean mug under the coffee maker.", k, types("FloorPlan26"), steps=steps).goal.destination_type \
        == "CoffeeMachine"


def test_an_object_put_back_goes_where_it_came_from(k):
    """"put it back": the source the text names, else where the scene's instances of the final class stand."""
    from planner.goal.scene import SceneTypes

    here = types("FloorPlan26")
    g = parse_goal("Take the mug from the coffee machine, wash it, then put it back.", k, here).goal
    assert g.destination_type == "CoffeeMachine" and g.states == ["Clean"]
    scene = SceneTypes(here, {"Knife": {"Drawer", "Floor"}, "ButterKnife": {"CounterTop"}})
    g = parse_goal("Wash a knife and put it back.", k, scene).goal  # the place follows the class read last
    assert (g.object_type, g.destination_type) in {("Knife", "Drawer"), ("ButterKnife", "CounterTop")}
    assert parse_goal("Wash a knife and put it back.", k, here).goal.destination_type is None  # nothing says where
    assert parse_goal("Walk back to the sink with the knife.", k, here).goal.destination_type == "SinkBasin"  # no put back


def test_the_scene_of_an_episode_counts_its_instances_and_a_floor_plans_does_not():
    from planner.goal.scene import SceneTypes
    from planner.knowledge import ObjState, SceneState

    s = SceneState({"a": ObjState("a", "Knife"), "b": ObjState("b", "Knife"), "c": ObjState("c", "CounterTop")}).goal_scene()
    assert (s.count("Knife"), s.count("CounterTop"), s.count("Apple")) == (2, 1, 0)
    fixed = SceneTypes.of_objects(load_scene_metadata("FloorPlan18")["objects"], fixed_only=True)
    assert fixed.count("Knife") is None
    import pickle

    assert pickle.loads(pickle.dumps(s)).count("Knife") == 2


def test_the_scene_a_reader_gets_in_an_episode_knows_where_things_stand_transitively():
    from planner.knowledge import ObjState, SceneState

    s = SceneState({"k": ObjState("k", "Knife", parents=["b"]), "b": ObjState("b", "Bowl", parents=["c"]),
                    "c": ObjState("c", "CounterTop")})
    g = s.goal_scene()
    assert set(g) == {"Knife", "Bowl", "CounterTop"} and g.held_in("Knife") == {"Bowl", "CounterTop"}
    import pickle

    assert pickle.loads(pickle.dumps(g)).held_in("Bowl") == {"CounterTop"}


def _lamp_room():
    from planner.goal.mine import scene_types_of

    return scene_types_of(["FloorPlan218"])["FloorPlan218"]  # a DeskLamp on a SideTable, a FloorLamp on the floor


LAMP_SUMMARY = "Pick up the pillow and turn on the lamp."


@pytest.mark.parametrize("steps", [["Walk to the side table.", "Turn on the lamp."],  # where the agent went
                                   ["Walk across the room.", "Turn the lamp on that is on the side table."]])  # where it stands
def test_the_lamp_is_the_one_standing_where_the_steps_take_the_agent_or_say_it_stands(k, steps):
    steps = ["Pick up the pillow from the sofa.", *steps]
    plain = parse_goal(LAMP_SUMMARY, k, set(_lamp_room()), steps=steps).goal
    placed = parse_goal(LAMP_SUMMARY, k, _lamp_room(), steps=steps)
    assert plain.var("l").type == "FloorLamp" and placed.goal.var("l").type == "DeskLamp"
    assert any("stands where the texts put the lamp" in n for n in placed.notes)


def test_a_lamp_named_precisely_or_a_verb_that_only_looks_like_a_place_keeps_the_reading(k):
    named = parse_goal("Pick up the pillow and turn on the floor lamp.", k, _lamp_room(),
                       steps=["Pick up the pillow from the sofa.", "Walk to the side table.", "Turn on the lamp."]).goal
    assert named.var("l").type == "FloorLamp"
    steps = ["Pick up the pillow from the sofa.", "Go left to stand in front of the lamp.", "Turn on the lamp."]
    assert parse_goal(LAMP_SUMMARY, k, _lamp_room(), steps=steps).goal == parse_goal(LAMP_SUMMARY, k, set(_lamp_room()), steps=steps).goal


def test_train_scenes_know_only_where_the_fixed_objects_stand():
    room = _lamp_room()
    assert "SideTable" in room.held_in("DeskLamp") and room.held_in("Pillow") == frozenset()


def test_a_learned_class_must_take_the_states_the_text_gives_the_object(k, tmp_path):
    """Train rates may prefer the Bottle for "glass"; "a clean glass" is still no Bottle, which nothing cleans."""
    import json

    from planner.goal.mine import use_models

    rates = {"object": {"glas": {"classes": {"Bottle": [50, 60], "Cup": [10, 60]}, "n": 60}}}
    (tmp_path / "alfred_train_goal_stats.json").write_text(json.dumps(
        {"ambiguous_phrases": {}, "slot_rates": {"phrases": rates, "words": {}, "plurals": {}}}), encoding="utf-8")
    scene = types("FloorPlan1") | {"Bottle", "Cup"}
    try:
        use_models(tmp_path)
        plain = parse_goal("Put a glass in the microwave.", k, scene)
        clean = parse_goal("Put a clean glass in the microwave.", k, scene)
    finally:
        use_models(None)
    assert plain.goal.object_type == "Bottle"  # the rates alone decide
    assert clean.goal is not None and clean.goal.object_type == "Cup" and clean.goal.states == ["Clean"]


@pytest.mark.parametrize("text", ["Put an empty roll and a full roll of toilet paper in a drawer.",
                                  "Place the toilet paper and an empty roll on the shelf.",
                                  "Move a roll of toilet paper and an empty cardboard roll to the toilet tank."])
def test_two_noun_phrases_of_the_object_class_joined_by_and_are_two_objects(k, text):
    g = parse_goal(text, k, types("FloorPlan401")).goal
    assert g.object_type == "ToiletPaper" and g.count("ToiletPaper") == 2


@pytest.mark.parametrize("text", ["Pick up the apple and put the apple in the fridge.",
                                  "Take the apple and chill the apple in the fridge, then put it on the table.",
                                  "Put the apple and the knife in the sink."])
def test_an_and_that_joins_clauses_or_other_things_counts_one_object(k, text):
    from planner.goal.readers.offline import OfflineReader

    g = parse_goal(text, k, types("FloorPlan1"), reader=OfflineReader(use_shape=False)).goal  # the grammar alone
    assert g.object_type == "Apple" and g.count("Apple") == 1


def test_a_state_dropped_for_the_read_class_returns_when_the_rates_re_read_the_object(k, tmp_path):
    """"Slice the bell pepper": Sliced is dropped for the PepperShaker, and kept once train says a Tomato was meant."""
    import json

    from planner.goal.mine import use_models

    rates = {"object": {"pepper": {"classes": {"PepperShaker": [1, 60], "Tomato": [50, 60]}, "n": 60}}}
    (tmp_path / "alfred_train_goal_stats.json").write_text(json.dumps(
        {"ambiguous_phrases": {}, "slot_rates": {"phrases": rates, "words": {}, "plurals": {}}}), encoding="utf-8")
    try:
        use_models(tmp_path)
        g = parse_goal("Slice the bell pepper in the fridge.", k, types("FloorPlan1")).goal
    finally:
        use_models(None)
    assert g.object_type == "Tomato" and "Sliced" in g.states


def test_a_misspelt_object_word_is_read_as_the_label_word_one_edit_away(k):
    """"the end tale", "credit cars": a word the train texts hardly use, one edit from a class label's word, that
    completes a label with its neighbour (or, five letters or more, is a one-word label) is read as that word."""
    g = parse_goal("Put one watch on the end tale.", k, types("FloorPlan222"))
    assert g.goal is not None and g.goal.destination_type == "SideTable" and "'tale' read as 'table'" in g.notes
    assert parse_goal("Put two credit cars on the tv stand.", k, types("FloorPlan311")).goal.count("CreditCard") == 2
    assert parse_goal("Put the spatual in the sink.", k, types("FloorPlan4")).goal.object_type == "Spatula"


def test_the_spelling_corrector_leaves_words_train_uses_and_short_words_alone(k):
    from planner.goal.spelling import COMMON, RARE, correct, train_word_counts

    lex, counts = Lexicon.of(k), train_word_counts()
    assert counts and min(counts.values()) >= RARE
    for text in ("put the plan in the sink",  # four letters, alone: "pan" is one edit away
                 "beat the apple",  # one edit from "heat", a state's word, not a class's
                 "put the mug on the table"):  # nothing to correct
        assert correct(words(text), lex, counts) == (words(text), [])
    # a slip is corrected only towards a word train uses often
    assert correct(["the", "end", "tale"], lex, {"end": 50, "table": COMMON - 1}) == (["the", "end", "tale"], [])
    assert correct(["the", "end", "tale"], lex, {}) == (["the", "end", "tale"], [])  # no word counts: nothing changes


def test_the_summarys_object_is_the_object_again_when_the_shape_drops_the_container_a_step_suggested(k):
    """A step puts the bowl "to the right of the pan": read as the pan in the bowl, the bowl became its container. The
    shape model says the goal has no container, so the bowl the summary names is the object, not the pan."""
    steps = ["Pick up the glass bowl from the table.",
             "Open the refrigerator, place the bowl on the bottom shelf to the right of the pan, close the refrigerator to "
             "allow the bowl to chill, then open the refrigerator and pick up the bowl from the bottom shelf.",
             "Open the bottom cabinet door to the right of the sink, place the bowl in the cabinet, then close the cabinet door."]
    p = parse_goal("Place a chilled glass bowl in the cabinet.", k, types("FloorPlan20"), steps=steps)
    assert p.goal == Goal.build({"o": "Bowl", "r": "Cabinet"}, [State("o", "Cold"), InReceptacle("o", "r")])


def test_two_classes_joined_by_and_are_both_objects_of_the_goal(k):
    """"an apple and a tomato in the fridge": both go there, in the states said of them that their rules produce. A
    container and what it holds ("a bowl and spoon") stay the container's goal, and ALFRED's readings are unchanged."""
    kitchen = types("FloorPlan1")
    g = parse_goal("Put an apple and a tomato in the fridge", k, kitchen).goal
    assert g == Goal.build({"o": "Apple", "o2": "Tomato", "r": "Fridge"}, [InReceptacle("o", "r"), InReceptacle("o2", "r")])
    g = parse_goal("chill an apple and a tomato, then put them on the counter", k, kitchen).goal
    assert {v.type: g.states_of(v.name) for v in g.variables if v.type != "CounterTop"} == {"Apple": ["Cold"], "Tomato": ["Cold"]}
    g = parse_goal("put a bowl and spoon on the counter", k, kitchen).goal
    assert (g.object_type, g.var("m").type, g.destination_type) == ("Spoon", "Bowl", "CounterTop")
    g = parse_goal("Put a knife and two forks in the sink", k, kitchen).goal  # each noun keeps its number
    assert sorted(v.type for v in g.variables) == ["ButterKnife", "Fork", "Fork", "SinkBasin"]
    g = parse_goal("Put two pens and a pencil in the drawer", k, types("FloorPlan301")).goal
    assert sorted(v.type for v in g.variables) == ["Drawer", "Pen", "Pen", "Pencil"]


def test_on_and_off_before_a_determiner_are_prepositions_unless_a_switching_verb_says_them(k):
    """"a tube on the toilet paper holder" states nothing: read as the On state, the word kept the reader from the train
    word for the object it names. "turn on the lamp" and "turn the lamp on" still switch the lamp."""
    p = parse_goal("Put a tube on the toilet paper holder.", k, types("FloorPlan401"))
    assert p.goal == Goal.build({"o": "ToiletPaper", "r": "ToiletPaperHanger"}, [InReceptacle("o", "r")])
    for text in ("Put the mug on the counter.", "Put the mug on top of the counter.", "put the mug on to the counter",
                 "Put the mug on counter."):
        assert not any("state On" in n for n in parse_goal(text, k, types("FloorPlan1")).notes), text
    for text, state in (("turn on the desk lamp", "On"), ("turn the desk lamp on", "On"), ("switch off the desk lamp", "Off")):
        assert parse_goal(text, k, types("FloorPlan301")).goal == Goal.build({"o": "DeskLamp"}, [State("o", state)]), text


def test_switch_said_as_a_verb_is_no_light_switch(k):
    """"switch the lamp on" switches the desk lamp; "the light switch" still names the light switch."""
    bedroom = types("FloorPlan301")
    assert "LightSwitch" in bedroom
    g = parse_goal("While holding a CD, switch the lamp on", k, bedroom).goal
    assert g == Goal.build({"o": "CD", "l": "DeskLamp"}, [Held("o"), State("l", "On"), Near("l")])
    assert parse_goal("turn on the light switch", k, bedroom).goal == Goal.build({"o": "LightSwitch"}, [State("o", "On")])


def test_a_holding_verb_with_nowhere_to_put_the_object_is_holding_it(k):
    """"pick up the apple" is a goal (the apple held); "move an alarm clock", with no place, is still refused."""
    kitchen = types("FloorPlan1")
    assert parse_goal("Pick up the apple", k, kitchen).goal == Goal.build({"o": "Apple"}, [Held("o")])
    assert parse_goal("bring me a cold apple", k, kitchen).goal == Goal.build({"o": "Apple"}, [State("o", "Cold"), Held("o")])
    refused = parse_goal("Move an alarm clock", k, types("FloorPlan301"))
    assert refused.goal is None and refused.failure is ReadFailure.NO_CONDITION


def test_state_words_may_stand_between_two_joined_objects(k):
    g = parse_goal("Put a chilled apple and a chilled tomato on the counter", k, types("FloorPlan1")).goal
    assert sorted((v.type, tuple(g.states_of(v.name))) for v in g.variables) == [
        ("Apple", ("Cold",)), ("CounterTop", ()), ("Tomato", ("Cold",))]


def test_a_state_that_contradicts_one_said_first_is_dropped(k):
    """"microwave the cold potato" asks for a hot potato: Hot and Cold at once is no goal any world can reach."""
    p = parse_goal("microwave the cold potato", k, types("FloorPlan1"))
    assert p.goal.states == ["Hot"] and any("Cold dropped: it contradicts Hot" in n for n in p.notes)
    assert parse_goal("chill the heated potato in the fridge", k, types("FloorPlan1")).goal.states == ["Cold"]


def test_a_couple_counts_two(k):
    assert parse_goal("put a couple of eggs in the fridge", k, types("FloorPlan1")).goal.count("Egg") == 2


def test_an_episode_reads_its_goal_with_the_reader_it_is_given():
    from planner.solver import solve

    ep = solve("Put the apple in the microwave.", scene="FloorPlan21", reader="offline-open")
    assert ep.success and ep.parsed_goal is not None
    assert "Microwave" in str(ep.parsed_goal) and "SideTable" not in str(ep.parsed_goal)
    # a free-text instruction is a user's words: the open reader unless told otherwise
    assert solve("Put the apple in the microwave.", scene="FloorPlan21", setup="planner").parsed_goal == ep.parsed_goal
    alfred = solve("Put the apple in the microwave.", scene="FloorPlan21", setup="planner", reader="offline")
    assert "SideTable" in str(alfred.parsed_goal)
    with pytest.raises(ValueError, match="unknown goal reader 'nope'"):
        solve("Put the apple in the microwave.", scene="FloorPlan21", reader="nope")


def test_the_open_reader_reads_every_unambiguous_label_of_a_present_class_as_that_class(k):
    """Every label of every pickupable class of every eighth vendored scene, in "Put the <label> in the <receptacle>.":
    where no other class of the scene has a label ending with it, the open reader reads that class."""
    from sim.scenes import list_scenes

    lex = Lexicon.of(k)
    labels: dict[str, list[str]] = {}
    for lab in k.labels():
        if lab.kind == "class":
            labels.setdefault(lab.name, []).append(lab.phrase)
    wrong, n = [], 0
    for fp in list_scenes()[::8]:
        scene = types(fp)
        recs = sorted(r for r in scene if "Receptacle" in k.affords(r) and r != "Floor" and labels.get(r))
        for cls in sorted(c for c in scene if "Pickupable" in k.affords(c)):
            dest = next((r for r in recs if k.accepts(r, cls)), None)
            if dest is None:
                continue
            for phrase in labels[cls]:
                if set(lex.head_matches(phrase, scene, k)) - {cls} and len(words(phrase)) == 1:
                    continue  # "knife" beside a butter knife: a head word names either
                key = [w for w in words(phrase)]
                if any(lab.name != cls and lab.name in scene and words(lab.phrase)[-len(key):] == key
                       for lab in k.labels() if lab.kind == "class"):
                    continue  # "towel" is the end of "hand towel": either class
                n += 1
                g = parse_goal(f"Put the {phrase} in the {labels[dest][0]}.", k, scene, reader="offline-open").goal
                if g is None or g.object_type != cls:
                    wrong.append((fp, phrase, cls, g.object_type if g else None))
    assert n > 300 and not wrong, wrong[:10]


def test_a_shelf_put_on_after_opening_a_receptacle_is_inside_it(k):
    scene = types("FloorPlan1")
    steps = ["Pick up the apple on the counter.", "Open the fridge and put the apple on the top shelf."]
    assert parse_goal("Put an apple away.", k, scene, steps=steps).goal.destination_type == "Fridge"
    # opened to take something out: the put's place is where it says
    steps = ["Open the cabinet, take out the plate and put it on the counter."]
    assert parse_goal("Move a plate.", k, scene, steps=steps).goal.destination_type == "CounterTop"


def test_a_gerund_before_its_noun_says_what_the_thing_is_for_not_its_state(k):
    """"the cleaning spray" is a spray bottle, not one to clean (which the SDT would refuse); "cooking potatoes" is a verb."""
    g = parse_goal("To put the cleaning spray on the toilet.", k, types("FloorPlan405")).goal
    assert g is not None and g.object_type == "SprayBottle" and g.states == []
    assert parse_goal("Put a cooking pot on the stove.", k, types("FloorPlan1")).goal.states == []
    assert parse_goal("Cook a potato and put it on the stove.", k, types("FloorPlan1")).goal.states == ["Hot"]


def test_putting_away_shuts_the_object_in_a_receptacle_that_opens_and_is_no_rules_place(k):
    g = parse_goal("Cool a plate and put it away", k, types("FloorPlan1")).goal
    assert (g.destination_type, g.states) == ("Cabinet", ["Cold"])  # not the fridge: it is the cooling rule's place
    assert parse_goal("Put the two pepper shakers away.", k, types("FloorPlan8")).goal.count("PepperShaker") == 2
    assert parse_goal("Throw the apple away.", k, types("FloorPlan1")).goal.destination_type == "GarbageCan"


def test_beside_a_thing_that_is_no_receptacle_is_where_that_thing_stands(k):
    """"next to the alarm clock" names no receptacle; the episode's scene says the clock stands on the dresser."""
    from planner.goal.scene import SceneTypes

    scene = SceneTypes.of_objects(load_scene_metadata("FloorPlan301")["objects"])
    p = parse_goal("Place the CD next to the alarm clock.", k, scene)
    assert p.goal.destination_type == "Dresser" and "stands in a Dresser" in p.notes[-1]
    assert parse_goal("Place the CD next to the alarm clock.", k, types("FloorPlan301")).goal is None  # no placements: no place


def test_a_carrying_verbs_place_is_the_one_it_goes_to(k):
    """"move the candle from the back of the toilet to the dresser": the toilet is where it was (train fold 0: 16 so read)."""
    assert parse_goal("move the candle from the back of the toilet to the dresser", k, types("FloorPlan301") | {"Toilet", "Candle"}) \
        .goal.destination_type == "Dresser"
    assert parse_goal("Move the mug on the counter to the sink.", k, types("FloorPlan1")).goal.destination_type == "SinkBasin"
    assert parse_goal("Put the mug on the counter.", k, types("FloorPlan1")).goal.destination_type == "CounterTop"


def test_an_ordinals_from_tells_a_position_not_where_the_object_was(k):
    """"the second from the bottom shelf" is the destination; "from the second shelf" is still the source."""
    for reader in ("offline", "offline-open"):
        g = parse_goal("Put a wine bottle on the second from the bottom shelf, in the kitchen.", k, types("FloorPlan7"),
                       reader=reader).goal
        assert g is not None and (g.object_type, g.destination_type) == ("WineBottle", "Shelf"), reader
        g = parse_goal("Take the mug from the second shelf and put it in the sink.", k, types("FloorPlan7"), reader=reader).goal
        assert (g.object_type, g.destination_type) == ("Mug", "SinkBasin"), reader
