"""The offline goal reader: an instruction (and optional step instructions) → a :class:`Goal`.

Every content word comes from the SDT (class and state labels, the rules' places, activators and
tools, the classes' dispositions and descriptions); what is English here is grammar only: a few
determiners, prepositions that mark a source or a container, and number words.

How a reading is built:

1. *Mentions*: label phrases in the instruction and in each step (:class:`planner.goal.reader.Lexicon`).
2. *States*: state labels, and a rule's place or activator named as a verb ("microwave the potato"
   → the state of the rule placed in the Microwave). A state is kept only if a rule produces it for
   the object (or for its pieces). With steps, a state word of a step counts as well.
3. *Roles*: the object is the first pickupable class that is not a tool of a wanted state; a
   toggleable class that is neither a receptacle nor any rule's activator is a light to switch on
   while holding the object; a second pickupable receptacle that is not a source ("from the bowl")
   holds the object on the destination; the destination is the receptacle named after a put, else
   the first one that is not a source, the object, a container or a tool; an object put back ("wash
   the knife and put it back") goes to the source the text names, else where the scene's instances of
   its class stand.
4. *Counts*: a number word before the object, two noun phrases of its class joined by "and" ("the toilet
   paper and an empty roll"), or the object picked up more than once in the steps.
5. *Scene*: a word that names several classes picks one the scene has; where several are there,
   the step instructions' words, then ALFRED train statistics, then the overlap of the step
   words with each class's ``rdfs:comment`` decide.
6. *Learned slots*: last, the destination, object and light are re-read from train folds 1-4
   (:func:`planner.goal.mine.mine_slot_rates`): how often the phrase a slot was read from meant
   each class of the scene, in the company of the rival classes present; for the object and the
   light also by a naive Bayes model of the text's words and the reading's parts. A plural
   object noun counts two as often as train's summaries meant two by it.
7. *Placements*: where the scene says what stands where (:class:`planner.goal.scene.SceneTypes`), a
   word that names several classes of the scene reads as the one standing where a text says the
   thing was ("the knife from the counter"); where the scene says where instances stand, the one the
   first pick of it locates it by ("the knife next to the toaster": the class with an instance by a
   toaster); and of several lamps the reader takes the one standing where the texts put the lamp or take
   the agent before switching it on, else the one by the landmark a text names ("the lamp next to the couch").
8. *Shape*: a model fitted to train folds 1-4 predicts the goal's shape (states, count, container,
   light) from the words and the reading (:mod:`planner.goal.shape`); where it is sure enough and
   the SDT allows it (each state produced for the object by a rule, a named container that accepts
   the object, a lamp the text or the scene has), the reading takes that shape.
9. *Destination*: every receptacle the texts point at is described by its evidence (where and how
   often it is named, the last put of the steps, the train rate of the phrase), and a conditional
   logit fitted to train folds 1-4 (:mod:`planner.goal.rank`) replaces the reading's destination
   where it is sure of another, and always where the scene has no instance of the reading's class.
   ``GoalParse.candidates`` keeps the evidence.
10. *Counts the scene can meet*: where the scene's instances are known and the read class has fewer than
   the count, a rival class of the object's phrase that the scene has enough of is read ("two knives" with
   one ButterKnife and two Knives).

Grammar (English, not vocabulary): a noun compound names its last noun ("the desk drawer"), and a
thing located on a place is the compound of the two ("the lamp on the table" is the table lamp).

An instruction with no readable object gives no goal and a typed reason (:class:`ReadFailure`).
"""
from __future__ import annotations

import difflib
import functools
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

from planner.goal.language import Condition, Goal, GoalError, Held, InReceptacle, Near, State
from planner.goal.reader import GoalParse, Lexicon, Mention, ReadFailure, head_stem, stem, transform_state, words
from planner.goal.rank import load_rankers
from planner.goal.scene import placements_of
from planner.goal.shape import Shape, ShapeModel, load_shape_model, shape_features
from planner.goal.spelling import correct, train_word_counts

# English grammar, not vocabulary: these words carry no object or state meaning.
DETERMINERS = frozenset("a an the this that these those some its it his her their your my one".split())
CONJUNCTIONS = frozenset("and or but then while".split())
PREPOSITIONS = frozenset("in into inside on onto to from off of by with under near at next beside behind under in onto".split())
SOURCE_MARKERS = frozenset("from off out".split())  # "the apple from the plate": plate is where it was
CONTAINER_MARKERS = frozenset("with containing holding holds contains".split())  # "a bowl with a spoon"
PUT_MARKERS = frozenset("put place set leave drop move bring carry return take toss throw insert".split())
PLACE_VERBS = frozenset("put place set drop insert leave toss throw".split())  # a step that puts something down
PLACING = frozenset("in into inside on onto to".split())  # "a spoon in a bowl": the bowl holds it
_GRAMMAR_WORDS = "and then".split()
LANDMARK_MARKERS = frozenset("next near beside besides by side front left right under below underneath beneath behind above between".split())
NUMBERS = {"two": 2, "2": 2, "both": 2, "pair": 2, "couple": 2, "three": 3, "3": 3}
ORDINALS = frozenset("first second third fourth fifth sixth last 1st 2nd 3rd 4th 5th 6th".split())
REPEAT_MARKERS = frozenset("another second other".split())  # "pick up the other pencil" in a step
PICK_VERBS = frozenset("pick take grab get remove retrieve lift collect".split())  # a step that picks something up
JOINING = frozenset("and plus along".split())  # what joins two noun phrases: "X and Y", "X plus Y", "X along with Y"
COORDINATION = JOINING | frozenset("as well with".split())  # with the words around them: "X as well as Y"
STANDING_IN = frozenset("on in inside at atop".split())  # "pick up the knife on the counter": where it stood
HAS = frozenset("with has".split())  # "the small table with the lamp", "the table that has a lamp"
GRAMMAR = _GRAMMAR = DETERMINERS | PREPOSITIONS | SOURCE_MARKERS | CONTAINER_MARKERS | PUT_MARKERS | PLACE_VERBS | PLACING | frozenset(NUMBERS) | REPEAT_MARKERS | frozenset(_GRAMMAR_WORDS)


@dataclass(frozen=True)
class _Cls:
    """A class mention resolved in context."""

    mention: Mention
    cls: str
    source_of: str | None  # the piece class it was named by, e.g. AppleSliced


@dataclass
class _Text:
    toks: list[str]
    mentions: list[Mention]


def _text(lex: Lexicon, s: str, knowledge: Any = None, fixes: list[tuple[str, str]] | None = None) -> _Text:
    raw = words(s)
    toks, fixed = correct(raw, lex, train_word_counts())
    if fixed:  # "the end tale": the corrected words replace the written ones where they stand, punctuation kept
        from planner.goal.reader import _WORD

        spans = [m.span() for m in _WORD.finditer(s.lower())]
        for (a, b), old, new in reversed(list(zip(spans, raw, toks))):
            if old != new:
                s = s[:a] + new + s[b:]
        if fixes is not None:
            fixes.extend(fixed)
    ms = [m for m in lex.mentions(s) if not _a_switching_verb(toks, m)]
    if knowledge is None:
        return _Text(toks, ms)
    return _Text(toks, located_compounds(compound_heads(of_compounds(ms, toks, lex), s, knowledge, lex), toks, lex))


OF_COMPOUND_WORDS = 3  # words after "of" an inverted compound may take ("a roll of toilet paper")


def of_compounds(mentions: list[Mention], toks: list[str], lex: Lexicon) -> list[Mention]:
    """English inverts a compound with "of": "a bottle of spray" is "a spray bottle", "a roll of toilet paper"
    "a toilet paper roll".

    A class mention followed by "of" and up to :data:`OF_COMPOUND_WORDS` words (modifiers allowed before
    them: "a bottle of cleaning spray"; no determiner, preposition or conjunction) whose last words, put before
    the mention's last word, make a class label names that label's class. The mention then spans the whole
    phrase; the class mentions inside it are dropped, its states kept ("a loaf of cold bread"). Where no such
    label exists ("a head of lettuce") nothing changes.
    """
    out: list[Mention] = []
    skip_to = -1
    for m in mentions:
        if m.start < skip_to:
            continue
        j = m.end
        hit = None
        if m.kind == "class" and j < len(toks) and toks[j] == "of":
            head = stem(words(m.phrase)[-1])
            k = j + 1  # no determiner: "the knife of the table" is the table's knife, no "table knife"
            stop = next((x for x in range(k, min(k + OF_COMPOUND_WORDS, len(toks)))
                         if toks[x] in DETERMINERS or toks[x] in PREPOSITIONS or toks[x] in CONJUNCTIONS), None)
            last = stop if stop is not None else min(k + OF_COMPOUND_WORDS, len(toks))
            for end in range(last, k, -1):  # the longest phrase first
                for start in range(k, end):  # the fewest modifiers first: the label's own words
                    key = tuple(stem(t) for t in toks[start:end]) + (head,)
                    labs = [lab for lab in lex.index.get(key, ()) if lab.kind == "class"
                            and all(_same_noun(t, w) for t, w in zip(toks[start:end], words(lab.phrase)))]
                    if labs:
                        hit = (end, labs)
                        break
                if hit:
                    break
        if hit is None:
            out.append(m)
            continue
        end, labs = hit
        names = tuple(dict.fromkeys(lab.name for lab in sorted(labs, key=lambda lab: not lab.preferred)))
        out.append(Mention(m.start, end, labs[0].phrase, "class", names))
        out += [x for x in mentions if x.kind == "state" and m.end <= x.start < end]  # "a loaf of cold bread" stays cold
        skip_to = end
    return sorted(out, key=lambda x: x.start)


def _same_noun(tok: str, label_word: str) -> bool:
    """``tok`` is ``label_word`` or its plural ("tissues" for "tissue"; "water" is no "watering")."""
    return tok == label_word or tok in (label_word + "s", label_word + "es") or (
        label_word.endswith("y") and tok == label_word[:-1] + "ies")


LOCATING = ("on",)  # "the lamp on the table": what it stands on
RELATIVE = frozenset("that which is s sitting standing".split())  # "the lamp that is on", "the lamp that's on"


def located_compounds(mentions: list[Mention], toks: list[str], lex: Lexicon) -> list[Mention]:
    """English inverts a compound to locate a thing: "the lamp on the table" is "the table lamp".

    A class mention followed by "on" (after "that is", "sitting", ...) and a class mention whose
    last word makes, before the first one's last word, a class label ("table lamp") names that
    label's class. The span stays the first mention's; its phrase becomes the label's.
    """
    out = list(mentions)
    for i, m in enumerate(mentions):
        if m.kind != "class":
            continue
        j = m.end
        while j < len(toks) and toks[j] in RELATIVE:
            j += 1
        if j >= len(toks) or toks[j] not in LOCATING:
            continue
        j += 1
        while j < len(toks) and toks[j] in DETERMINERS | {"top", "of"}:
            j += 1
        place = next((x for x in mentions if x.kind == "class" and x.start == j), None)
        if place is None:
            continue
        key = (stem(words(place.phrase)[-1]), stem(words(m.phrase)[-1]))
        labs = [lab for lab in lex.index.get(key, []) if lab.kind == "class"]
        names = tuple(dict.fromkeys(lab.name for lab in labs))
        if names and set(names) & set(m.names) and len(words(m.phrase)) == 1:
            # the phrase becomes the label's, so later steps treat it as the more precise name it is
            out[i] = Mention(m.start, m.end, labs[0].phrase, m.kind, names)
    return out


def compound_heads(mentions: list[Mention], text: str, knowledge: Any, lex: Lexicon) -> list[Mention]:
    """English noun compounds name their last noun: in "the desk drawer" or "the sink cabinet" the first
    class only says which one. A class mention right before a receptacle's mention (no punctuation
    between) is dropped when it is no pickupable thing ("the toilet paper tube" stays the toilet
    paper); where the head's word may name the first class too ("bath tub basin"), the head is dropped.
    """
    from planner.goal.reader import _WORD

    spans = [m.span() for m in _WORD.finditer(text.lower())]
    drop = set()
    for i, (m, nxt) in enumerate(zip(mentions, mentions[1:])):
        if m.kind != "class" or nxt.kind != "class" or nxt.start != m.end or i in drop:
            continue
        if text[spans[m.end - 1][1]:spans[nxt.start][0]].strip():  # "slice a tomato, microwave it"
            continue
        if "Pickupable" in knowledge.affords(m.names[0]) or "Receptacle" not in knowledge.affords(nxt.names[0]):
            continue
        # "bath tub basin": a label of the first class ends with the head's word, so the first is the one meant
        joined = stem("".join(words(f"{m.phrase} {nxt.phrase}")))
        same = set(m.names) & set(nxt.names) or any(stem("".join(words(lab.phrase))) == joined
                                                    for n in m.names for lab in _labels_of(knowledge, n))
        drop.add(i + 1 if same else i)
    return [m for i, m in enumerate(mentions) if i not in drop]


def modifier(toks: list[str], m: Mention, mentions: Sequence[Mention]) -> str | None:
    """The word before a class mention when it is a bare modifier ("black" in "the black table")."""
    if m.start == 0:
        return None
    w = toks[m.start - 1]
    if w in DETERMINERS or w in PREPOSITIONS or any(x.start <= m.start - 1 < x.end for x in mentions):
        return None
    return w


@functools.lru_cache(maxsize=8)
def _stats() -> dict[str, dict[str, int]]:
    from planner.goal.mine import load_statistics

    return load_statistics().get("ambiguous_phrases", {})


@functools.lru_cache(maxsize=8)
def _rival_stats() -> dict[str, dict[str, int]]:
    """Which class a phrase meant where the scene had several it can name (train folds 1-4)."""
    from planner.goal.mine import load_statistics

    return load_statistics().get("when_rivals_present", {})


@functools.lru_cache(maxsize=8)
def _slot_rates() -> dict[str, dict[str, dict[str, Any]]]:
    """How often a phrase read for a slot meant each class where that class was in the scene (train folds 1-4)."""
    from planner.goal.mine import load_statistics

    return load_statistics().get("slot_rates", {}).get("phrases", {})


@functools.lru_cache(maxsize=8)
def _slot_words() -> dict[str, dict[str, Any]]:
    from planner.goal.mine import load_statistics

    return load_statistics().get("slot_rates", {}).get("words", {})


@functools.lru_cache(maxsize=8)
def _vocab(slot: str) -> frozenset[str]:
    """The words of a slot's word model."""
    return frozenset(w for c in _slot_words().get(slot, {}).values() for w in c["words"])


# re-read by the train rates: the container slot loses by being re-read (fold 1, statistics from folds 2-4:
# 2815 / 3042 of 4132 with it against 2816 / 3044 without, summary / with steps)
LEARNED_SLOTS = ("object", "destination", "light")
# weighed by the word model as well: `python -m planner.goal.mine --select-word-slots` (each of folds 1-4 read
# with statistics mined from the other three): object+light+destination 73.47 %, object+light 73.20 %,
# light+destination 73.08 %, light 72.81 % (a landmark's key is read by its rates alone: 73.53 % with its words)
WORD_SLOTS = ("object", "light", "destination")
# how much the words count against the phrase's rates: `python -m planner.goal.mine --select-word-weight` (folds 1-4,
# each read with statistics from the other three; summary / with steps): 0.15 71.43 / 76.37 %, 0.5 71.21 / 76.17 %,
# 1.0 71.29 / 75.95 %; earlier runs: 0.1 71.34 / 76.24 %, 0.3 71.23 / 76.28 %, 0.05 70.96 / 75.82 %, 0 70.49 / 75.26 %.
# A weight of its own for the words only the steps have gains nothing (1.0 and 0.15: 76.06 %; 0.15 and 0.05: 76.32 %).
# Naive Bayes over every word of a text is overconfident: its ranking helps, its certainty does not
WORD_WEIGHT = 0.15
SHAPE_THRESHOLD = 0.5  # the confidence a shape model without a vendored threshold needs to re-shape a reading
PRIORS = ("alfred", "open")  # whose goals the texts describe (OfflineReader's ``prior``)
SLOT_MIN_SUPPORT = 5  # a (phrase, class) rate counts only when the class was present this often with the phrase


BELOW_MARKERS = frozenset("under underneath beneath below".split())  # "under the sink" is a cabinet more often than the basin


def slot_keys(m: Mention, mods: dict[int, str] | None, landmark: bool | str = False) -> list[str]:
    """The keys a slot's phrase is looked up by: stemmed, with its modifier first ("black tabl", "tabl"),
    and, for a place named as a landmark, that first: "@under sink" below it (``landmark`` is the marker word,
    one of :data:`BELOW_MARKERS`), else "@near sink"."""
    base = " ".join(stem(w) for w in words(m.phrase))
    mod = (mods or {}).get(id(m))
    keys = [f"{stem(mod)} {base}", base] if mod else [base]
    if not landmark:
        return keys
    return [f"@{'under' if landmark in BELOW_MARKERS else 'near'} {base}", *keys]


class OfflineReader:
    """The default reader; ``steps=True`` reads ALFRED's high_descs when a caller passes them.

    ``use_statistics`` turns the train statistics off altogether; ``learned_slots`` names the slots
    whose class is re-read last, from how often the slot's phrase meant each class present in the
    scene in train and, where several were there together, for ``word_slots`` from the words of
    the text as well (naive Bayes).

    ``prior`` says whose goals the texts describe. ``"alfred"`` (the default, and what every figure on
    ALFRED's annotations is measured with): ALFRED's tasks, as its annotators worded them. The train
    statistics may then re-read a phrase as any class ALFRED's annotators meant by it ("spoon" for the
    Ladle, "microwave" for the side table it stands on), and the shape model may drop a state said of the
    object where ALFRED's seven task types have no such goal ("a cold slice of tomato in a bowl").
    ``"open"`` (the registered reader ``offline-open``): a user's own goal, read as the SDT's words say.
    The statistics only choose among the classes the phrase itself may name ("the table" among the tables
    present, "a knife" between Knife and ButterKnife), and the goal keeps every state the text says of the
    object, adding none that it does not.
    """

    name = "offline"

    def __init__(self, use_statistics: bool = True, learned_slots: Sequence[str] = LEARNED_SLOTS,
                 word_slots: Sequence[str] = WORD_SLOTS, use_shape: bool = True,
                 shape_models: Mapping[bool, ShapeModel] | None = None, shape_threshold: float | None = None,
                 rankers: Mapping[str, Any] | None = None, word_weight: float | None = None, prior: str = "alfred") -> None:
        if prior not in PRIORS:
            raise ValueError(f"unknown goal prior {prior!r}: use one of {', '.join(PRIORS)}")
        self.prior = prior
        self.open = prior == "open"
        if self.open:
            self.name = "offline-open"
        self.rankers = rankers  # {"destination:steps": Ranker, ..., "prior": {...}}; None reads the vendored ones
        self.use_statistics = use_statistics
        self.use_shape = use_shape
        self.shape_models = shape_models  # {with steps: model}; None reads the vendored ones
        self.shape_threshold = shape_threshold  # None: the threshold vendored with the model
        self.learned_slots = tuple(learned_slots)
        self.word_slots = tuple(word_slots)
        self.word_weight = WORD_WEIGHT if word_weight is None else float(word_weight)  # the words against the phrase's rates

    # -- public -----------------------------------------------------------------------------
    def read(self, instruction: str, knowledge: Any, scene_types: Iterable[str] | None = None,
             steps: Sequence[str] = ()) -> GoalParse:
        lex = Lexicon.of(knowledge)
        types = set(scene_types) if scene_types is not None else None
        placed = placements_of(scene_types)  # where the scene's instances stand (None for a plain set of types)
        fixes: list[tuple[str, str]] = []
        main = _text(lex, instruction, knowledge, fixes)
        st = [_text(lex, s, knowledge, fixes) for s in steps]
        notes: list[str] = [f"{w!r} read as {v!r}" for w, v in dict.fromkeys(fixes)]
        step_words = {stem(w) for t in st for w in t.toks}
        mods = {id(m): w for t in [main, *st] for m in t.mentions if (w := modifier(t.toks, m, t.mentions))}
        resolve = functools.partial(self._resolve, lex=lex, knowledge=knowledge, types=types, steps=st, step_words=step_words,
                                    mods=mods)

        states = self._states(main, knowledge)
        classes = [resolve(m) for m in main.mentions if m.kind == "class"]
        # a piece class ("apple slice") is its source plus the transforming state
        for c in classes:
            if c.source_of is not None:
                ts = transform_state(knowledge, c.cls)
                if ts and ts not in states:
                    states.append(ts)
        tools = {t for s in states for r in knowledge.rules_producing(s) for t in r.tools}
        pick = [c for c in classes if "Pickupable" in knowledge.affords(c.cls)]
        obj_cands = [c for c in pick if c.cls not in tools] or pick
        obj_cands = _present_first(obj_cands, types)
        if not obj_cands and st:  # "turn on the desk lamp": the steps say what was picked up
            picked = _picked_in_steps(st, resolve, knowledge, tools)
            if picked is not None:
                obj_cands = [picked]
                notes.append(f"object {picked.cls} read from the step instructions (a step picks it up)")
        if not obj_cands and self.use_statistics:  # "heat a tray", "slice the fruit": a summary word no label covers
            obj_cands = self._from_words([main], states, tools, knowledge, types, notes)
        if not obj_cands and st:  # a class a step names by the way ("walk to the desk with the book")
            step_classes = [resolve(m) for t in st for m in t.mentions if m.kind == "class"]
            obj_cands = _present_first([c for c in step_classes if "Pickupable" in knowledge.affords(c.cls)
                                        and c.cls not in tools], types)
            if obj_cands:
                notes.append(f"object {obj_cands[0].cls} read from the step instructions")
        if not obj_cands and st and self.use_statistics:  # a step's word: "pick up the tray"
            obj_cands = self._from_words(st, states, tools, knowledge, types, notes)
        if not obj_cands:
            return self._toggle_only(main, classes, states, knowledge, lex, instruction, types, notes)
        obj = obj_cands[0]
        carried: _Cls | None = None  # the summary's object, read as the container of what a step put in it
        container = _container_of([c for c in obj_cands if c.mention in main.mentions], main.toks, knowledge)
        if container is not None:  # "a bowl with a spoon": the spoon is the object, the bowl holds it
            container, obj = container
        elif st:  # the steps put the object into a container that is then carried: "put the pen in the mug", "pick up the mug"
            container = self._container_from_steps(st, obj, resolve, knowledge)
            if container is None:  # a step names the container with the object in it: "place the bowl with the apple in the fridge"
                for t in st:
                    pair = _container_of([c for c in (resolve(m) for m in t.mentions if m.kind == "class")
                                          if "Pickupable" in knowledge.affords(c.cls)], t.toks, knowledge)
                    if pair is not None and pair[1].cls == obj.cls and pair[0].cls != obj.cls:
                        container = pair[0]
                        break
            if container is not None:
                notes.append(f"container {container.cls} read from the step instructions")
            elif "Receptacle" in knowledge.affords(obj.cls):  # "put a box in a chair": the steps put a remote in the box first
                inner = self._content_from_steps(st, obj, resolve, knowledge)
                if inner is not None:
                    notes.append(f"object {inner.cls} in the {obj.cls} read from the step instructions")
                    container, obj = obj, inner
                    carried = container  # the summary's object: it is the object again if the container goes
        if obj.source_of is not None:
            ts = transform_state(knowledge, obj.cls)
            if ts and ts not in states:
                states.append(ts)
        if st:  # step words name states the summary leaves out ("rinse the apple in the sink")
            for s in self._states_in_steps(st, knowledge, obj.cls):
                if s not in states:
                    states.append(s)
                    notes.append(f"state {s} read from the step instructions")
            for s in self._states_from_places(st, obj, resolve, knowledge):
                if s not in states:
                    states.append(s)
                    notes.append(f"state {s} read from the step instructions (the object passes through the rule's place)")
        bound = self._bound_states(main, obj, knowledge)
        fitting = self._fitting_class(obj, bound, lex=lex, knowledge=knowledge, types=types, steps=st,
                                      step_words=step_words, mods=mods)
        if fitting is not None:
            notes.append(f"object {fitting.cls} read for {obj.mention.phrase!r}: a {obj.cls} cannot be "
                         f"{', '.join(sorted(bound))}, and this phrase names a {fitting.cls} too in ALFRED's train texts")
            obj = fitting
        read_states = list(states)  # a later re-read of the object filters these again for its class
        states = self._affordable(states, obj.cls, knowledge, notes, keep=bound)
        places = _rule_places(states, obj.cls, knowledge)
        activators = {a for r in knowledge.rules() for a in r.activated_by}

        # light: a toggleable class that is no receptacle and no rule's activator
        # a lamp named by its own label ("the table lamp") before one a generic word stood for ("the light")
        lights = [c for c in classes if c is not obj and _is_light(c.cls, knowledge, activators)]
        lights = _light_of(lights, main.toks)
        light = next((c for c in lights if c.cls in c.mention.names), lights[0] if lights else None)
        if light is None and st:
            light = next((resolve(m) for t in st for m in t.mentions if m.kind == "class"
                          and _is_light(resolve(m).cls, knowledge, activators)), None)
            if light is not None and not any(_is_light(c.cls, knowledge, activators) for c in classes):
                # a lamp in the steps counts only if the summary names no destination
                if any(self._is_destination_word(c, main, knowledge) for c in classes if c is not obj):
                    light = None
        toks = main.toks
        recs = [c for c in classes if c is not obj and c.cls != obj.cls and "Receptacle" in knowledge.affords(c.cls)
                and c.cls not in tools and c is not light]
        sources = [c for c in recs if _marked(toks, c.mention, SOURCE_MARKERS)
                   or obj.mention in main.mentions and _describes_where(toks, obj.mention, c.mention)]
        # movable receptacle: a pickupable receptacle that is no source and is not where a rule acts
        mrecep = container if container is not None and (container in recs or container.mention not in main.mentions) else None
        dest_pool = [c for c in recs if c not in sources and (mrecep is None or c.cls != mrecep.cls) and c.cls not in places]
        if mrecep is not None and not [c for c in dest_pool if "Pickupable" not in knowledge.affords(c.cls)]:
            if st:  # the steps may name where the container went
                dest_pool = []
            else:
                dest_pool, mrecep = [mrecep], None  # no second receptacle: the container is the destination
        landmarks = [c for c in dest_pool if _landmark(toks, c.mention)]
        if landmarks and len(landmarks) < len(dest_pool):  # "on the counter next to the sink": the sink only locates it
            dest_pool = [c for c in dest_pool if c not in landmarks]
        dest = self._destination(dest_pool, toks, types)
        if dest is None:
            dest_fallback = [c for c in recs if c not in sources and (mrecep is None or c.cls != mrecep.cls)]
            dest = dest_fallback[-1] if dest_fallback else None
        back_to_place = False  # the destination is where the scene's instances of the object stand: re-read for the final object
        if dest is None and light is None and mrecep is None and _puts_back(toks):
            # "take the cup from the coffee machine, wash it, then put it back": where it came from
            dest = sources[0] if sources else _only_place(obj, placed, knowledge)
            back_to_place = dest is not None and not sources
            if dest is not None:
                notes.append(f"destination {dest.cls}: the text puts the {obj.cls} back where it was")
        if dest is not None and st and light is None and dest in landmarks:  # "under the sink": the steps say where
            better = self._destination_from_steps(st, obj, mrecep, resolve, knowledge, tools, places)
            if better is not None and better.cls != dest.cls:
                notes.append(f"destination {better.cls} read from the step instructions ({dest.cls} only locates it)")
                dest = better
        if dest is None and st and light is None:
            dest = self._destination_from_steps(st, obj, mrecep, resolve, knowledge, tools, places)
            if dest is not None:
                notes.append(f"destination {dest.cls} read from the step instructions")
        if dest is None and light is None and self.use_statistics:  # "on the flusher", "inside the vault": no label
            found = _place_from_words([main, *st], obj, mrecep, tools, knowledge, types)
            if found is not None:
                dest = found[0]
                notes.append(found[1])
        if dest is None and light is None and mrecep is None and placed is not None:
            beside = _beside_landmark(main, obj, resolve, placed, knowledge)
            if beside is not None:  # "place the CD next to the alarm clock": where the alarm clock stands
                dest = _named_or_bare(beside[1], [])
                notes.append(f"destination {beside[1]}: the text names no place, only the {beside[0]} it goes beside, "
                             f"and the scene's {beside[0]} stands in a {beside[1]}")
        if dest is None and light is None and types is not None and _puts_away(toks):
            store = _storage(obj, types, knowledge, _place_words().get("prior", {}))
            if store is not None:  # "put away the pepper shakers": shut in where things are kept
                dest = _named_or_bare(store, [])
                notes.append(f"destination {store}: 'put away' names no place; the {obj.cls} is shut in the receptacle "
                             "of the scene that accepts it and is no rule's place, the likeliest destination in train first")
        count = self._count(main, st, obj, knowledge, self.use_statistics, resolve)
        if count == 1 and st and dest is not None and mrecep is None and light is None and not states:
            count = self._placements(st, obj, dest, resolve)
        # each slot's class as the train annotations meant its phrase, among the classes of this scene
        slots = {name: slot_keys(c.mention, mods, name == "destination" and c.mention in main.mentions
                                 and (_landmark_marker(main.toks, c.mention) or False)) for name, c in
                 (("object", obj), ("container", mrecep), ("destination", dest), ("light", light)) if c is not None}
        # the reading itself, as features of the word model: its states, container, destination, light and count
        slots["object_word"] = [obj.mention.phrase.split()[-1]] if obj.mention in main.mentions else []
        slots["reading"] = sorted({f"@state:{x}" for x in states} | {f"@count:{count}"} | ({"@container"} if mrecep else set())
                                  | ({f"@dest:{dest.cls}"} if dest else set()) | ({"@light"} if light else set()))
        dest_read = dest
        if self.learned_slots and types is not None:
            from planner.goal.mine import text_words

            doc = text_words([instruction, *steps]) | frozenset(slots["reading"])
            if "object" in self.learned_slots:
                learned = obj
                # the states kept for the read class: a dropped one may be a preposition read as a state ("on")
                obj = self._learned("object", obj, slots["object"], types, knowledge, notes, doc, [main, *st],
                                    fits=lambda n: all(self._producible(x, n, knowledge) for x in states))
                if obj is not learned:
                    states = self._affordable(read_states, obj.cls, knowledge, [], keep=bound)
            if mrecep is not None and "container" in self.learned_slots:
                mrecep = self._learned("container", mrecep, slots["container"], types, knowledge, notes, doc, [main, *st])
            if dest is not None and "destination" in self.learned_slots:
                dest = self._learned("destination", dest, slots["destination"], types, knowledge, notes, doc, [main, *st])
            if light is not None and "light" in self.learned_slots:
                light = self._learned("light", light, slots["light"], types, knowledge, notes, doc, [main, *st])
            if dest is not None and dest_read is not None and mrecep is None and light is None:
                # "put the phone in the box": train said the goal's place was the sofa, so the box holds it there
                held = _container_left_in_place(dest_read, dest, obj, knowledge)
                if held is not None:
                    mrecep = held
                    notes.append(f"container {held.cls} on the {dest.cls}: the {held.cls} the text puts the {obj.cls} in "
                                 f"can be carried, and train readings of the phrase put the goal on the {dest.cls}")

        # a class the phrase may name that stands where the texts say the thing was ("the knife from the counter")
        if placed is not None and types is not None:
            def rivals(slot: str, c: _Cls) -> list[str]:  # the scene's classes the slot's phrase may name
                return self._candidates(c.mention, lex=lex, knowledge=knowledge, types=types, mods=mods)[1] \
                    + self._slot_rivals(slot, slots.get(slot, []), types)

            for slot in ("object", "container"):
                c = obj if slot == "object" else mrecep
                if c is None:
                    continue
                where = self._said_to_stand_in(c, [main, *st], resolve)
                again = _standing_in(slot, c, rivals(slot, c), where, placed, types, knowledge, notes,
                                     f"the texts say the {c.mention.phrase} was")
                if again is c:  # "the knife next to the toaster": the class with an instance by the landmark
                    near = self._said_to_be_near(c, [main, *st], resolve)
                    named = [*c.mention.names, *lex.head_matches(c.mention.phrase, types, knowledge)]  # what the word may name
                    again = _nearest(slot, c, named, near, scene_types, types, knowledge, notes)
                if slot == "object" and again is not c:
                    obj = again
                    states = self._affordable(read_states, obj.cls, knowledge, [], keep=bound)
                elif again is not c:
                    mrecep = again
            if light is not None:
                lights = [n for n in {light.cls, *rivals("light", light)} if n in types and _is_light(n, knowledge, activators)]
                where = self._lamp_places(light, lights, [main, *st], resolve, knowledge)
                again = _standing_in("light", light, lights, where, placed, types, knowledge, notes, "the texts put the lamp")
                if again is light:  # "the lamp next to the couch": the lamp class with an instance by the couch
                    again = _nearest("light", light, lights, self._said_to_be_near(light, [main, *st], resolve, picked=False),
                                     scene_types, types, knowledge, notes)
                light = again

        # the goal's shape as the train model predicts it from the words, where the SDT lets the reading take it
        shape = Shape(tuple(states), count, mrecep is not None, light is not None).label()
        slots["shape"] = [shape]
        model = None
        if self.use_shape and self.use_statistics:
            model = self.shape_models.get(bool(steps)) if self.shape_models is not None else load_shape_model(bool(steps))
        if model is not None:
            want, p = model.predict(shape_features(instruction, steps, shape))
            threshold = self.shape_threshold if self.shape_threshold is not None else \
                (model.threshold if model.threshold is not None else SHAPE_THRESHOLD)
            if want != shape and p >= threshold and not (self.open and set(Shape.parse(want).states) - set(states)):
                # a user's goal gets no state its words do not give it: ALFRED's task types are no prior on them
                again = self._reshape(Shape.parse(want), obj, states, count, light, mrecep, dest, main=main, st=st,
                                      resolve=resolve, knowledge=knowledge, types=types, tools=tools, places=places,
                                      activators=activators)
                if again is not None and carried is not None and mrecep is not None and mrecep.mention is carried.mention \
                        and again[3] is None:
                    # no container after all: the summary's object is the object, as the summary says
                    again = self._reshape(Shape.parse(want), carried, states, count, light, None, dest, main=main, st=st,
                                          resolve=resolve, knowledge=knowledge, types=types, tools=tools, places=places,
                                          activators=activators)
                    if again is not None:
                        obj = carried
                        notes.append(f"object {obj.cls} again: the shape has no container")
                lost = set(states) - set(again[0]) if again is not None else set()
                if lost and self.open and not (light is None and again[2] is not None
                                               and all(self._producible(x, again[2].cls, knowledge) for x in lost)):
                    again = None  # nor loses one, unless the light it now switches on takes it ("turn on the lamp with a book")
                if again is not None:
                    states, count, light, mrecep, dest = again
                    notes.append(f"goal shape {want} rather than {shape}: the train shape model gives it p={p:.2f} for these words")

        # the destination among the receptacles the texts point at, as the train ranker weighs their evidence
        candidates: dict[str, dict[str, dict[str, float]]] = {}
        if dest is not None and light is None and types is not None and self.use_statistics:
            rankers = self.rankers if self.rankers is not None else load_rankers()
            candidates["destination"] = cands = self._destination_evidence(
                dest, dest_read, obj, mrecep, states, slots.get("destination", []), main=main, st=st, resolve=resolve,
                knowledge=knowledge, types=types, tools=tools, prior=rankers.get("prior", {}),
                places=_rule_places(states, obj.cls, knowledge))
            ranker = rankers.get(f"destination:{'steps' if steps else 'summary'}")
            absent = dest.cls not in types  # no goal can put it there: the most probable receptacle the scene has, however sure
            if ranker is not None and (len(cands) > 1 or absent and cands):
                best, p = ranker.choose(cands, dest.cls) if not absent else \
                    max(ranker.probabilities(cands).items(), key=lambda kv: (kv[1], kv[0]))
                if best != dest.cls and self.open and not absent and best not in \
                        {*dest.mention.names, *lex.head_matches(dest.mention.phrase, types, knowledge),
                         *(resolve(m).cls for t in [main, *st] for m in t.mentions
                           if m.kind == "class" and self._verb_state(m, t.toks, knowledge) is None)}:
                    best = dest.cls  # a user's words: no receptacle the texts do not name ("microwave the pot" names none)
                if best != dest.cls:
                    why = f"the scene has no {dest.cls}, and " if absent else ""
                    notes.append(f"destination {best} rather than {dest.cls}: {why}the train ranker gives it p={p:.2f} on the texts' evidence")
                    dest = _named_or_bare(best, [resolve(m) for t in [main, *st] for m in t.mentions if m.kind == "class"])

        if back_to_place:  # the object may have been re-read since: it goes back where the final class stands
            again = _only_place(obj, placed, knowledge)
            if again is None or dest is None or again.cls != dest.cls:
                notes.append(f"destination {again.cls if again else 'none'}: the {obj.cls} goes back where it stands")
                dest = again

        # a count the scene can meet: "two knives" is not the class the scene has one of, where a rival it has two of is there
        if count > 1 and obj.source_of is None and getattr(scene_types, "counts", None) is not None and types is not None:
            again = _countable(obj, count, self._candidates(obj.mention, lex=lex, knowledge=knowledge, types=types, mods=mods)[1]
                               + self._slot_rivals("object", slots.get("object", []), types), scene_types, knowledge, notes)
            if again is not obj:
                obj = again
                states = self._affordable(read_states, obj.cls, knowledge, [], keep=bound)

        states = _consistent(states, main, knowledge, notes)
        also = self._joined_object(main, obj, resolve, knowledge, types, tools, states) \
            if mrecep is None and light is None and dest is not None else None
        if also is not None:
            notes.append(f"a second object, {also[0]}, joined to the {obj.cls} by 'and'")
        # "pick up the apple", "hold a washed tomato": a holding verb and nowhere to put it is holding it
        held = dest is None and light is None and mrecep is None and _holds(main.toks)
        if held:
            notes.append(f"the {obj.cls} held: a holding verb and no place to put it")
        try:
            goal = self._build(obj.cls, states, count, light.cls if light else None,
                               mrecep.cls if mrecep else None, dest.cls if dest else None, knowledge, also=also, held=held)
        except GoalError as exc:
            return GoalParse(None, main.mentions, notes + [str(exc)], failure=ReadFailure.NO_CONDITION, slots=slots,
                             candidates=candidates)
        if dest is None and light is None:
            notes.append("no destination receptacle named")
        return GoalParse(goal, main.mentions, notes, slots=slots, candidates=candidates)

    @staticmethod
    def _from_words(texts: Sequence[_Text], states: Sequence[str], tools: set[str], knowledge: Any, types: set[str] | None,
                    notes: list[str]) -> list[_Cls]:
        """:func:`_object_from_words` as a candidate list, its note added."""
        found = _object_from_words(texts, states, tools, knowledge, types)
        if found is None:
            return []
        notes.append(found[1])
        return [found[0]]

    def _learned(self, slot: str, c: _Cls, keys: list[str], types: set[str] | None, knowledge: Any,
                 notes: list[str], doc: frozenset[str] = frozenset(), texts: Sequence[_Text] = (),
                 fits: Callable[[str], bool] | None = None) -> _Cls:
        """The class of the scene that the slot's phrase meant most often in train where it was present.

        The rate of a class is (times it was meant + 0.5) / (times it was present + 1); where several
        candidates are there together, their rates in that company (times the likelihood of the
        text's words for a word slot, unless the phrase is a landmark's: "@near sink"). The reading changes only to a present class with a higher
        rate than the read class (0 when that is absent) that ``fits`` the rest of the reading (the
        SDT produces its states: "a clean glass" is no Bottle, which nothing cleans), and never when
        a text names the read class more precisely than the slot's phrase ("the butter knife" beside
        "a knife") or the phrase is the read class's own precise name (:meth:`Lexicon.names_precisely`:
        "the salt shaker" stays the SaltShaker, however often ALFRED's annotators so called a pepper shaker).
        """
        if not self.use_statistics or types is None:
            return c
        if c.source_of is None and c.cls in c.mention.names and c.cls in types \
                and Lexicon.of(knowledge).names_precisely(c.mention.phrase, c.cls, types):
            return c
        head = head_stem(c.mention.phrase)
        size = len(words(c.mention.phrase))
        if any(m.kind == "class" and m.names == ((c.source_of or c.cls),) and len(words(m.phrase)) > size
               and head_stem(m.phrase) == head for t in texts for m in t.mentions):
            return c
        table = _slot_rates().get(slot, {})
        entry = next((table[k] for k in keys if k in table), None)
        if not entry:
            return c
        rates = entry["classes"]

        def here(n: str) -> bool:
            return n in types or knowledge.piece_source(n) in types

        there = sorted(n for n in rates if here(n))
        row = entry.get("contexts", {}).get("+".join(there))
        # a landmark's key ("@near sink") says how the place relates to the named one; the text's words name the
        # landmark too, and would count for it
        landmark = next((k for k in keys if k in table), "").startswith("@")
        wm = _slot_words().get(slot, {}) if slot in self.word_slots and not landmark else {}
        wm = wm if row and all(n in wm for n in there) else {}
        if wm:  # these rivals were there together: the phrase's rates, then the words
            def rate(n: str) -> float:
                return math.exp(_log_score(row, wm[n], n, doc, _vocab(slot), self.word_weight)) if n in there else 0.0
        elif row:
            def rate(n: str) -> float:
                return (row.get(n, 0) + 0.5) / (row["n"] + 1) if n in there else 0.0
        else:
            def rate(n: str) -> float:
                kn = rates.get(n)
                return (kn[0] + 0.5) / (kn[1] + 1) if kn and kn[1] >= SLOT_MIN_SUPPORT and here(n) else 0.0

        if self.open and not landmark:  # a user's words: only the classes the phrase itself may name compete
            named = {*c.mention.names, *Lexicon.of(knowledge).head_matches(c.mention.phrase, types, knowledge)}
            there = [n for n in there if n in named or knowledge.piece_source(n) in named]
        best = max((n for n in there if fits is None or n == c.cls or fits(n)), key=lambda n: (rate(n), n == c.cls), default=None)
        if best is None or best == c.cls or rate(best) <= rate(c.cls):
            return c
        how = "where it was present" if not row else "with these rivals present" + (" and the words of the text" if wm else "")
        notes.append(f"{slot} {best} rather than {c.cls}: train readings of {c.mention.phrase!r} meant it more often {how}")
        piece = knowledge.slices_into(best) if c.source_of is not None else None
        return _Cls(c.mention, best, piece)

    @staticmethod
    def _lamp_places(light: _Cls, lights: Sequence[str], texts: Sequence[_Text], resolve: Any, knowledge: Any) -> set[str]:
        """The places the texts put the lamp: "the lamp on the side table", "the small table with the lamp",
        or else the place the agent goes to right before switching it on ("walk to the desk", "turn on the lamp").

        Empty where there is no other lamp of ``lights`` to choose or a text names this one precisely ("the floor lamp").
        """
        if len(set(lights)) < 2 or any(m.kind == "class" and m.names == (light.cls,) and len(words(m.phrase)) > 1
                                  for t in texts for m in t.mentions):
            return set()
        said: set[str] = set()
        lamp_steps = []
        for i, t in enumerate(texts):
            toks = t.toks
            ms = [m for m in t.mentions if m.kind == "class"]
            for k, m in enumerate(ms):
                if resolve(m).cls not in lights:
                    continue
                lamp_steps.append(i)
                j = m.end
                if j + 1 < len(toks) and toks[j] in ("on", "off") and toks[j + 1] in RELATIVE:
                    j += 1  # "turn the lamp on that is on the table": the first "on" is the switch
                while j < len(toks) and toks[j] in RELATIVE:
                    j += 1
                if j < len(toks) and toks[j] in STANDING_IN:
                    place = next((x for x in ms if j < x.start <= j + 4), None)
                    if place is not None:
                        said |= {resolve(place).cls, *place.names}
                before = ms[k - 1] if k else None
                between = toks[before.end:m.start] if before is not None else []
                if before is not None and len(between) <= 3 and set(between) & HAS and set(between) <= HAS | RELATIVE | DETERMINERS:
                    said |= {resolve(before).cls, *before.names}  # "the small table with the lamp"
        if said or not lamp_steps or lamp_steps[-1] < 2:
            return said
        prev = texts[lamp_steps[-1] - 1]  # the step before the last one that names the lamp (texts[0] is the summary)
        recs = [m for m in prev.mentions if m.kind == "class" and "Receptacle" in knowledge.affords(resolve(m).cls)
                and _goes_to(prev.toks, m)]
        return {resolve(recs[-1]).cls, *recs[-1].names} if recs else set()

    def _slot_rivals(self, slot: str, keys: list[str], types: set[str]) -> list[str]:
        """The scene's classes that train readings of the slot's phrase meant at least SLOT_MIN_SUPPORT times in this company."""
        if not self.use_statistics or self.open:
            return []
        table = _slot_rates().get(slot, {})
        entry = next((table[k] for k in keys if k in table), None)
        if not entry:
            return []
        there = sorted(n for n in entry["classes"] if n in types)
        row = entry.get("contexts", {}).get("+".join(there), {})
        return [n for n in there if row.get(n, 0) >= SLOT_MIN_SUPPORT]

    def _destination_evidence(self, dest: _Cls, dest_read: _Cls | None, obj: _Cls, mrecep: _Cls | None, states: list[str],
                              keys: list[str], *, main: _Text, st: list[_Text], resolve: Any, knowledge: Any, types: set[str],
                              tools: set[str], places: set[str], prior: Mapping[str, float]) -> dict[str, dict[str, float]]:
        """Each receptacle of the scene the texts point at as the destination, with the evidence for it.

        The candidates: the reading, the class before the train rates re-read it, the last receptacle
        a step puts something on, every receptacle a text names, and the classes the destination's
        phrase meant in train. The evidence is structural (where and how often a text names the
        class) and statistical (the phrase's train rate for it, its prior as a destination).
        """
        def here(n: str) -> bool:
            return n in types or knowledge.piece_source(n) in types

        summary = [(m, resolve(m)) for m in main.mentions if m.kind == "class"]
        in_steps = [resolve(m) for t in st for m in t.mentions if m.kind == "class"]
        steps_dest = self._destination_from_steps(st, obj, mrecep, resolve, knowledge, tools, places) if st else None
        puts = self._put_targets(st, resolve) if st else []
        last_put = max((i for i, w in enumerate(main.toks) if w in PUT_MARKERS), default=-1)
        # the last step that puts something down: which receptacles it names after the put, in order, and which only locate
        k_put = _last_placing_step(st)
        final: list[tuple[str, bool]] = []
        went: str | None = None
        if k_put is not None:
            t_put = st[k_put]
            at = _last_place_verb(t_put.toks)
            # "open the fridge and put the bowl on the shelf": the place put on is the opened fridge's
            final = [((_opened_before(t_put, at, resolve(m), resolve, knowledge) or resolve(m)).cls, _landmark(t_put.toks, m))
                     for m in t_put.mentions if m.kind == "class" and m.start > at]
            before = [st[k_put - 1]] if k_put > 0 else []
            gone = [resolve(m).cls for t in before for m in t.mentions if m.kind == "class" and _goes_to(t.toks, m)]
            went = gone[-1] if gone else None
        table = _slot_rates().get("destination", {})
        entry = next((table[k] for k in keys if k in table), None) or {}
        rates = entry.get("classes", {})
        names = [dest.cls, *(c.cls for c in (dest_read, steps_dest) if c is not None), *(c.cls for _, c in summary),
                 *(c.cls for c in in_steps), *rates, *(lex_heads := Lexicon.of(knowledge).head_matches(dest.mention.phrase, types, knowledge))]
        skip = {obj.cls, obj.source_of, mrecep.cls if mrecep else None}
        out: dict[str, dict[str, float]] = {}
        for c in dict.fromkeys(names):
            if c in skip or not here(c) or "Receptacle" not in knowledge.affords(c):
                continue
            mine = [m for m, x in summary if x.cls == c]
            put_on = any(n == c and not lm for n, lm in final)  # named after the last put, not as a landmark
            f: dict[str, float] = {
                "reading": float(c == dest.cls), "read_before_rates": float(dest_read is not None and c == dest_read.cls),
                "steps_destination": float(steps_dest is not None and c == steps_dest.cls),
                "summary_named": float(bool(mine)), "summary_after_put": float(any(m.start > last_put for m in mine)),
                "summary_landmark": float(any(_landmark(main.toks, m) for m in mine)),
                "summary_source": float(any(_marked(main.toks, m, SOURCE_MARKERS) for m in mine)),
                "summary_last": float(bool(summary) and summary[-1][1].cls == c),
                "steps_named": math.log1p(sum(1 for x in in_steps if x.cls == c)),
                "steps_put": float(any(x.cls == c for _, x in puts)),
                "steps_last_put": float(bool(puts) and puts[-1][1].cls == c),
                "final_put_first": float(bool(final) and final[0][0] == c),
                "final_put_placed": float(put_on),
                "final_put_landmark": float(not put_on and any(n == c for n, _ in final)),
                "went_before_final_put": float(went == c),
                "same_head": float(c in lex_heads),
                "rule_place": float(c in places), "pickupable": float("Pickupable" in knowledge.affords(c)),
                "prior": math.log(prior.get(c, 0.01)),
            }
            if c in rates:
                meant, present = rates[c]
                f["phrase_rate"] = math.log((meant + 0.5) / (present + 1))
            else:
                f["phrase_unrated"] = 1.0
            out[c] = {k: v for k, v in f.items() if v}
        return out

    def _reshape(self, want: Shape, obj: _Cls, states: list[str], count: int, light: _Cls | None, mrecep: _Cls | None,
                 dest: _Cls | None, *, main: _Text, st: list[_Text], resolve: Any, knowledge: Any, types: set[str] | None,
                 tools: set[str], places: set[str], activators: set[str]
                 ) -> tuple[list[str], int, _Cls | None, _Cls | None, _Cls | None] | None:
        """The reading in the shape ``want``, or None where the SDT or the texts cannot give it that shape.

        Every wanted state must be produced for the object by a rule; a piece the text names keeps
        its transforming state; a container must be a named pickupable receptacle that accepts the
        object; a light must be named, or be the light of the scene train meant most often.
        """
        new_states = self._affordable(list(want.states), obj.cls, knowledge, [])
        if len(new_states) != len(want.states):
            return None
        piece = knowledge.slices_into(obj.cls)
        if any(s not in states and not self._evidenced(s, obj.cls, piece, [main, *st], resolve, knowledge) for s in new_states):
            return None  # a state is added only where a text names it, its rule's place, switch or tool
        if want.count > count and not st and not (obj.mention in main.mentions and is_plural(main.toks[obj.mention.end - 1])):
            return None  # a second object only where the summary's noun is plural or the steps were read
        ts = transform_state(knowledge, obj.cls)
        if obj.source_of is not None and ts and ts not in new_states:
            return None
        new_count = count if want.count >= 2 and count >= 2 else want.count
        named = [resolve(m) for t in [main, *st] for m in t.mentions if m.kind == "class"]
        # a rule's place is no destination while its state is wanted; a state dropped frees it ("refrigerate ... in a bowl")
        freed = [p for s in states if s not in new_states for cls in (obj.cls, piece) if cls
                 for r in knowledge.rules_producing(s, cls) for p in r.placed_in if types is None or p in types]
        freed = sorted(dict.fromkeys(freed), key=lambda p: not any(c.cls == p for c in named))  # a named place first
        if want.container and mrecep is None:
            cands = [c for c in ((self._container_from_steps(st, obj, resolve, knowledge) if st else None), *named)
                     if c is not None and c.cls != obj.cls and "Pickupable" in knowledge.affords(c.cls)
                     and "Receptacle" in knowledge.affords(c.cls) and knowledge.accepts(c.cls, obj.cls)]
            if not cands:
                return None
            mrecep = cands[0]
            if dest is None or dest.mention is mrecep.mention or dest.cls == mrecep.cls:
                dest = None
                if freed:
                    dest = _named_or_bare(freed[0], named)
                elif st:
                    dest = self._destination_from_steps(st, obj, mrecep, resolve, knowledge, tools, places)
                if dest is None:
                    return None
        elif not want.container and mrecep is not None:
            dest, mrecep = (dest or mrecep), None
        if want.light and light is None:
            lamps = [c for c in named if c.cls != obj.cls and _is_light(c.cls, knowledge, activators)]
            if lamps:
                light = lamps[0]
            else:  # no lamp named: the scene's light that train meant most often as the light
                meant = _light_prior()
                here = sorted((t for t in (types or ()) if _is_light(t, knowledge, activators) and meant.get(t)),
                              key=lambda t: (-meant[t], t))
                if not here:
                    return None
                light = _named_or_bare(here[0], ())
        elif not want.light and light is not None:
            if dest is None:
                return None
            light = None
        if not want.light and dest is None and freed:
            dest = _named_or_bare(freed[0], named)
        if not want.light and dest is None:
            return None
        return new_states, new_count, light, mrecep, dest

    @staticmethod
    def _evidenced(state: str, obj: str, piece: str | None, texts: Sequence[_Text], resolve: Any, knowledge: Any) -> bool:
        """Whether a text names the state, a place, switch or tool of a rule producing it for the object, or a
        state that a rule with the same place and switch produces alongside ("filled with water": the sink cleans)."""
        rules = [r for cls in (obj, piece) if cls for r in knowledge.rules_producing(state, cls)]
        things = {c for r in rules for c in (*r.placed_in, *r.activated_by, *r.tools)}
        together = {state} | {x for r in rules if r.placed_in and r.activated_by for r2 in knowledge.rules()
                              if (r2.placed_in, r2.activated_by) == (r.placed_in, r.activated_by) for x in r2.produces}
        for t in texts:
            for m in t.mentions:
                if m.kind == "state" and together & set(m.names):
                    return True
                if m.kind == "class" and (resolve(m).cls in things or any(n in things for n in m.names)):
                    return True
        return False

    # -- pieces -------------------------------------------------------------------------------
    def _states(self, t: _Text, knowledge: Any) -> list[str]:
        out: list[str] = []
        for m in t.mentions:
            if m.kind == "state" and (_a_preposition(t.toks, m, t.mentions) or _a_purpose(t.toks, m, t.mentions)):
                continue
            if m.kind == "state":
                s = m.names[0]
            elif m.kind == "class":
                s = self._verb_state(m, t.toks, knowledge)
            else:
                s = None
            if s and s not in out:
                out.append(s)
        return out

    @staticmethod
    def _bound_states(t: _Text, obj: _Cls, knowledge: Any) -> set[str]:
        """States said of the object itself: right before it ("a hot book") or as its verb ("heat the book")."""
        if obj.mention not in t.mentions:
            return set()
        out = set()
        for m in t.mentions:
            if m.kind != "state" or m.end > obj.mention.start:
                continue
            between = t.toks[m.end:obj.mention.start]
            if len(between) <= 1 and all(w in DETERMINERS for w in between) and m.phrase not in PREPOSITIONS | SOURCE_MARKERS \
                    and not _a_purpose(t.toks, m, t.mentions):
                out.add(m.names[0])  # "on"/"off" before a noun are prepositions, not states
        # only a state some rule can produce is a goal; "an empty box" describes the box as it is
        return {s for s in out if knowledge.rules_producing(s)}

    def _fitting_class(self, obj: _Cls, bound: set[str], *, lex: Lexicon, knowledge: Any, types: set[str] | None,
                       steps: list[_Text], step_words: set[str], mods: dict[int, str] | None) -> _Cls | None:
        """Another class the object's phrase may name in this scene, best ranked first, that can be in every state
        said of the object itself, where its own class cannot ("a clean towel": a HandTowel is never cleaned, the
        rag ALFRED's annotators call a towel is); None where the class read can, or no other one can."""
        if types is None or not bound or obj.source_of is not None or all(_state_fits(s, obj.cls, knowledge) for s in bound):
            return None
        for c in self._ranked(obj.mention, lex=lex, knowledge=knowledge, types=types, steps=steps, step_words=step_words,
                              mods=mods):
            if c != obj.cls and knowledge.piece_source(c) is None and all(_state_fits(s, c, knowledge) for s in bound):
                return _Cls(obj.mention, c, None)
        return None

    @staticmethod
    def _verb_state(m: Mention, toks: list[str], knowledge: Any) -> str | None:
        """The state of the rule whose place or activator ``m`` names, when ``m`` is used as a verb."""
        rules = [r for r in knowledge.rules() if r.produces and any(c in (*r.placed_in, *r.activated_by) for c in m.names)]
        if not rules:
            return None
        prev = toks[m.start - 1] if m.start > 0 else ""
        nxt = toks[m.end] if m.end < len(toks) else ""
        raw = " ".join(toks[m.start:m.end])
        inflected = raw.endswith(("ed", "ing")) and not any(raw == " ".join(words(lab.phrase)) for lab in _labels_of(knowledge, m.names[0]))
        verb = prev not in DETERMINERS and prev not in PREPOSITIONS and (nxt in DETERMINERS or inflected)
        if not verb:
            return None
        best = sorted(rules, key=lambda r: (-r.priority, r.name))[0]
        return best.produces[0]

    def _states_in_steps(self, st: list[_Text], knowledge: Any, obj: str) -> list[str]:
        out: list[str] = []
        for t in st:
            for s in self._states(t, knowledge):
                if s not in out:
                    out.append(s)
        piece = knowledge.slices_into(obj)
        return [s for s in out if any(knowledge.rule_applies(r, obj) or (piece and knowledge.rule_applies(r, piece))
                                      for r in knowledge.rules_producing(s))
                and not any(r.activated_by and not r.placed_in for r in knowledge.rules_producing(s))]

    @staticmethod
    def _put_targets(st: list[_Text], resolve: Any) -> list[tuple[int, _Cls]]:
        """(step index, class) of each receptacle named after a put word in a step."""
        out = []
        for i, t in enumerate(st):
            puts = [j for j, w in enumerate(t.toks) if w in PLACE_VERBS]
            if not puts:
                continue
            for m in t.mentions:
                if m.kind == "class" and m.start > puts[0] and _marked(t.toks, m, PLACING):
                    out.append((i, resolve(m)))
        return out

    def _states_from_places(self, st: list[_Text], obj: _Cls, resolve: Any, knowledge: Any) -> list[str]:
        """The state of the best rule at a place the object is put into in a step and then leaves for another receptacle.

        The put step must be about the object (it names the object or says "it"), not about a tool.
        """
        tools = {t for r in knowledge.rules() for t in r.tools}
        me = {obj.cls, knowledge.slices_into(obj.cls)}

        def about_object(t: _Text) -> bool:
            named = {resolve(m).source_of or resolve(m).cls for m in t.mentions if m.kind == "class"}
            named |= {resolve(m).cls for m in t.mentions if m.kind == "class"}
            return (bool(named & me) or "it" in t.toks) and not (named & tools and obj.cls not in tools)

        targets = [(i, c) for i, c in self._put_targets(st, resolve) if c.cls != obj.cls and "Receptacle" in knowledge.affords(c.cls)]
        on = knowledge.state_named("isToggled", True)
        best: dict[tuple[str, ...], Any] = {}
        for rule in knowledge.rules():  # one rule per place: the best sdt:priority that applies to the object
            if rule.placed_in and rule.produces and knowledge.rule_applies(rule, obj.cls):
                cur = best.get(rule.placed_in)
                if cur is None or rule.priority > cur.priority:
                    best[rule.placed_in] = rule
        out = []
        for rule in best.values():
            at = [i for i, c in targets if c.cls in rule.placed_in and about_object(st[i])]
            if not at:
                continue
            # an activated rule needs a step that switches something on ("turn on the water") from the put on
            active = not rule.activated_by or any(m.kind == "state" and m.names[0] == on and m.phrase not in PREPOSITIONS
                                                  for t in st[at[0]:] for m in t.mentions)  # "turn on", not "on a pan"
            if active and any(i > at[0] and c.cls not in rule.placed_in for i, c in targets) and rule.produces[0] not in out:
                out.append(rule.produces[0])
        return out

    def _content_from_steps(self, st: list[_Text], box: _Cls, resolve: Any, knowledge: Any) -> _Cls | None:
        """A pickupable object a step puts into ``box`` before a later step names the box again (it is carried on)."""
        for i, c in self._put_targets(st, resolve):
            if c.cls != box.cls:
                continue
            inner = [resolve(m) for m in st[i].mentions if m.kind == "class" and m.end <= c.mention.start]
            inner = [x for x in inner if x.cls != box.cls and "Pickupable" in knowledge.affords(x.cls)]
            if inner and any(m.kind == "class" and resolve(m).cls == box.cls for t in st[i + 1:] for m in t.mentions):
                return inner[-1]
        return None

    def _container_from_steps(self, st: list[_Text], obj: _Cls, resolve: Any, knowledge: Any) -> _Cls | None:
        """A pickupable receptacle the object is put into in one step and that a later step names again (carried on)."""
        for i, c in self._put_targets(st, resolve):
            if c.cls == obj.cls or "Pickupable" not in knowledge.affords(c.cls) or not knowledge.accepts(c.cls, obj.cls):
                continue
            if any(m.kind == "class" and c.cls in (resolve(m).cls,) for t in st[i + 1:] for m in t.mentions):
                return c
        return None

    @staticmethod
    def _producible(state: str, obj: str, knowledge: Any) -> bool:
        """A rule produces ``state`` for the object or for its pieces."""
        piece = knowledge.slices_into(obj)
        return any(knowledge.rule_applies(r, obj) or (piece and knowledge.rule_applies(r, piece)) for r in knowledge.rules_producing(state))

    @staticmethod
    def _affordable(states: list[str], obj: str, knowledge: Any, notes: list[str], keep: Iterable[str] = ()) -> list[str]:
        """States a rule produces for the object; a state word bound to the object ("a hot book") is kept for validation to refuse."""
        kept = []
        for s in states:
            if OfflineReader._producible(s, obj, knowledge) or s in keep:
                kept.append(s)
            else:
                notes.append(f"state {s} dropped: no rule produces it for {obj}")
        ts = transform_state(knowledge, obj)
        if ts in kept:  # the transforming state goes last, as ALFRED lists it
            kept = [s for s in kept if s != ts] + [ts]
        return kept

    def _resolve(self, m: Mention, *, lex: Lexicon, knowledge: Any, types: set[str] | None, steps: list[_Text],
                 step_words: set[str], mods: dict[int, str] | None = None) -> _Cls:
        if types is not None:
            cands = self._ranked(m, lex=lex, knowledge=knowledge, types=types, steps=steps, step_words=step_words, mods=mods)
            cls = cands[0] if cands else m.names[0]
        else:
            cls = m.names[0]
        src = knowledge.piece_source(cls)
        return _Cls(m, src if src else cls, cls if src else None)

    def _ranked(self, m: Mention, *, lex: Lexicon, knowledge: Any, types: set[str], steps: list[_Text],
                step_words: set[str], mods: dict[int, str] | None) -> list[str]:
        """The present classes ``m`` may name, the likeliest first (:meth:`_candidates` ordered by :meth:`_rank`)."""
        key, cands, exact_present = self._candidates(m, lex=lex, knowledge=knowledge, types=types, mods=mods)
        return self._rank(key, cands, knowledge, steps, step_words, exact_present) if len(cands) > 1 else cands

    def _candidates(self, m: Mention, *, lex: Lexicon, knowledge: Any, types: set[str],
                    mods: dict[int, str] | None = None) -> tuple[str, list[str], list[str]]:
        """(the statistics key, the present classes the mention may name, those its labels name exactly)."""
        names = list(m.names)

        def here(n: str) -> bool:
            return n in types or knowledge.piece_source(n) in types

        exact_present = [n for n in names if here(n)]
        heads = [n for n in lex.head_matches(m.phrase, types, knowledge) if here(n)]
        pick = "Pickupable" in knowledge.affords(names[0])
        key = f"{mods[id(m)]} {m.phrase}" if mods and id(m) in mods and f"{mods[id(m)]} {m.phrase}" in _stats() else m.phrase
        stats = _stats().get(key, {}) if self.use_statistics else {}
        total = sum(stats.values()) or 1
        # a class ALFRED meant by this phrase, of the same kind (pickupable or not) as the label's own class; where
        # train never meant the label's own class by it (no ALFRED task has a paper towel roll), a handful of
        # readings is noise, not a habit: "paper towel roll" meant a WineBottle twice
        own = any(n in stats for n in names)
        meant = [n for n, c in stats.items() if here(n) and c / total >= 0.1 and ("Pickupable" in knowledge.affords(n)) == pick
                 and (own or n in names or c >= SLOT_MIN_SUPPORT)] if not self.open else []
        pieces_src = {knowledge.piece_source(n) for n in exact_present}
        return key, [c for c in dict.fromkeys([*exact_present, *heads, *meant]) if c not in pieces_src], exact_present

    @staticmethod
    def _said_to_be_near(c: _Cls, texts: Sequence[_Text], resolve: Any, picked: bool = True) -> set[str]:
        """The classes the first text that picks the object up (any text naming it, without ``picked``) locates
        it by: "pick up the knife next to the toaster", "the knife to the right of the sink", "the lamp by the bed"."""
        head = head_stem(c.mention.phrase)
        for t in texts:
            toks = t.toks
            if picked and not any(w in PICK_VERBS for w in toks):
                continue
            ms = [m for m in t.mentions if m.kind == "class"]
            out: set[str] = set()
            named = False
            for k, m in enumerate(ms):
                if not _headed(m, head):
                    continue
                named = True
                nxt = ms[k + 1] if k + 1 < len(ms) else None
                marks = [i for i in range(m.end, min(m.end + 4, len(toks))) if toks[i] in LANDMARK_MARKERS]
                if nxt is not None and marks and marks[0] < nxt.start <= marks[0] + 4 and head_stem(nxt.phrase) != head:
                    out.add(resolve(nxt).cls)
            if named:  # the first pick of it decides, whether it names a landmark or not
                return out
        return set()

    @staticmethod
    def _said_to_stand_in(c: _Cls, texts: Sequence[_Text], resolve: Any) -> set[str]:
        """The receptacle classes the texts say the object stood in before it was moved.

        "the knife from the counter", "pick the pan up off of the burner", and in a step that picks
        something up and puts nothing down, "pick up the knife on the table". Every class the
        place's words may name counts ("the table": any table of the scene). The first text (the summary,
        then the steps in order) that says so decides: a later step takes it back from where an earlier one
        put it ("wash the knife in the sink and remove it").
        """
        head = head_stem(c.mention.phrase)
        out: set[str] = set()
        for t in texts:
            toks = t.toks
            picks = any(w in PICK_VERBS for w in toks) and not any(w in PLACE_VERBS for w in toks)
            ms = [m for m in t.mentions if m.kind == "class"]
            for m in ms:
                if not _headed(m, head):
                    continue
                i = m.end
                while i < len(toks) and (toks[i] in RELATIVE or toks[i] == "up"):
                    i += 1
                if i >= len(toks) or not (toks[i] in SOURCE_MARKERS or (picks and toks[i] in STANDING_IN)):
                    continue
                i += 1 + (i + 1 < len(toks) and toks[i + 1] == "of")  # "out of", "off of"
                place = next((n for n in ms if i <= n.start <= i + 3), None)
                if place is not None:
                    out |= set(place.names) | {resolve(place).cls}
            if out:  # the first text that says it: a later pick takes it back from where a step put it ("remove it from the sink")
                return out
        return out

    def _rank(self, phrase: str, cands: list[str], knowledge: Any, steps: list[_Text], step_words: set[str],
              exact: list[str]) -> list[str]:
        """Order classes a phrase may name: named by a step, then train statistics, then description overlap."""
        head = phrase.split()[-1]
        in_steps = {n for t in steps for m in t.mentions if m.kind == "class" and len(m.names) == 1 and head in m.phrase.split()
                    and len(m.phrase.split()) > len(phrase.split()) for n in m.names}  # a step saying it more precisely
        # furniture words ("table") keep the overall counts: per-rival counts mix rooms with different tables
        small = all("Pickupable" in knowledge.affords(c) or "Receptacle" not in knowledge.affords(c) for c in cands)
        stats = ((_rival_stats().get(phrase) if small else None) or _stats().get(phrase, {})) if self.use_statistics else {}
        if not any(stats.get(c) for c in exact):  # train never meant the phrase's own class by it: a few readings are noise
            stats = {c: n for c, n in stats.items() if n >= SLOT_MIN_SUPPORT}
        comments = knowledge.classes()

        def overlap(c: str) -> int:
            return len(_long_word_stems(comments.get(c, "")) & step_words)

        return sorted(cands, key=lambda c: (c not in in_steps, -stats.get(c, 0), c not in exact, -overlap(c), cands.index(c)))

    @staticmethod
    def _is_destination_word(c: _Cls, t: _Text, knowledge: Any) -> bool:
        return "Receptacle" in knowledge.affords(c.cls) and not _marked(t.toks, c.mention, SOURCE_MARKERS)

    @staticmethod
    def _destination(pool: list[_Cls], toks: list[str], types: set[str] | None) -> _Cls | None:
        if not pool:
            return None
        last_put = max((i for i, w in enumerate(toks) if w in PUT_MARKERS), default=-1)
        after = [c for c in pool if c.mention.start > last_put]
        # "move the pan on the stove to the table": a carrying verb's place is the one it goes to
        if last_put >= 0 and toks[last_put] in CARRY_VERBS:
            to = [c for c in after if _goes_into(toks, c.mention)]
            if to and len(to) < len(after):
                after = to
        order = _present_first(after or pool, types)
        return order[0]

    def _destination_from_steps(self, st: list[_Text], obj: _Cls, mrecep: _Cls | None, resolve: Any, knowledge: Any,
                                tools: set[str], places: set[str]) -> _Cls | None:
        """The receptacle named after the last put in the last step that names one.

        Where the last step that puts something down names no receptacle after its put, its place is a pronoun's
        ("open the cupboard and place the plate in it") or words no label has ("put the soap on the flusher",
        "put the mug back where you got it from"): the receptacle before the put in that step, or the one the agent
        went to in the step before, is read before any earlier step ("then move left ... the microwave" is no put).
        """
        def usable(c: _Cls) -> bool:
            return c.cls not in (obj.cls, mrecep.cls if mrecep else None) and c.cls not in tools and c.cls not in places \
                and "Receptacle" in knowledge.affords(c.cls)

        last_place = _last_placing_step(st)
        for k in reversed(range(len(st))):
            t = st[k]
            last_put = max((i for i, w in enumerate(t.toks) if w in PUT_MARKERS), default=None)
            if last_put is not None:
                for m in t.mentions:
                    if m.kind == "class" and m.start >= last_put and usable(c := resolve(m)) \
                            and not _marked(t.toks, m, SOURCE_MARKERS):
                        return _opened_before(t, last_put, c, resolve, knowledge) or c
            if k == last_place:
                went = self._went_for(st, k, usable, resolve)
                if went is not None:
                    return went
        return None

    @staticmethod
    def _went_for(st: list[_Text], k: int, usable: Callable[[_Cls], bool], resolve: Any) -> _Cls | None:
        """For the put of step ``k`` that names no receptacle: the one before the put that a pronoun after it
        stands for, or the one the agent goes to there or in the step before."""
        for n, t in enumerate([st[k], *([st[k - 1]] if k > 0 else [])]):
            put = _last_place_verb(t.toks) if n == 0 else len(t.toks)
            pronoun = any(a in PLACING and b in ("it", "there") for a, b in zip(t.toks[put:], t.toks[put + 1:]))
            went = [c for c in (resolve(m) for m in t.mentions if m.kind == "class" and m.start < put
                                and (_goes_to(t.toks, m) or pronoun and not _marked(t.toks, m, SOURCE_MARKERS)))
                    if usable(c)]
            if went:
                return went[-1]
        return None

    @staticmethod
    def _placements(st: list[_Text], obj: _Cls, dest: _Cls, resolve: Any) -> int:
        """2 when two steps put the object (or "it") down on the destination's class: ALFRED's two-object route."""
        n = 0
        for t in st:
            if not any(w in PLACE_VERBS for w in t.toks):
                continue
            named = {resolve(m).cls for m in t.mentions if m.kind == "class"}
            if dest.cls in named and (obj.cls in named or "it" in t.toks):
                n += 1
        return 2 if n >= 2 else 1

    @staticmethod
    def _count(main: _Text, st: list[_Text], obj: _Cls, knowledge: Any, use_statistics: bool = True, resolve: Any = None) -> int:
        """Two or more: a number word in the summary, a plural object noun, two noun phrases of the object's
        class joined by "and" (:func:`_coordinated_twice`), or "another"/"second" in a step.

        A plural ("books", "dishes") counts two as often as ALFRED's train summaries meant two by it:
        by the word where it occurred ``SLOT_MIN_SUPPORT`` times, else by all plurals together.
        """
        toks = main.toks
        m = obj.mention
        if m in main.mentions:
            for i in range(max(0, m.start - 3), m.start):  # "two pencils", "both of the pencils", "2 yellow knives"
                if toks[i] in NUMBERS:
                    return NUMBERS[toks[i]]
            cut = transform_state(knowledge, obj.source_of or obj.cls)
            for x in main.mentions:  # "slice an apple and put two slices in the fridge": the pieces' number
                if x.kind == "state" and cut in x.names and x.start > m.start and x.start >= 1 and toks[x.start - 1] in NUMBERS \
                        and is_plural(toks[x.end - 1]):
                    return NUMBERS[toks[x.start - 1]]
            raw = toks[m.end - 1]
            if m.end - m.start > 2 and toks[m.start + 1] == "of":
                raw = toks[m.start]  # "bars of soap", "heads of lettuce": the head before "of" carries the number
            after = toks[m.end + 1] if m.end + 1 < len(toks) else None
            if m.end < len(toks) and toks[m.end] == "s" and (after is None or after in PREPOSITIONS | PUT_MARKERS
                                                             or after in _GRAMMAR_WORDS):
                raw += "s"  # a grocer's apostrophe ("put candle's into the cabinet") is a plural, not a possessive
            # the labels of the class the mention named as well: a later re-read may have changed the class
            own = {w for n in {obj.source_of or obj.cls, *m.names} for lab in _labels_of(knowledge, n) for w in words(lab.phrase)}
            # a plural of a label of the class ("books", "knives"; not "thermos"), with no "a" before it
            plural = is_plural(raw) and any(x in own for x in (raw[:-1], raw[:-2], raw[:-3] + "fe", raw[:-3] + "f"))
            if plural and not any(toks[i] in ("a", "an") for i in range(max(0, m.start - 3), m.start)):
                rate = _plural_rate(raw) if use_statistics else None
                if rate is None and raw not in own:
                    return 2  # a plural that is no label of the class names more than one
                if rate is not None and rate >= 0.5:  # how often train's summaries meant two by this plural
                    return 2
            if resolve is not None and _coordinated_twice(main, m, obj, resolve):
                return 2
        else:
            nums = [NUMBERS[w] for w in toks if w in NUMBERS]
            if nums:
                return max(nums)
        for t in st:  # "pick up the other pencil", "the second book": the marker right before the object
            for x in t.mentions:
                if x.kind == "class" and (obj.source_of or obj.cls) in x.names and x.start >= 1 and \
                        (t.toks[x.start - 1] in REPEAT_MARKERS or (x.start >= 2 and t.toks[x.start - 2] in REPEAT_MARKERS)):
                    return 2
        return 1

    @staticmethod
    def _build(obj: str, states: list[str], count: int, light: str | None, mrecep: str | None, dest: str | None,
               knowledge: Any, also: tuple[str, list[str], int] | None = None, held: bool = False) -> Goal:
        objects: dict[str, str] = {}
        conds: list[Condition] = []
        names = [f"o{i + 1}" for i in range(count)] if count > 1 else ["o"]
        for n in names:
            objects[n] = obj
            conds += [State(n, s) for s in states]
        if also is not None:  # "a knife and a fork in the sink": a second class goes where the first does
            for _ in range(also[2]):
                names.append(f"o{len(names) + 1}")
                objects[names[-1]] = also[0]
                conds += [State(names[-1], s) for s in also[1]]
        if light is not None:
            on = knowledge.state_named("isToggled", True)
            objects["l"] = light
            conds += [Held(names[0]), State("l", on), Near("l")]  # held while the lamp is on, in view
            return Goal.build(objects, conds)
        if mrecep is not None:
            objects["m"] = mrecep
            conds += [InReceptacle(n, "m") for n in names]
            if dest is not None:
                objects["r"] = dest
                conds.append(InReceptacle("m", "r"))
            return Goal.build(objects, conds)
        if dest is not None:
            objects["r"] = dest
            conds += [InReceptacle(n, "r") for n in names]
        elif held:
            conds.append(Held(names[0]))  # the agent holds one object at a time
        return Goal.build(objects, conds)

    @staticmethod
    def _joined_object(main: _Text, obj: _Cls, resolve: Any, knowledge: Any, types: set[str] | None, tools: set[str],
                       states: list[str]) -> tuple[str, list[str], int] | None:
        """A second pickupable class the summary joins to the object by "and" right after it ("a knife and a fork"),
        with the object's states that its rules produce for it, or None. A container for the object, or a thing it
        holds, is no second object ("a cup and a knife" is the knife in the cup), nor a tool ("an apple and a knife")."""
        m = obj.mention
        if m not in main.mentions:
            return None
        nxt = next((x for x in main.mentions if x.start >= m.end and x.kind == "class"), None)
        if nxt is None:
            return None
        said = {i for x in main.mentions if x.kind == "state" and m.end <= x.start < nxt.start for i in range(x.start, x.end)}
        between = [w for i, w in enumerate(main.toks[m.end:nxt.start], m.end) if i not in said]  # "and a chilled tomato"
        if "and" not in between or any(w != "and" and w not in DETERMINERS and w not in NUMBERS for w in between):
            return None
        n = max([NUMBERS[w] for w in between[between.index("and"):] if w in NUMBERS] or [1])  # "a knife and two forks"
        other = resolve(nxt).cls
        if other == obj.cls or other in tools or "Pickupable" not in knowledge.affords(other) or knowledge.piece_source(other) \
                or (types is not None and other not in types):
            return None
        if knowledge.accepts(other, obj.cls) or knowledge.accepts(obj.cls, other):
            return None
        return other, [s for s in states if OfflineReader._producible(s, other, knowledge)], n

    def _toggle_only(self, main: _Text, classes: list[_Cls], states: list[str], knowledge: Any, lex: Lexicon,
                     instruction: str, types: set[str] | None, notes: list[str]) -> GoalParse:
        """No pickupable object: a goal on a toggleable or openable thing ("turn on the desk lamp"), else a refusal."""
        for c in classes:
            ok = [s for s in states if _state_fits(s, c.cls, knowledge)]
            if ok:
                return GoalParse(Goal.build({"o": c.cls}, [State("o", s) for s in ok]), main.mentions, notes)
        return GoalParse(None, main.mentions, notes + [_no_object_note(instruction, lex, knowledge, types)],
                         failure=ReadFailure.NO_OBJECT)


def _coordinated_twice(text: _Text, m: Mention, obj: _Cls, resolve: Any) -> bool:
    """Two noun phrases read as the object's class joined by "and" ("the toilet paper and an empty roll", "an
    empty roll and a full roll"): between them the conjunction and determiners, then at most two adjectives
    right before the second noun. A verb after the conjunction ("the apple and chill the apple") joins clauses."""
    same = [x for x in text.mentions if x.kind == "class" and (x is m or resolve(x).cls == obj.cls)]
    grammar = COORDINATION | DETERMINERS | frozenset(NUMBERS)
    verbs = PUT_MARKERS | PLACE_VERBS | PICK_VERBS
    for a, b in zip(same, same[1:]):
        if m not in (a, b):
            continue
        between = text.toks[a.end:b.start]
        k = len(between)
        while k > 0 and between[k - 1] not in grammar and len(between) - k < 2:  # the second noun's adjectives
            k -= 1
        head, adjectives = between[:k], between[k:]
        if not JOINING & set(head) or any(w not in grammar for w in head) or any(w in verbs for w in adjectives):
            continue
        return True
    return False


def _light_of(lights: list[_Cls], toks: list[str]) -> list[_Cls]:
    """The lights read, the source of "the light of the lamp" first: the light a thing gives is the thing's.

    Where a light's phrase is followed by "of" and, after its determiners, another light's, the latter is
    what is switched on ("by the light of a lamp" is the lamp, not a light switch).
    """
    for c in lights:
        i = c.mention.end
        if i < len(toks) and toks[i] == "of":
            i += 1
            while i < len(toks) and toks[i] in DETERMINERS:
                i += 1
            src = next((d for d in lights if d is not c and d.mention.start == i), None)
            if src is not None:
                return [src, *(d for d in lights if d is not src)]
    return lights


def _opened_before(t: _Text, put: int, c: _Cls, resolve: Any, knowledge: Any) -> _Cls | None:
    """The receptacle a step opens before its put, where the put's place cannot be opened and so lies inside it:
    "open the fridge and put the bowl on the shelf" is the fridge's shelf (train steps so worded meant the
    Fridge 125 times in 131)."""
    if "Openable" in knowledge.affords(c.cls):
        return None
    for m in t.mentions:
        if m.kind != "class" or m.end > put or m.start < 1 or t.toks[m.start - 1] not in ("open", "opening") and \
                not (m.start >= 2 and t.toks[m.start - 2] in ("open", "opening") and t.toks[m.start - 1] in DETERMINERS):
            continue
        if any(w in SOURCE_MARKERS or w in PICK_VERBS for w in t.toks[m.end:put]):
            continue  # "open the cabinet, take out the plate and put it on the counter": opened to take from
        r = resolve(m)
        if r.cls != c.cls and "Openable" in knowledge.affords(r.cls) and "Receptacle" in knowledge.affords(r.cls) \
                and "Pickupable" not in knowledge.affords(r.cls):
            return r
    return None


def _standing_in(slot: str, c: _Cls, cands: Iterable[str], where: set[str], placed: Mapping[str, frozenset[str]],
                 types: set[str], knowledge: Any, notes: list[str], said: str) -> _Cls:
    """The one class (of the read one and ``cands``) with an instance standing in ``where``, else the reading.

    The reading changes only when the read class has no instance there and exactly one candidate of the
    read class's kind has: a watering can on the floor is no garbage can, whatever stands there.
    """
    kind = "Pickupable" in knowledge.affords(c.cls)
    fits = sorted(n for n in {c.cls, *cands} if n in types and placed.get(n, frozenset()) & where
                  and ("Pickupable" in knowledge.affords(n)) == kind)
    if len(fits) != 1 or fits[0] == c.cls:
        return c
    notes.append(f"{slot} {fits[0]} rather than {c.cls}: the scene's {fits[0]} stands where {said} "
                 f"({', '.join(sorted(where & placed[fits[0]]))})")
    return _Cls(c.mention, fits[0], knowledge.slices_into(fits[0]) if c.source_of is not None else None)


NEARER_BY_M = 0.5  # two grid steps of the agent: a class nearer the landmark than that and half the distance is the one meant


def _nearest(slot: str, c: _Cls, cands: Iterable[str], near: set[str], scene: Any, types: set[str], knowledge: Any,
             notes: list[str]) -> _Cls:
    """The class (of the read one and ``cands``, of its kind) with an instance at most half as far from a ``near``
    class's instance as any other candidate's, and :data:`NEARER_BY_M` nearer, else the reading; nothing changes
    where positions are not known.

    >>> from planner.goal.scene import SceneTypes
    >>> class K:
    ...     def affords(self, n): return {"Pickupable"}
    >>> scene = SceneTypes({"Knife", "ButterKnife", "Toaster"}, positions={"Knife": [(2, 0, 0)], "ButterKnife": [(0.3, 0, 0)],
    ...                                                                     "Toaster": [(0, 0, 0)]})
    >>> knife = _Cls(Mention(0, 1, "knife", "class", ("Knife",)), "Knife", None)
    >>> _nearest("object", knife, ["ButterKnife"], {"Toaster"}, scene, set(scene), K(), []).cls
    'ButterKnife'
    >>> _nearest("object", knife, ["ButterKnife"], {"Toaster"}, SceneTypes(scene), set(scene), K(), []).cls
    'Knife'
    """
    positions = getattr(scene, "positions", None)
    if not near or not positions:
        return c
    kind = "Pickupable" in knowledge.affords(c.cls)
    dist: dict[str, float] = {}
    for n in {c.cls, *cands}:
        if n in types and n not in near and ("Pickupable" in knowledge.affords(n)) == kind:
            ds = [d for x in near if (d := scene.distance(n, x)) is not None]
            if ds:
                dist[n] = min(ds)
    if len(dist) < 2:
        return c
    best, *rest = sorted(dist, key=lambda n: (dist[n], n))
    other = min(dist[n] for n in rest)
    if best == c.cls or dist[best] * 2 > other or other - dist[best] < NEARER_BY_M:
        return c
    notes.append(f"{slot} {best} rather than {c.cls}: the scene's {best} stands {dist[best]:.2f} m from the "
                 f"{', '.join(sorted(near))} the texts locate it by, the {c.cls} {dist.get(c.cls, float('inf')):.2f} m")
    return _Cls(c.mention, best, knowledge.slices_into(best) if c.source_of is not None else None)


def _countable(c: _Cls, count: int, cands: Iterable[str], scene: Any, knowledge: Any, notes: list[str]) -> _Cls:
    """The reading, or the first of ``cands`` of its kind the scene has ``count`` of where it has fewer of the read class.

    >>> from planner.goal.scene import SceneTypes
    >>> class K:
    ...     def affords(self, n): return {"Pickupable"}
    >>> knives = _Cls(Mention(0, 1, "knives", "class", ("Knife",)), "ButterKnife", None)
    >>> scene = SceneTypes({"Knife", "ButterKnife"}, counts={"Knife": 2, "ButterKnife": 1})
    >>> notes = []
    >>> _countable(knives, 2, ["ButterKnife", "Knife"], scene, K(), notes).cls, notes[0].split(":")[0]
    ('Knife', 'object Knife rather than ButterKnife')
    >>> _countable(knives, 2, ["Knife"], SceneTypes({"Knife", "ButterKnife"}, counts={"Knife": 1, "ButterKnife": 1}), K(), []).cls
    'ButterKnife'
    """
    if scene.count(c.cls) >= count:
        return c
    kind = "Pickupable" in knowledge.affords(c.cls)
    fit = next((n for n in dict.fromkeys(cands) if n != c.cls and scene.count(n) >= count
                and ("Pickupable" in knowledge.affords(n)) == kind), None)
    if fit is None:
        return c
    notes.append(f"object {fit} rather than {c.cls}: the goal needs {count} and the scene has {scene.count(c.cls)} "
                 f"{c.cls} but {scene.count(fit)} {fit}")
    return _Cls(c.mention, fit, None)


BACK = frozenset("back return returns returning".split())  # "put it back", "return the knife"


def _puts_back(toks: Sequence[str]) -> bool:
    """Whether the text returns the object to where it was: "put it back", "return the knife".

    >>> _puts_back("wash a knife and put it back".split()), _puts_back("walk back to the sink".split())
    (True, False)
    """
    for i, w in enumerate(toks):
        if w in ("return", "returns", "returning") or w == "back" and any(x in PUT_MARKERS for x in toks[max(0, i - 3):i]):
            return True
    return False


CARRY_VERBS = frozenset("move moves moving bring brings bringing carry carries carrying take takes taking".split())


def _goes_into(toks: Sequence[str], m: Mention) -> bool:
    """Whether "to", "into" or "onto" stands right before the mention, past its determiners and up to two modifiers."""
    i = m.start - 1
    skipped = 0
    while i >= 0 and toks[i] not in ("to", "into", "onto") and (toks[i] in DETERMINERS or skipped < 2) and toks[i] not in PREPOSITIONS:
        skipped += toks[i] not in DETERMINERS
        i -= 1
    return i >= 0 and toks[i] in ("to", "into", "onto")


BESIDE_MARKERS = frozenset("next near beside besides by left right behind front".split())  # beside it, on its level


def _beside_landmark(t: _Text, obj: _Cls, resolve: Any, placed: Mapping[str, frozenset[str]],
                     knowledge: Any) -> tuple[str, str] | None:
    """(landmark class, receptacle class) where the text puts the object beside a thing it names (no receptacle) and
    every instance of that thing stands in one receptacle class that accepts the object."""
    for m in t.mentions:
        if m.kind != "class" or m is obj.mention or _landmark_marker(t.toks, m) not in BESIDE_MARKERS:
            continue
        lm = resolve(m).cls
        where = {r for r in placed.get(lm, frozenset()) if "Receptacle" in knowledge.affords(r)
                 and "Pickupable" not in knowledge.affords(r) and knowledge.accepts(r, obj.source_of or obj.cls)}
        if len(where) == 1:
            return lm, next(iter(where))
    return None


def _puts_away(toks: Sequence[str]) -> bool:
    """Whether the text puts the object away, somewhere it is kept ("put away the bowl", "put the bowl away"), not
    in the trash ("throw it away").

    >>> _puts_away("put away the brown bowl".split()), _puts_away("throw the apple away".split())
    (True, False)
    """
    for i, w in enumerate(toks):
        if w == "away" and any(x in PUT_MARKERS and x not in ("throw", "toss") for x in toks[max(0, i - 6):i]):
            return True
    return False


def _storage(obj: _Cls, types: Iterable[str], knowledge: Any, prior: Mapping[str, float]) -> str | None:
    """The receptacle class of the scene a thing put away is shut in: one that opens, is no pickupable container and
    no rule's place (a fridge chills what is put away in it), and accepts the object; the likeliest in ``prior`` first."""
    places = {p for r in knowledge.rules() for p in r.placed_in}
    cands = [r for r in sorted(types) if "Receptacle" in knowledge.affords(r) and "Openable" in knowledge.affords(r)
             and "Pickupable" not in knowledge.affords(r) and r not in places and knowledge.accepts(r, obj.source_of or obj.cls)]
    return max(cands, key=lambda r: (prior.get(r, 0), r), default=None)


def _headed(m: Mention, head: str) -> bool:
    """Whether a mention's phrase ends with the (stemmed) head word ``head``: "the knife" and "a butter knife" for "knif"."""
    h = head_stem(m.phrase)
    return bool(h) and h == head


def _last_placing_step(st: Sequence[_Text]) -> int | None:
    """The index of the last step with a word that puts something down (:data:`PLACE_VERBS`), or None."""
    return max((i for i, t in enumerate(st) if any(w in PLACE_VERBS for w in t.toks)), default=None)


def _last_place_verb(toks: Sequence[str]) -> int:
    """The position of the last word of ``toks`` that puts something down (the text has one)."""
    return max(i for i, w in enumerate(toks) if w in PLACE_VERBS)


def _container_left_in_place(read: _Cls, learned: _Cls, obj: _Cls, knowledge: Any) -> _Cls | None:
    """The carried receptacle a text put the object in, where the train rates moved the destination off it.

    A phrase read as the destination that names a pickupable receptacle taking the object ("in the
    box", "into a pan"), re-read by the train rates as a fixed receptacle (the sofa the box stands on),
    is the goal's container: the object goes in it, and it stands on the re-read class.
    """
    if learned.cls == read.cls or obj.cls == read.cls:
        return None
    if "Pickupable" not in knowledge.affords(read.cls) or "Pickupable" in knowledge.affords(learned.cls):
        return None
    placed = knowledge.piece_source(obj.cls) or obj.cls
    if not (knowledge.accepts(read.cls, obj.cls) or knowledge.accepts(read.cls, placed)):
        return None
    return read


def _only_place(obj: _Cls, placed: Mapping[str, frozenset[str]] | None, knowledge: Any) -> _Cls | None:
    """The one receptacle class the scene's instances of the object stand in (the floor aside), else None."""
    if not placed:
        return None
    where = sorted(r for r in placed.get(obj.cls, frozenset()) if r != "Floor" and "Receptacle" in knowledge.affords(r)
                   and "Pickupable" not in knowledge.affords(r))
    return _named_or_bare(where[0], ()) if len(where) == 1 else None


def _named_or_bare(cls: str, named: Sequence[_Cls]) -> _Cls:
    """The texts' mention of ``cls`` if they have one, else the class with no words behind it."""
    return next((c for c in named if c.cls == cls), None) or _Cls(Mention(0, 0, cls.lower(), "class", (cls,)), cls, None)


def _rule_places(states: Iterable[str], cls: str, knowledge: Any) -> set[str]:
    """The places and switches of the rules producing ``states`` for ``cls``: where a rule acts, not where it ends."""
    return {p for s in states for r in knowledge.rules_producing(s, cls) for p in (*r.placed_in, *r.activated_by)}


@functools.lru_cache(maxsize=8)
def _light_prior() -> dict[str, int]:
    """How often train (folds 1-4) meant each class as the light, over every phrase it was read from."""
    out: dict[str, int] = {}
    for entry in _slot_rates().get("light", {}).values():
        for cls, (meant, _present) in entry.get("classes", {}).items():
            out[cls] = out.get(cls, 0) + meant
    return out


@functools.lru_cache(maxsize=4096)
def _long_word_stems(text: str) -> frozenset[str]:
    """The stems of the words longer than three letters of a class comment (keyed by the text itself)."""
    return frozenset(stem(w) for w in words(text) if len(w) > 3)


def warm_up() -> None:
    """Read the vendored statistics, word models, shape models and rankers now, as a process's first reading would."""
    for load in (_stats, _rival_stats, _slot_rates, _slot_words, _light_prior, load_plurals, load_rankers):
        load()
    for slot in LEARNED_SLOTS:
        _vocab(slot)
    for steps in (False, True):
        load_shape_model(steps)


def is_plural(word: str) -> bool:
    """An English plural's look: a final s that is not a double s ("books", "knives", but not "glass")."""
    return len(word) >= 3 and word.endswith("s") and not word.endswith("ss")


def _plural_rate(word: str) -> float | None:
    """How often an object noun in this plural form meant two objects in train (folds 1-4); None if not a plural."""
    if not is_plural(word):
        return None
    table = load_plurals()
    two, n = table.get(word, (0, 0))
    if n < SLOT_MIN_SUPPORT:
        two, n = table.get("*", (0, 0))
    return two / n if n else None


@functools.lru_cache(maxsize=1)
def load_plurals() -> dict[str, list[int]]:
    from planner.goal.mine import load_statistics

    return load_statistics().get("slot_rates", {}).get("plurals", {})


def _log_score(row: dict[str, int], model: dict[str, Any], cls: str, doc: frozenset[str], vocab: frozenset[str],
               weight: float = 1.0) -> float:
    """Naive Bayes: log P(cls | rivals present) + ``weight`` × the log likelihoods of the text's words given cls (add-one)."""
    docs = model["docs"]
    ws = model["words"]
    lp = math.log((row.get(cls, 0) + 0.5) / (row["n"] + 1))
    return lp + weight * sum(math.log((ws.get(w, 0) + 1) / (docs + 2)) for w in doc if w in vocab)


PICKED_WITHIN = 4  # words after a pick verb where the class it picks up is named ("pick up the yellow knife")


def _picked_in_steps(st: Sequence[_Text], resolve: Any, knowledge: Any, tools: set[str]) -> _Cls | None:
    """The first pickupable class a step picks up: named within :data:`PICKED_WITHIN` words after a pick verb, no tool
    of the read states ("pick up the pen" rather than the book the step before walks to)."""
    for t in st:
        for i, tok in enumerate(t.toks):
            if tok not in PICK_VERBS:
                continue
            for m in t.mentions:
                if m.kind == "class" and i < m.start <= i + PICKED_WITHIN:
                    c = resolve(m)
                    if "Pickupable" in knowledge.affords(c.cls) and c.cls not in tools:
                        return c
    return None


@functools.lru_cache(maxsize=8)
def _object_words() -> dict[str, Any]:
    """Which object class a word no label covers stood for in train texts naming no pickupable class
    (:func:`planner.goal.mine.mine_object_words`)."""
    from planner.goal.mine import load_statistics

    return load_statistics().get("object_words", {})


OBJECT_WORD_SHARE = 0.5  # of a word's train texts, among the classes it can mean here, the share one class must have
OBJECT_WORD_LIFT = 3.0  # and how many times that class's base rate its share of all the word's texts is: "walk" has none


def _word_class(row: Mapping[str, int] | None, cands: Sequence[str], prior: Mapping[str, int],
                min_support: int) -> tuple[float, str] | None:
    """(share, class) a word's train counts give among ``cands``, when the word qualifies (:data:`OBJECT_WORD_SHARE`,
    :data:`OBJECT_WORD_LIFT`, ``min_support`` texts among them), else None."""
    if not row:
        return None
    counts = {c: row.get(c, 0) for c in cands}
    n = sum(counts.values())
    if n < min_support:
        return None
    cls, k = max(counts.items(), key=lambda kv: (kv[1], kv[0]))
    share = k / n
    return (share, cls) if share >= OBJECT_WORD_SHARE and _lift(row, prior, cls) >= OBJECT_WORD_LIFT else None


def _lift(row: Mapping[str, int], prior: Mapping[str, int], cls: str) -> float:
    """How many times more often a word's texts meant ``cls`` than all such words' texts did (0 without a base rate)."""
    base = prior.get(cls, 0) / (sum(prior.values()) or 1)
    return (row.get(cls, 0) / (sum(row.values()) or 1)) / base if base else 0.0


def _object_from_words(texts: Sequence[_Text], states: Sequence[str], tools: set[str], knowledge: Any,
                       types: set[str] | None) -> tuple[_Cls, str] | None:
    """The object class a word of the texts stands for when no label names one ("a heated tray": Plate), with a note.

    The classes it may be are the scene's pickupable ones (every pickupable class without a scene) that are no
    tool of the read states and can be put in them. A word counts when the train texts in which it named no
    class had one of those classes as their object in at least :data:`OBJECT_WORD_SHARE` of the cases among
    them, and when that class's share of all the word's texts is :data:`OBJECT_WORD_LIFT` times its base rate
    (:func:`_lift`). The first text with such a word gives the reading. None when no word qualifies.
    """
    table = _object_words()
    words_, prior = table.get("words", {}), table.get("prior", {})
    if not words_:
        return None
    pool = types if types is not None else set(knowledge.classes())
    cands = sorted(c for c in pool if "Pickupable" in knowledge.affords(c) and c not in tools
                   and knowledge.piece_source(c) is None and all(OfflineReader._producible(s, c, knowledge) for s in states))
    if not cands:
        return None
    min_support = int(table.get("min_support", 5))
    for t in texts:
        covered = {i for m in t.mentions for i in range(m.start, m.end)}
        best: tuple[float, str, str, int] | None = None
        for i, tok in enumerate(t.toks):
            if i in covered or len(tok) < 3 or tok in GRAMMAR:
                continue
            hit = _word_class(words_.get(stem(tok)), cands, prior, min_support)
            if hit is not None and (best is None or hit[0] > best[0]):
                best = (*hit, tok, i)
        if best is not None:
            share, cls, tok, i = best
            m = Mention(i, i + 1, tok, "class", (cls,))
            return _Cls(m, cls, None), (f"object {cls} read from the word {tok!r} (no label names a pickupable class; "
                                        f"in ALFRED train texts like it, {share:.0%} of those meaning a class of this scene meant {cls})")
    return None


@functools.lru_cache(maxsize=8)
def _place_words() -> dict[str, Any]:
    """Which destination a word no label covers stood for in train place phrases (:func:`planner.goal.mine.mine_place_words`)."""
    from planner.goal.mine import load_statistics

    return load_statistics().get("place_words", {})


PLACE_PHRASE_WORDS = 5  # the words after a placing preposition read as the place it names


def place_phrases(t: _Text, knowledge: Any) -> list[list[str]]:
    """The words no label covers of each place phrase that names no receptacle ("on top of the water tank": top, water, tank).

    A place phrase follows a placing preposition (:data:`PLACING`), through "of", up to the next other
    preposition or joining word, at most :data:`PLACE_PHRASE_WORDS` words.

    >>> from planner.goal.reader import Lexicon
    >>> from planner.knowledge import Knowledge
    >>> from planner.solver import default_sdt
    >>> k = Knowledge.of(default_sdt())
    >>> place_phrases(_text(Lexicon.of(k), "Put two soaps on the flusher and then in the tub", k), k)
    [['flusher']]
    """
    at = {i: m for m in t.mentions for i in range(m.start, m.end)}
    out = []
    for i, tok in enumerate(t.toks):
        if tok not in PLACING:
            continue
        words_, names_receptacle = [], False
        for j in range(i + 1, min(len(t.toks), i + 1 + PLACE_PHRASE_WORDS)):
            w = t.toks[j]
            m = at.get(j)
            if m is None and (w in PREPOSITIONS and w != "of" or w in JOINING or w in _GRAMMAR_WORDS or w in PUT_MARKERS):
                break
            if m is not None:
                if m.kind == "class" and any("Receptacle" in knowledge.affords(n) for n in m.names):
                    names_receptacle = True
                    break
                continue
            if w not in GRAMMAR and len(w) > 2:
                words_.append(w)
        if words_ and not names_receptacle:
            out.append(words_)
    return out


def _place_from_words(texts: Sequence[_Text], obj: _Cls, mrecep: _Cls | None, tools: set[str], knowledge: Any,
                      types: set[str] | None) -> tuple[_Cls, str] | None:
    """The destination a word of a place phrase stands for when no label names one ("on the flusher": Toilet), with a note.

    The classes it may be are the scene's receptacles (every class without a scene) that accept what is
    carried (the container, else the object) and are no tool of the read states; the word must qualify as
    in :func:`_object_from_words`. The summary's phrases come first.
    """
    table = _place_words()
    words_, prior = table.get("words", {}), table.get("prior", {})
    if not words_:
        return None
    carried = mrecep.cls if mrecep is not None else obj.cls
    pool = types if types is not None else set(knowledge.classes())
    cands = sorted(c for c in pool if "Receptacle" in knowledge.affords(c) and c not in tools and c != carried
                   and c != obj.cls and knowledge.accepts(c, carried))
    if not cands:
        return None
    min_support = int(table.get("min_support", 5))
    for t in texts:
        best: tuple[float, str, str] | None = None
        for phrase in place_phrases(t, knowledge):
            for tok in phrase:
                hit = _word_class(words_.get(stem(tok)), cands, prior, min_support)
                if hit is not None and (best is None or hit[0] > best[0]):
                    best = (*hit, tok)
        if best is not None:
            share, cls, tok = best
            i = t.toks.index(tok)
            return _Cls(Mention(i, i + 1, tok, "class", (cls,)), cls, None), (
                f"destination {cls} read from the word {tok!r} (no label names the place; in ALFRED train place "
                f"phrases, {share:.0%} of those meaning a receptacle of this scene that takes the {carried} meant {cls})")
    return None


def _state_fits(state: str, cls: str, knowledge: Any) -> bool:
    """A state a class can be put in by an action's effect (e.g. On for a Toggleable lamp)."""
    from planner.goal.validate import affordable_states

    return state in affordable_states(cls, knowledge)


def _labels_of(knowledge: Any, name: str) -> list[Any]:
    idx = getattr(knowledge, "_labels_by_name", None)
    if idx is None:
        idx = {}
        for lab in knowledge.labels():
            idx.setdefault(lab.name, []).append(lab)
        knowledge._labels_by_name = idx
    return idx.get(name, [])


def _is_light(cls: str, knowledge: Any, activators: set[str]) -> bool:
    aff = knowledge.affords(cls)
    return "Toggleable" in aff and "Receptacle" not in aff and "Pickupable" not in aff and cls not in activators \
        and "Openable" not in aff


def _landmark(toks: list[str], m: Mention) -> bool:
    """Whether the mention only locates the place: "next to the sink", "under the sink", "in front of the toaster"."""
    return _landmark_marker(toks, m) is not None


def _landmark_marker(toks: list[str], m: Mention) -> str | None:
    """The word of :data:`LANDMARK_MARKERS` that makes the mention a landmark ("under" in "under the sink"), or None."""
    i = m.start - 1
    while i >= 0 and toks[i] in DETERMINERS:
        i -= 1
    if i >= 0 and toks[i] in ("to", "of"):
        i -= 1
    return toks[i] if i >= 0 and toks[i] in LANDMARK_MARKERS else None


def _container_of(cands: list[_Cls], toks: list[str], knowledge: Any) -> tuple[_Cls, _Cls] | None:
    """(container, object) when one pickupable receptacle is said to hold another named object.

    "a bowl with a spoon" / "a mug containing a pen" (a container marker after the receptacle), or
    "a spoon in a bowl" / "a slice of apple on a plate" (a placing preposition before it).
    """
    for p in cands:
        if "Receptacle" not in knowledge.affords(p.cls):
            continue
        for x in cands:
            if x.cls == p.cls:
                continue
            nxt = p.mention.end
            # "a cup with a knife in it" says the cup holds it, whatever the SDT's sensible placements are
            if x.mention.start > p.mention.start and nxt < len(toks) and toks[nxt] in CONTAINER_MARKERS \
                    and x.mention.start - nxt <= 6:
                return p, x
            if not knowledge.accepts(p.cls, x.cls):
                continue
            after = toks[x.mention.end:x.mention.end + 2]  # "take a cup and put a knife in it"
            if x.mention.start > p.mention.start and len(after) == 2 and after[0] in PLACING and after[1] in ("it", "them"):
                return p, x
            if x.mention.end <= p.mention.start and p.mention.start - x.mention.end <= 3 and \
                    any(toks[i] in PLACING for i in range(x.mention.end, p.mention.start)):
                return p, x
            a, b = sorted((p, x), key=lambda c: c.mention.start)  # "a glass and a knife", "the knife and the bowl"
            if 0 < b.mention.start - a.mention.end <= 2 and "and" in toks[a.mention.end:b.mention.start] and \
                    "Receptacle" not in knowledge.affords(x.cls):
                return p, x
    return None


WHERE_CLAUSE = frozenset("that which is was s sits sat sitting lying resting standing currently now".split())


def _describes_where(toks: list[str], thing: Mention, place: Mention) -> bool:
    """Whether ``place`` comes in a clause that says where ``thing`` stands: "the apple that is in the fridge",
    "the mug sitting on the table" (a place to take it from, not to put it)."""
    between = toks[thing.end:place.start]
    if not between or not any(w in WHERE_CLAUSE and w != "s" for w in between):  # "CD's in the drawer" is a plural
        return False
    preps = [w for w in between if w in STANDING_IN]
    return len(preps) == 1 and all(w in WHERE_CLAUSE or w in STANDING_IN or w in DETERMINERS for w in between)


def _marked(toks: list[str], m: Mention, markers: frozenset[str]) -> bool:
    """Whether one of ``markers`` stands before the mention, skipping determiners and modifiers ("from the bottom left
    cupboard"). An ordinal's "from" tells a position, not a source: "on the second from the bottom shelf".

    >>> toks = "put the bottle on the second from the bottom shelf".split()
    >>> _marked(toks, Mention(9, 10, "shelf", "class", ("Shelf",)), SOURCE_MARKERS)
    False
    >>> _marked("take the bottle from the bottom shelf".split(), Mention(6, 7, "shelf", "class", ("Shelf",)), SOURCE_MARKERS)
    True
    """
    stop = PREPOSITIONS | PUT_MARKERS | SOURCE_MARKERS | CONTAINER_MARKERS
    i = m.start - 1
    skipped = 0
    while i >= 0 and skipped < 4 and (toks[i] not in stop and toks[i] not in markers or _ordinal_from(toks, i)):
        i -= 1
        skipped += 1
    if i >= 0 and toks[i] == "of" and i >= 1 and toks[i - 1] in markers:  # "out of the fridge"
        return True
    return i >= 0 and toks[i] in markers


def _ordinal_from(toks: list[str], i: int) -> bool:
    """``toks[i]`` is the "from" of "the second from the left", "the third one from the top"."""
    if toks[i] != "from" or i < 1:
        return False
    j = i - 2 if toks[i - 1] == "one" and i >= 2 else i - 1
    return toks[j] in ORDINALS


GOING_TO = frozenset("to toward towards face facing reach approach".split())


def _goes_to(toks: list[str], m: Mention) -> bool:
    """Whether the mention is where the agent goes: "walk to the small table", "face the desk" (not "to stand").

    >>> toks = "walk to the small table".split()
    >>> _goes_to(toks, Mention(4, 5, "table", "class", ("SideTable",))), _goes_to("go left to stand".split(), Mention(3, 4, "stand", "class", ("SideTable",)))
    (True, False)
    """
    i, det = m.start - 1, False
    while i >= 0 and m.start - i <= 4 and toks[i] not in GOING_TO:
        if toks[i] in _GRAMMAR_WORDS:  # "go to the left and stand": the clause ended
            return False
        det = det or toks[i] in DETERMINERS
        i -= 1
    return i >= 0 and toks[i] in GOING_TO and det


SWITCH_VERBS = frozenset("turn turns turned turning switch switches switched switching flip flick power".split())


def _consistent(states: list[str], main: _Text, knowledge: Any, notes: list[str]) -> list[str]:
    """The states without those that contradict one said before them in the summary: two values of one property
    ("microwave the cold potato": Hot, not Hot and Cold, which no object can be at once). The first said is the
    action asked for; a later adjective describes the object as it is."""
    sem = knowledge.state_semantics()
    first: dict[str, float] = {}
    for m in main.mentions:  # a verb's state ("microwave" names the Microwave, whose rule heats) counts where it stands
        said = m.names[0] if m.kind == "state" else OfflineReader._verb_state(m, main.toks, knowledge)
        if said:
            first.setdefault(said, m.start)
    kept: list[str] = []
    for s in sorted(states, key=lambda s: first.get(s, math.inf)):
        rival = next((k for k in kept if k in sem and s in sem and sem[k].prop == sem[s].prop and sem[k].value != sem[s].value), None)
        if rival is None:
            kept.append(s)
        else:
            notes.append(f"state {s} dropped: it contradicts {rival}, said first")
    return [s for s in states if s in kept]


HOLD_VERBS = frozenset("pick picks picking grab grabs hold holds holding carry carries take takes get fetch bring lift".split())
PUTTING = PLACE_VERBS | frozenset("move moves moving".split())


def _holds(toks: Sequence[str]) -> bool:
    """Whether the words say to hold something and not to put it anywhere ("pick up the apple", "bring me a mug").

    >>> _holds("pick up the apple".split()), _holds("pick up the apple and put it down".split())
    (True, False)
    >>> _holds("hand me the remote".split()), _holds("give me a mug".split()), _holds("with a bat in hand".split())
    (True, True, False)
    """
    handing = any(w in ("hand", "give", "pass") and nxt in ("me", "over") for w, nxt in zip(toks, toks[1:]))
    return (handing or any(w in HOLD_VERBS for w in toks)) and not any(w in PUTTING for w in toks)


def _a_purpose(toks: Sequence[str], m: Mention, mentions: Sequence[Mention]) -> bool:
    """Whether a state word is a gerund naming what a thing is for, between a determiner and its noun: "the
    cleaning spray", "a cooking pot" (a spray for cleaning, not one to be cleaned); "cooking potatoes" is a verb.

    >>> ms = [Mention(2, 3, "cleaning", "state", ("Clean",)), Mention(3, 4, "spray", "class", ("SprayBottle",))]
    >>> _a_purpose("put the cleaning spray away".split(), ms[0], ms)
    True
    >>> ms = [Mention(0, 1, "cooking", "state", ("Hot",)), Mention(1, 2, "potatoes", "class", ("Potato",))]
    >>> _a_purpose("cooking potatoes in the microwave".split(), ms[0], ms)
    False
    """
    return toks[m.end - 1].endswith("ing") and m.start >= 1 and toks[m.start - 1] in DETERMINERS \
        and any(x.kind == "class" and x.start == m.end for x in mentions)


def _a_switching_verb(toks: Sequence[str], m: Mention) -> bool:
    """Whether a class mention is a switching verb ("switch the lamp on", "switch off the light"), not the light switch:
    one word of :data:`SWITCH_VERBS`, no determiner before it, and a determiner, "on" or "off" after it.

    >>> _a_switching_verb("switch the lamp on".split(), Mention(0, 1, "switch", "class", ("LightSwitch",)))
    True
    >>> _a_switching_verb("flip the switch on the wall".split(), Mention(2, 3, "switch", "class", ("LightSwitch",)))
    False
    """
    if m.kind != "class" or m.end - m.start != 1 or toks[m.start] not in SWITCH_VERBS or m.end >= len(toks):
        return False
    if m.start >= 1 and toks[m.start - 1] in DETERMINERS:
        return False
    return toks[m.end] in DETERMINERS or toks[m.end] in ("on", "off")


PLACE_PHRASE_STARTS = DETERMINERS | frozenset(NUMBERS) | frozenset("top to of".split())  # "on top of", "on to", "off of"


def _a_preposition(toks: Sequence[str], m: Mention, mentions: Sequence[Mention] = ()) -> bool:
    """Whether a state word that is also a preposition ("on", "off") is one here: a place follows it (a determiner,
    "top of", "to", or a class) and no switching verb comes right before it ("the mug on the table", "on top of
    the toilet", "off the counter", "on counter"; not "turn on the lamp" nor "turn the lamp on").

    >>> _a_preposition("put the mug on the table".split(), Mention(3, 4, "on", "state", ("On",)))
    True
    >>> _a_preposition("turn on the lamp".split(), Mention(1, 2, "on", "state", ("On",)))
    False
    """
    if m.phrase not in PREPOSITIONS or m.end >= len(toks):
        return False
    if toks[m.end] not in PLACE_PHRASE_STARTS and not any(x.start == m.end and x.kind == "class" for x in mentions):
        return False
    return not (m.start >= 1 and toks[m.start - 1] in SWITCH_VERBS)


def _present_first(cands: list[_Cls], types: set[str] | None) -> list[_Cls]:
    if types is None:
        return cands
    def here(c: _Cls) -> bool:
        return c.cls in types or (c.source_of is not None and c.cls in types)
    return [c for c in cands if here(c)] + [c for c in cands if not here(c)]


def _no_object_note(instruction: str, lex: Lexicon, knowledge: Any, types: set[str] | None) -> str:
    """Which words the ontology did not know, their closest labels, and what the scene offers."""
    unknown = [w for w in dict.fromkeys(words(instruction)) if len(w) > 2 and stem(w) not in lex.stems and w not in _GRAMMAR]
    label_words = sorted({lab.phrase for labs in lex.index.values() for lab in labs if lab.kind == "class"})
    hints = []
    for w in unknown:  # only misspellings are worth naming; most unknown words are verbs and articles
        close = difflib.get_close_matches(w, label_words, n=3, cutoff=0.75)
        if close:
            hints.append(f"{w!r} (did you mean {', '.join(close)}?)")
    msg = "no pickupable object class is named in the instruction"
    if hints:
        msg += "; unknown words: " + ", ".join(hints)
    if types:
        here = sorted(t for t in types if "Pickupable" in knowledge.affords(t))
        if here:
            more = f" and {len(here) - 12} more" if len(here) > 12 else ""  # say the list is cut
            msg += "; pickupable types in this scene: " + ", ".join(here[:12]) + more
    return msg


class OpenOfflineReader(OfflineReader):
    """The offline reader with no ALFRED task prior (``OfflineReader(prior="open")``), registered as ``offline-open``."""

    name = "offline-open"

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("prior", "open")
        super().__init__(**kwargs)
