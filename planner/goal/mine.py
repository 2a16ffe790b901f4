"""Vocabulary and statistics mined from ALFRED's train annotations, never from the splits we report.

The train split is vendored (``planner/data/alfred_train_annotations.json.gz``, ALFRED, MIT).
Its trajectories are cut into :data:`FOLDS` folds by a hash of the task name (all trials of one
task share a fold); fold :data:`HELD_OUT` is never mined, so accuracy on it is out of sample.

Five products:

* candidate ``skos:altLabel`` phrases (:func:`mine_labels`): word sequences the ontology's labels do
  not cover that name one class of the task's ``pddl_params`` almost every time they occur. A person
  reviews them and writes the ones kept into ``ontology/sdt-objects.ttl`` as ``skos:altLabel`` with a
  ``skos:editorialNote`` giving their provenance, so they are ontology content like every other label.
* ambiguity statistics (:func:`mine_statistics`): for a phrase that names several classes, how often
  ALFRED meant each when both were in the scene ("knife" → Knife or ButterKnife). Vendored as
  ``planner/data/alfred_train_goal_stats.json`` and read by the offline goal reader. The same file
  holds the object words (:func:`mine_object_words`): which object a word that is no label stood for
  ("tray", "fruit", "disk") in texts naming no pickupable class.

* goal-shape models (:func:`mine_shapes`, ``alfred_train_goal_shapes.json``): a goal's states,
  count, container and light predicted from the words (:mod:`planner.goal.shape`).
* destination rankers (:func:`mine_rankers`, ``alfred_train_goal_rankers.json``): the weight of
  each kind of textual evidence for a receptacle being the destination (:mod:`planner.goal.rank`).
* word counts (:func:`mine_words`, ``alfred_train_words.json``): how often the texts use each word,
  so that the spelling corrector (:mod:`planner.goal.spelling`) leaves the words people write alone.

``python -m planner.goal.mine --labels`` prints the label candidates; ``--write-words --write-stats
--write-shapes --write-rankers`` regenerates the four files in that order (each is read by the
reader the next one is fitted with). The shape threshold and the rankers' margins are chosen on
fold 1 with models fitted to folds 2-4, never on fold 0. ``--cross-validate`` reads each of folds 1-4
with all three products mined from the other three, the reader's accuracy on text its products never saw.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import gzip
import json
import os
import zlib
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
TRAIN_ANNOTATIONS = DATA_DIR / "alfred_train_annotations.json.gz"
STATS_FILE = DATA_DIR / "alfred_train_goal_stats.json"
MODELS_ENV = "SDT_GOAL_MODELS"  # a directory of mined products that replaces the vendored ones
FOLDS = 5
HELD_OUT = 0
SOURCE = "ALFRED (askforalfred/alfred, MIT), data/json_2.1.0/train annotations"


def models_dir() -> Path:
    """Where the mined products (statistics, shapes, rankers) are read and written: ``$SDT_GOAL_MODELS``,
    else the vendored ``planner/data``."""
    d = os.environ.get(MODELS_ENV)
    return Path(d) if d else DATA_DIR


def use_models(directory: str | Path | None) -> None:
    """Read the mined products from ``directory`` from now on (None: the vendored ones), in this process
    and the processes it starts."""
    if directory is None:
        os.environ.pop(MODELS_ENV, None)
    else:
        os.environ[MODELS_ENV] = str(directory)
    _clear_reader_caches()


def scene_fold_of(floor_plan: str) -> int:
    """The scene fold of a floor plan (a stable hash, as :func:`fold_of` is for tasks): products mined
    without one scene fold read its floor plans as scenes never seen.

    >>> scene_fold_of("FloorPlan11"), scene_fold_of("FloorPlan1")
    (0, 1)
    """
    return zlib.crc32(floor_plan.encode("utf-8")) % FOLDS


def fold_of(task: str) -> int:
    """The fold of a trajectory key (``<task>/<trial>``): a stable hash of the task name."""
    return zlib.crc32(task.split("/")[0].encode("utf-8")) % FOLDS


def load_train() -> list[dict[str, Any]]:
    """The 6,529 train trajectories (``task``, ``task_type``, ``scene``, ``pddl_params``, ``anns``)."""
    with gzip.open(TRAIN_ANNOTATIONS, "rt", encoding="utf-8") as fh:
        return json.load(fh)["trajectories"]


def iter_annotations(trajs: Iterable[Mapping[str, Any]], *, folds: Iterable[int] | None = None) -> Iterator[dict[str, Any]]:
    """One item per annotation: ``task_desc``, ``high_descs``, ``pddl_params``, ``task_type``, ``floor_plan``, ``fold``."""
    wanted = set(folds) if folds is not None else None
    for t in trajs:
        f = fold_of(t["task"])
        if wanted is not None and f not in wanted:
            continue
        for i, a in enumerate(t["anns"]):
            yield {"task": t["task"], "repeat_idx": i, "task_desc": a["task_desc"], "high_descs": list(a.get("high_descs") or []),
                   "pddl_params": t["pddl_params"], "task_type": t["task_type"], "floor_plan": t["scene"], "fold": f}


def targets(pddl_params: Mapping[str, Any]) -> set[str]:
    """The classes a task's ``pddl_params`` name (object, movable receptacle, parent, lamp)."""
    keys = ("object_target", "mrecep_target", "parent_target", "toggle_target")
    return {str(pddl_params[k]) for k in keys if pddl_params.get(k)}


def _unmatched_ngrams(text: str, lex: Any, n_max: int = 2) -> tuple[set[tuple[str, ...]], set[str]]:
    """Stemmed n-grams of the words no ontology label covers, and the classes the labels named."""
    from planner.goal.reader import stem, words

    toks = words(text)
    covered = [False] * len(toks)
    named: set[str] = set()
    for m in lex.mentions(text):
        for i in range(m.start, m.end):
            covered[i] = True
        if m.kind == "class":
            named.update(m.names)
    grams: set[tuple[str, ...]] = set()
    run: list[str] = []
    for tok, cov in [*zip(toks, covered), ("", True)]:
        if not cov and len(tok) > 2:
            run.append(stem(tok))
            continue
        for n in range(1, n_max + 1):
            for i in range(len(run) - n + 1):
                grams.add(tuple(run[i: i + n]))
        run = []
    return grams, named


def mine_labels(items: Iterable[Mapping[str, Any]], knowledge: Any, *, min_support: int = 6, min_precision: float = 0.9,
                min_unnamed: float = 0.6) -> list[dict[str, Any]]:
    """Phrases that stand for one class: ``P(class in pddl_params | phrase) >= min_precision`` and, when the
    phrase occurs with that class, the class's own labels are absent at least ``min_unnamed`` of the time."""
    from planner.goal.reader import Lexicon

    lex = Lexicon.of(knowledge)
    seen: Counter[tuple[str, ...]] = Counter()
    with_cls: dict[tuple[str, ...], Counter[str]] = defaultdict(Counter)
    unnamed: dict[tuple[str, ...], Counter[str]] = defaultdict(Counter)
    surface: dict[tuple[str, ...], Counter[str]] = defaultdict(Counter)
    from planner.goal.reader import stem, words

    for it in items:
        text = " . ".join([it["task_desc"], *it["high_descs"]])
        grams, named = _unmatched_ngrams(text, lex)
        tg = targets(it["pddl_params"])
        toks = words(text)
        stems = [stem(t) for t in toks]
        for g in grams:
            seen[g] += 1
            for c in tg:
                with_cls[g][c] += 1
                if c not in named:
                    unnamed[g][c] += 1
            for i in range(len(stems) - len(g) + 1):  # the commonest spelling becomes the label
                if tuple(stems[i: i + len(g)]) == g:
                    surface[g][" ".join(toks[i: i + len(g)])] += 1
                    break
    classes = set(knowledge.classes())
    out = []
    for g, n in seen.items():
        if n < min_support or not with_cls[g]:
            continue
        cls, k = with_cls[g].most_common(1)[0]
        if cls not in classes or k / n < min_precision or unnamed[g][cls] / k < min_unnamed:
            continue
        out.append({"phrase": surface[g].most_common(1)[0][0], "class": cls, "support": n, "precision": round(k / n, 3),
                    "unnamed": round(unnamed[g][cls] / k, 3)})
    # a two-word phrase is kept only when neither of its words is a label on its own
    singles = {(o["phrase"], o["class"]) for o in out if " " not in o["phrase"]}
    out = [o for o in out if " " not in o["phrase"] or not any((w, o["class"]) in singles for w in o["phrase"].split())]
    return sorted(out, key=lambda o: (o["class"], -o["support"], o["phrase"]))


def mine_statistics(items: Iterable[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]]) -> dict[str, Any]:
    """For each class phrase, which class of the scene ALFRED meant by it, where that is clear.

    A mention counts for a class of the task's ``pddl_params`` that it names, or, when it names none,
    for the one such class present in the scene that no other mention of the text names ("chair" in
    a scene with only an ArmChair, "tv stand" for ALFRED's Dresser). Phrases seen fewer than three
    times, or always meaning their own label's class, are left out.
    """
    from planner.goal.reader import Lexicon

    lex = Lexicon.of(knowledge)
    amb: dict[str, Counter[str]] = defaultdict(Counter)
    both: dict[str, Counter[str]] = defaultdict(Counter)
    for it in items:
        tg = targets(it["pddl_params"])
        present = scene_types.get(it["floor_plan"], set())
        from planner.goal.readers.offline import modifier
        from planner.goal.reader import words

        raw = [it["task_desc"], *it["high_descs"]]
        texts = []
        for text in raw:  # each class mention, and again with its modifier word ("black table")
            ms_all = lex.mentions(text)
            toks = words(text)
            ms = [m for m in ms_all if m.kind == "class"]
            texts.append([(m, m.phrase) for m in ms] + [(m, f"{w} {m.phrase}") for m in ms if (w := modifier(toks, m, ms_all))])
        def own(m: Any) -> set[str]:  # a piece label ("tomato slice") names its source class too
            return set(m.names) | {s for n in m.names if (s := knowledge.piece_source(n))}

        named = {n for ms in texts for m, _ in ms for n in own(m)}
        for ms in texts:
            for m, key in ms:
                hit = own(m) & tg
                # where the scene has several classes the phrase can name, which one was meant
                rivals = {c for c in (own(m) | set(lex.head_matches(m.phrase, present, knowledge))) if c in present}
                meant_here = rivals & tg
                if len(rivals) > 1 and len(meant_here) == 1:
                    both[key][meant_here.pop()] += 1
                if hit:
                    for n in hit:
                        amb[key][n] += 1
                    continue
                open_ = {c for c in tg - named if c in present}
                if len(open_) == 1:
                    amb[key][open_.pop()] += 1
    out = {}
    for p, c in sorted(amb.items()):
        own = set(next((m.names for m in lex.mentions(p) if m.kind == "class"), ()))
        if sum(c.values()) >= (3 if " " not in p or own else 5) and set(c) - own:
            out[p] = dict(sorted((k, v) for k, v in c.items() if v >= max(2, 0.05 * sum(c.values())) or k in own))
    return {"source": SOURCE, "folds": FOLDS, "held_out_fold": HELD_OUT,
            "fold_rule": "zlib.crc32(task name) % folds; the held-out fold is never mined",
            "ambiguous_phrases": out,
            "when_rivals_present": {p: dict(sorted(c.items())) for p, c in sorted(both.items()) if sum(c.values()) >= 3}}


def mine_object_words(items: Iterable[Mapping[str, Any]], knowledge: Any, *, min_support: int = 5,
                      min_lift: float = 2.0) -> dict[str, Any]:
    """Which object class a word no label covers stood for, in texts that name no pickupable class.

    "Heat a tray", "slice the fruit", "look at the disk under the lamp": the words are no class's
    label (a tray is a Plate only sometimes, fruit is several classes), so they are no synonyms for
    the ontology. Counted over every text (summary or step) whose labels name no pickupable class:
    per stemmed word of three letters or more that is no grammar word, how often the task's object
    was each class (a piece counts as its source). ``prior`` counts every such word's class once,
    the base rate a word has to beat. A word is kept when seen ``min_support`` times and its commonest
    class is ``min_lift`` times its base rate.
    """
    from planner.goal.reader import Lexicon, stem, words
    from planner.goal.readers.offline import GRAMMAR

    lex = Lexicon.of(knowledge)
    table: dict[str, Counter[str]] = defaultdict(Counter)
    prior: Counter[str] = Counter()
    for it in items:
        obj = str(it["pddl_params"]["object_target"])
        obj = knowledge.piece_source(obj) or obj
        for text in [it["task_desc"], *it["high_descs"]]:
            ms = lex.mentions(text)
            if any(m.kind == "class" and "Pickupable" in knowledge.affords(m.names[0]) for m in ms):
                continue
            covered = {i for m in ms for i in range(m.start, m.end)}
            for i, tok in enumerate(words(text)):
                if i in covered or len(tok) < 3 or tok in GRAMMAR:
                    continue
                table[stem(tok)][obj] += 1
                prior[obj] += 1
    return _word_table(table, prior, min_support=min_support, min_lift=min_lift)


def _word_table(table: Mapping[str, Counter[str]], prior: Counter[str], *, min_support: int, min_lift: float) -> dict[str, Any]:
    """The words seen ``min_support`` times whose commonest class has ``min_lift`` times its base rate, with the base rates."""
    total = sum(prior.values()) or 1
    kept = {}
    for w, c in sorted(table.items()):
        n = sum(c.values())
        cls, k = max(c.items(), key=lambda kv: (kv[1], kv[0]))
        if n >= min_support and (k / n) / (prior[cls] / total) >= min_lift:
            kept[w] = dict(sorted(c.items()))
    return {"words": kept, "prior": dict(sorted(prior.items())), "min_support": min_support, "min_lift": min_lift}


def mine_place_words(items: Iterable[Mapping[str, Any]], knowledge: Any, *, min_support: int = 5,
                     min_lift: float = 2.0) -> dict[str, Any]:
    """Which destination a word no label covers stood for, in a place phrase that names no receptacle.

    "Put the soap on the flusher", "place the CD inside the vault": a place phrase is what follows a
    placing preposition (:func:`planner.goal.readers.offline.place_phrases`). Per stemmed word of such a
    phrase that no label covers, how often the task's ``parent_target`` was each class; ``prior`` counts
    every such word's class once. Kept as :func:`mine_object_words` keeps its words.
    """
    from planner.goal.reader import Lexicon, stem
    from planner.goal.readers.offline import _text, place_phrases

    lex = Lexicon.of(knowledge)
    table: dict[str, Counter[str]] = defaultdict(Counter)
    prior: Counter[str] = Counter()
    for it in items:
        dest = it["pddl_params"].get("parent_target")
        if not dest:
            continue
        for text in [it["task_desc"], *it["high_descs"]]:
            t = _text(lex, text, knowledge)
            for phrase in place_phrases(t, knowledge):
                for tok in phrase:
                    table[stem(tok)][str(dest)] += 1
                    prior[str(dest)] += 1
    return _word_table(table, prior, min_support=min_support, min_lift=min_lift)


SLOTS = ("object", "container", "destination", "light")  # the slots of a reading whose class can be re-read


def mine_slot_rates(items: Iterable[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], *,
                    min_support: int = 5, min_rate: float = 0.1, min_word_docs: int = 20) -> dict[str, Any]:
    """For each slot of a reading, which class of the scene the phrase it was read from meant.

    The offline reader (without this layer) reads every annotation, with and without its steps.
    The candidates of a phrase key ("black tabl", "tabl") in a slot are the classes it meant at
    least ``min_support`` times and at least ``min_rate`` of the times the class was in the scene. Per key it keeps ``classes``: for each candidate ``[meant, present]``, the
    annotations where the class was in the scene and those where the oracle's class for the slot
    was it; and ``contexts``: for each set of candidates present together ("DeskLamp+FloorLamp"),
    how often each was meant (``n`` counts all readings in that context). Counts below
    ``min_support`` are left out. ``words`` holds, per slot and rival class, in how many texts
    (the summary, with the steps where they were read) each word occurred that was in at least
    ``min_word_docs`` of them: a naive Bayes model of which rival a text meant. ``plurals``
    counts, per plural object noun of a summary ("books"; "*" for all), ``[meant two, seen]``.
    """
    from planner.goal.oracle import goal_from_pddl
    from planner.goal.reader import goal_frame
    from planner.goal.readers.offline import OfflineReader, is_plural

    reader = OfflineReader(learned_slots=(), use_shape=False, rankers={})  # the layers after the slots' phrases do not matter here
    records: list[tuple[str, str, str, frozenset[str]]] = []
    docs: dict[str, dict[str, list[frozenset[str]]]] = {s: defaultdict(list) for s in SLOTS}
    plurals: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    meant: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    for it in items:
        gold = goal_frame(goal_from_pddl(it["pddl_params"], it["task_type"], knowledge))
        gold["light"] = gold["light"].split(":")[0] if gold["light"] else None
        types = scene_types.get(it["floor_plan"], set())
        if not types:
            continue
        here = frozenset(types | {knowledge.piece_source(t) for t in types if knowledge.piece_source(t)})
        for steps in ((), it["high_descs"]):
            parse = reader.read(it["task_desc"], knowledge, types, list(steps))
            if not steps and parse.slots.get("object_word") and is_plural(w := parse.slots["object_word"][0]):
                plurals[w][1] += 1
                plurals["*"][1] += 1
                if gold["count"] >= 2:
                    plurals[w][0] += 1
                    plurals["*"][0] += 1
            doc = text_words([it["task_desc"], *steps]) | frozenset(parse.slots.get("reading", ()))
            for slot, keys in parse.slots.items():
                g = gold.get(slot)
                if g is None or slot not in SLOTS:
                    continue
                docs[slot][g].append(doc)
                for key in keys:
                    records.append((slot, key, g, here))
                    meant[slot, key][g] += 1
    present: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    for slot, key, g, here in records:
        present[slot, key].update(c for c in meant[slot, key] if c in here)
    # a candidate was meant at least min_support times and at least min_rate of the times it was there
    cands = {sk: {c for c, k in m.items() if k >= min_support and k >= min_rate * present[sk][c]} for sk, m in meant.items()}
    present = defaultdict(Counter)
    ctx: dict[tuple[str, str], dict[str, Counter[str]]] = defaultdict(lambda: defaultdict(Counter))
    for slot, key, g, here in records:
        cs = cands[slot, key]
        there = sorted(cs & here)
        present[slot, key].update(there)
        if len(there) > 1:
            row = ctx[slot, key]["+".join(there)]
            row["n"] += 1
            if g in there:
                row[g] += 1
    out: dict[str, Any] = {s: {} for s in SLOTS}
    for (slot, key), m in sorted(meant.items()):
        classes = {c: [m[c], present[slot, key][c]] for c in sorted(cands[slot, key]) if present[slot, key][c] >= min_support}
        # a key that always meant one class is left out (the phrase's reading stands), unless it is a landmark's
        # ("@under sink" always meant the Cabinet, which the reading "sink" does not name)
        if not (len(classes) > 1 or any(k < n for k, n in classes.values()) or key.startswith("@") and classes):
            continue
        contexts = {c: dict(sorted(row.items())) for c, row in sorted(ctx[slot, key].items()) if row["n"] >= min_support}
        out[slot][key] = {"n": sum(m.values()), "classes": classes, **({"contexts": contexts} if contexts else {})}
    # the words of the texts each class was meant in, for the classes some context has as a rival
    words_out: dict[str, Any] = {}
    for slot in SLOTS:
        rivals = {c for e in out[slot].values() for row in e.get("contexts", {}).values() for c in row if c != "n"}
        df: Counter[str] = Counter(w for c in rivals for d in docs[slot][c] for w in d)
        vocab = {w for w, n in df.items() if n >= min_word_docs}
        words_out[slot] = {c: {"docs": len(docs[slot][c]),
                               "words": dict(sorted(Counter(w for d in docs[slot][c] for w in d if w in vocab).items()))}
                           for c in sorted(rivals)}
    return {"phrases": out, "words": words_out,
            "plurals": {w: v for w, v in sorted(plurals.items()) if v[1] >= min_support or w == "*"}}


def _readings(items: Iterable[Mapping[str, Any]], reader: Any, knowledge: Any, scene_types: Mapping[str, set[str]], *,
              keep: Callable[[dict[str, Any]], bool] = lambda frame: True) -> Iterator[tuple[str, Mapping[str, Any], list[str], Any, dict[str, Any]]]:
    """(mode, item, steps, parse, oracle frame) for each annotation with a known scene, read as a summary and with its steps."""
    from planner.goal.oracle import goal_from_pddl
    from planner.goal.reader import goal_frame

    for it in items:
        gold = goal_frame(goal_from_pddl(it["pddl_params"], it["task_type"], knowledge))
        types = scene_types.get(it["floor_plan"], set())
        if not types or not keep(gold):
            continue
        for mode, steps in (("summary", []), ("steps", list(it["high_descs"]))):
            if mode == "steps" and not steps:
                continue
            yield mode, it, steps, reader.read(it["task_desc"], knowledge, types, steps), gold


def mine_shapes(items: Iterable[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]]) -> dict[str, Any]:
    """Fit the goal-shape models (:mod:`planner.goal.shape`): one for summaries alone, one with the steps.

    Each annotation is read by the offline reader without the shape layer (with the vendored
    statistics); the features are its words and the shape it read, the label the oracle goal's shape.
    """
    from planner.goal.readers.offline import OfflineReader
    from planner.goal.shape import fit, goal_shape, shape_features

    reader = OfflineReader(use_shape=False, rankers={})  # the shape is read before any ranker acts
    examples: dict[str, list[tuple[frozenset[str], str]]] = {"summary": [], "steps": []}
    for mode, it, steps, parse, gold in _readings(items, reader, knowledge, scene_types):
        reading = parse.slots.get("shape", ["none"])[0]
        examples[mode].append((shape_features(it["task_desc"], steps, reading), goal_shape(gold)))
    return {"source": SOURCE, "folds": sorted({int(i["fold"]) for i in items if "fold" in i}),
            "models": {mode: {"examples": len(ex), **fit(ex).to_dict()} for mode, ex in examples.items()}}


def select_shape_threshold(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], *,
                           tune_fold: int, thresholds: Sequence[float] = (0.0, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)) -> tuple[float, dict[float, float]]:
    """The confidence the shape model needs before it re-shapes a reading, chosen inside the mined folds.

    Models fitted to the mined folds but ``tune_fold`` read ``tune_fold``; the mean exact-goal
    accuracy (summary alone and with steps) of each threshold is measured there, and the highest
    threshold within 0.1 point of the best is taken (:func:`conservative_threshold`).
    """
    from planner.goal.reader import accuracy_report
    from planner.goal.readers.offline import OfflineReader
    from planner.goal.shape import ShapeModel

    fitted = mine_shapes([i for i in items if i["fold"] != tune_fold], knowledge, scene_types)["models"]
    models = {False: ShapeModel(fitted["summary"]["labels"], fitted["summary"]["weights"]),
              True: ShapeModel(fitted["steps"]["labels"], fitted["steps"]["weights"])}
    tune = [i for i in items if i["fold"] == tune_fold]
    scores = {}
    for th in thresholds:
        reader = OfflineReader(shape_models=models, shape_threshold=th, rankers={})  # the rankers are fitted after the shapes
        scores[th] = sum(accuracy_report(tune, knowledge, scene_types, steps=s, reader=reader)["accuracy"] for s in (False, True)) / 2
    return conservative_threshold(scores), scores


def write_statistics(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], path: Path,
                     extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Mine the statistics file from ``items`` and write it to ``path`` (which the reader must be reading: the
    slot rates are mined by a reader that reads the statistics written first); returns what was written."""
    stats = {**mine_statistics(items, knowledge, scene_types), "object_words": mine_object_words(items, knowledge),
             "place_words": mine_place_words(items, knowledge), **(extra or {})}
    _write_json(path, stats)
    _clear_reader_caches()
    stats["slot_rates"] = mine_slot_rates(items, knowledge, scene_types)  # read with the statistics just written
    _write_json(path, stats)
    _clear_reader_caches()  # what reads next reads the slot rates too
    return stats


WORD_SLOT_CHOICES = (("light",), ("object", "light"), ("light", "destination"), ("object", "light", "destination"))


def select_word_slots(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], *,
                      tune_folds: Sequence[int], choices: Sequence[tuple[str, ...]] = WORD_SLOT_CHOICES) -> dict[tuple[str, ...], float]:
    """The slots whose rivals the word model weighs (the reader's ``word_slots``), cross-validated inside the mined folds.

    For each of ``tune_folds`` the statistics are mined from the items of the other folds (into a temporary
    models directory, so the vendored ones stay) and that fold is read with each choice, without the shape
    models and rankers fitted after this layer. Returns each choice's exact-goal accuracy over the tune
    folds' annotations, the mean of summary alone and with steps. One fold alone misleads: with statistics
    from folds 2-4 the object's word model lost 1.5 points on fold 1 and gained 1.3 on fold 0.
    """
    scores = cross_validate_reader(items, knowledge, scene_types, tune_folds=tune_folds,
                                   readers={tuple(ws): {"word_slots": tuple(ws)} for ws in choices})
    return {ws: (a + b) / 2 for ws, (a, b) in scores.items()}


WORD_WEIGHT_CHOICES = (1.0, 0.5, 0.3, 0.15, 0.1, 0.05, 0.0)


def select_word_weight(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], *,
                       tune_folds: Sequence[int], choices: Sequence[float] = WORD_WEIGHT_CHOICES) -> dict[float, tuple[float, float]]:
    """How much the word model's words count against the phrase's rates (the reader's ``word_weight``),
    cross-validated as :func:`select_word_slots` is: per choice, (summary alone, with steps) accuracy."""
    return cross_validate_reader(items, knowledge, scene_types, tune_folds=tune_folds,
                                 readers={w: {"word_weight": w} for w in choices})


def cross_validate_reader(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], *,
                          tune_folds: Sequence[int], readers: Mapping[Any, Mapping[str, Any]]) -> dict[Any, tuple[float, float]]:
    """Per reader setting (``OfflineReader`` keywords), the exact-goal accuracy (summary alone, with steps) over the
    tune folds, each read with statistics mined from the other folds, without the shape models and rankers."""
    hits = {key: [0.0, 0.0] for key in readers}
    n = 0
    for fold in tune_folds:
        tune = [i for i in items if i["fold"] == fold]
        scores = _reader_scores([i for i in items if i["fold"] != fold], tune, knowledge, scene_types, readers)
        n += len(tune)
        for key, (a, b) in scores.items():
            hits[key][0] += a * len(tune)
            hits[key][1] += b * len(tune)
    return {key: (a / n, b / n) if n else (a, b) for key, (a, b) in hits.items()}


@contextlib.contextmanager
def _temporary_models() -> Iterator[Path]:
    """A fresh models directory the reader reads while the block runs; the products read before are read again after."""
    import tempfile

    before = os.environ.get(MODELS_ENV)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            use_models(tmp)
            yield Path(tmp)
        finally:
            use_models(before)


def _reader_scores(mined: Sequence[Mapping[str, Any]], tune: Sequence[Mapping[str, Any]], knowledge: Any,
                   scene_types: Mapping[str, set[str]], readers: Mapping[Any, Mapping[str, Any]]) -> dict[Any, tuple[float, float]]:
    from planner.goal.reader import accuracy_report
    from planner.goal.readers.offline import OfflineReader

    with _temporary_models() as tmp:
        write_statistics(mined, knowledge, scene_types, tmp / STATS_FILE.name)
        scores = {}
        for key, kwargs in readers.items():
            reader = OfflineReader(**{**kwargs, "use_shape": False, "rankers": {}})
            scores[key] = tuple(accuracy_report(tune, knowledge, scene_types, steps=st, reader=reader)["accuracy"]
                                for st in (False, True))
    return scores


def conservative_threshold(scores: Mapping[float, float], tolerance: float = 0.001) -> float:
    """The highest threshold within ``tolerance`` of the best accuracy: a reading is re-shaped only when needed.

    >>> conservative_threshold({0.3: 0.7512, 0.5: 0.7504, 0.7: 0.7456})
    0.5
    """
    best = max(scores.values())
    return max(th for th, a in scores.items() if a >= best - tolerance)


def destination_prior(items: Iterable[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]]) -> dict[str, float]:
    """P(a receptacle class is the destination | it is in the scene), smoothed, over the items' oracle goals."""
    from planner.goal.oracle import goal_from_pddl
    from planner.goal.reader import goal_frame

    meant: Counter[str] = Counter()
    present: Counter[str] = Counter()
    for it in items:
        frame = goal_frame(goal_from_pddl(it["pddl_params"], it["task_type"], knowledge))
        gold = frame["destination"]
        if gold is None:
            continue
        recs = [t for t in scene_types.get(it["floor_plan"], ()) if "Receptacle" in knowledge.affords(t)]
        present.update(recs)
        meant[gold] += gold in recs
    return {c: round((meant[c] + 1) / (n + 2), 5) for c, n in sorted(present.items())}


# the rankers weigh each pair of evidence features together too: over folds 1-4, each read with rankers fitted
# to the other three, 13,050 / 13,713 destinations right against 13,023 / 13,622 with the features alone
# (summary / with steps; 4 of 4 folds gain in both)
RANKER_CROSSES = True


def mine_rankers(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]],
                 margins: Mapping[str, float] | None = None) -> dict[str, Any]:
    """Fit the destination rankers (:mod:`planner.goal.rank`), one for summaries alone, one with the steps.

    Each annotation is read by the offline reader without a ranker; its destination candidates and
    their evidence, with the oracle's destination, are one example.
    """
    from planner.goal.rank import fit_ranker
    from planner.goal.readers.offline import OfflineReader

    prior = destination_prior(items, knowledge, scene_types)
    reader = OfflineReader(rankers={"prior": prior})
    examples: dict[str, list[tuple[dict[str, dict[str, float]], str]]] = {"summary": [], "steps": []}
    for mode, _it, _steps, parse, gold in _readings(items, reader, knowledge, scene_types,
                                                   keep=lambda frame: frame["destination"] is not None):
        cands = parse.candidates.get("destination")
        if cands:
            examples[mode].append((cands, gold["destination"]))
    rankers = {}
    for mode, ex in examples.items():
        r = fit_ranker(ex, crosses=RANKER_CROSSES)
        r.margin = (margins or {}).get(mode, 0.5)
        rankers[f"destination:{mode}"] = {**r.to_dict(), "examples": len(ex)}
    return {"source": SOURCE, "folds": sorted({int(i["fold"]) for i in items if "fold" in i}), "prior": prior, "rankers": rankers}


def select_ranker_margin(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], *,
                         tune_fold: int, margins: Sequence[float] = (0.5, 0.6, 0.7, 0.8, 1.01)
                         ) -> tuple[dict[str, float], dict[str, dict[float, float]]]:
    """Per mode (summary, steps), the probability another destination needs before it replaces the reading.

    As for the shape threshold, chosen inside the mined folds: rankers fitted without ``tune_fold``
    read it, and the highest margin within 0.1 point of the best accuracy is kept (1.01: never replace).
    """
    from planner.goal.rank import Ranker
    from planner.goal.reader import accuracy_report
    from planner.goal.readers.offline import OfflineReader

    fitted = mine_rankers([i for i in items if i["fold"] != tune_fold], knowledge, scene_types)
    tune = [i for i in items if i["fold"] == tune_fold]
    scores: dict[str, dict[float, float]] = {"summary": {}, "steps": {}}
    for mg in margins:
        rankers: dict[str, Any] = {k: Ranker(v["weights"], mg, v.get("crosses", False)) for k, v in fitted["rankers"].items()}
        rankers["prior"] = fitted["prior"]
        reader = OfflineReader(rankers=rankers)
        for mode in scores:
            scores[mode][mg] = accuracy_report(tune, knowledge, scene_types, steps=mode == "steps", reader=reader)["accuracy"]
    return {mode: conservative_threshold(sc) for mode, sc in scores.items()}, scores


def text_words(texts: Iterable[str]) -> frozenset[str]:
    """The stemmed words of texts that are no grammar word (the word model's features)."""
    from planner.goal.reader import stem, words
    from planner.goal.readers.offline import GRAMMAR

    return frozenset(stem(w) for t in texts for w in words(t) if w not in GRAMMAR and len(w) > 2)


def mine_words(items: Iterable[Mapping[str, Any]], rare: int | None = None) -> dict[str, int]:
    """How often the texts (summaries and steps) use each word used at least ``rare`` times
    (:data:`planner.goal.spelling.RARE`): the words the spelling corrector leaves alone.

    >>> mine_words([{"task_desc": "Put the mug away.", "high_descs": ["take the mug", "put it down"]}], rare=2)
    {'mug': 2, 'put': 2, 'the': 2}
    """
    from planner.goal.reader import words
    from planner.goal.spelling import RARE

    c: Counter[str] = Counter()
    for it in items:
        for t in (it["task_desc"], *it["high_descs"]):
            c.update(words(t))
    least = RARE if rare is None else rare
    return {w: n for w, n in sorted(c.items()) if n >= least}


def write_words(items: Sequence[Mapping[str, Any]], path: Path, excluded: Mapping[str, Any]) -> dict[str, Any]:
    from planner.goal.spelling import RARE

    out = {"source": SOURCE, "folds": sorted({i["fold"] for i in items}), "held_out_fold": HELD_OUT, "rare": RARE,
           **excluded, "counts": mine_words(items)}
    _write_json(path, out)
    return out


def load_statistics() -> dict[str, Any]:
    """The mined statistics of :func:`models_dir` (empty when the file is absent)."""
    path = models_dir() / STATS_FILE.name
    if not path.exists():
        return {"ambiguous_phrases": {}}
    return json.loads(path.read_text(encoding="utf-8"))


def _clear_reader_caches() -> None:
    from planner.goal.rank import load_rankers
    from planner.goal import spelling
    from planner.goal.readers import offline
    from planner.goal.shape import load_shape_model

    for f in (offline._stats, offline._rival_stats, offline._slot_rates, offline._slot_words, offline._vocab, offline._object_words, offline._place_words,
              offline.load_plurals,
              offline._light_prior, load_rankers, load_shape_model, spelling._load):
        f.cache_clear()


def scene_types_of(floor_plans: Iterable[str], *, as_alfred_had_them: bool = True) -> dict[str, Any]:
    """Each floor plan's types, with where its fixed objects stand (:class:`planner.goal.scene.SceneTypes`).

    ALFRED moves the pickupable objects of every trajectory and the train annotations keep no poses,
    so only the placements of what is never picked up (a lamp on its side table) are known here.
    ``as_alfred_had_them`` adds the receptacles and lamps ALFRED's own version of the floor plan had
    where the vendored (ai2thor 5.0.0) one lacks them (:func:`alfred_only_types`): FloorPlan401's cart.
    """
    from planner.goal.scene import SceneTypes
    from sim.scenes import load_scene_metadata

    extra = alfred_only_types() if as_alfred_had_them else {}
    out: dict[str, Any] = {}
    for fp in set(floor_plans):
        try:
            st = SceneTypes.of_objects(load_scene_metadata(fp)["objects"], fixed_only=True)
        except (KeyError, FileNotFoundError, ValueError):
            st = SceneTypes(())
        more = extra.get(fp, frozenset()) - st
        out[fp] = SceneTypes(st | more, st.placed, st.counts, st.positions) if more else st
    return out


@functools.lru_cache(maxsize=1)
def alfred_only_types() -> dict[str, frozenset[str]]:
    """Per floor plan, the classes the goals of ALFRED's train trajectories name (folds other than :data:`HELD_OUT`
    only) that the vendored ai2thor 5.0.0 metadata of that floor plan lacks.

    ALFRED recorded its trajectories in an earlier ai2thor, whose floor plans held a few objects 5.0.0 renamed or
    removed (the metal cart of FloorPlan401 and FloorPlan430, the dressers and dining tables of a few bedrooms and
    living rooms, glass bottles in the kitchens). A goal
    that puts something on the cart proves the cart was in that floor plan; without it a reader of train
    texts could never read "the metal rack", nor could mining learn what people call it.
    """
    from sim.scenes import normalize_scene_name, scene_objects_raw

    seen: dict[str, set[str]] = defaultdict(set)
    for t in load_train():
        if fold_of(t["task"]) == HELD_OUT:
            continue
        p = t["pddl_params"]
        seen[t["scene"]].update(str(p[k]) for k in ("object_target", "mrecep_target", "parent_target", "toggle_target") if p.get(k))
    out: dict[str, frozenset[str]] = {}
    for fp, classes in seen.items():
        try:  # the shared read-only objects: only their types are read
            have = {o["objectType"] for o in scene_objects_raw(normalize_scene_name(fp))}
        except (KeyError, FileNotFoundError, ValueError):
            have = set()
        if classes - have:
            out[fp] = frozenset(classes - have)
    return out


def write_shapes(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], path: Path,
                 tune_fold: int, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Fit the shape models with their threshold chosen on ``tune_fold`` (:func:`select_shape_threshold`) and write them."""
    threshold, scores = select_shape_threshold(items, knowledge, scene_types, tune_fold=tune_fold)
    shapes = {**mine_shapes(items, knowledge, scene_types), "threshold": threshold, "tuned_on_fold": tune_fold,
              "threshold_scores": {str(th): round(a, 4) for th, a in scores.items()}, **(extra or {})}
    _write_json(path, shapes, compact=True)
    _clear_reader_caches()
    return shapes


def write_rankers(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], path: Path,
                  tune_fold: int, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Fit the destination rankers with their margins chosen on ``tune_fold`` (:func:`select_ranker_margin`) and write them."""
    margins, scores = select_ranker_margin(items, knowledge, scene_types, tune_fold=tune_fold)
    rankers = {**mine_rankers(items, knowledge, scene_types, margins=margins), "tuned_on_fold": tune_fold,
               "margin_scores": {mode: {str(mg): round(a, 4) for mg, a in sc.items()} for mode, sc in scores.items()},
               **(extra or {})}
    _write_json(path, rankers)
    _clear_reader_caches()
    return rankers


def cross_validate_products(items: Sequence[Mapping[str, Any]], knowledge: Any, scene_types: Mapping[str, set[str]], *,
                            tune_folds: Sequence[int]) -> dict[int, dict[str, int]]:
    """The whole offline reader, as :func:`main` mines it, read on folds it never saw: for each of ``tune_folds``, the
    statistics, shape models and rankers are mined from the other folds' items (in a temporary models directory; the
    vendored products stay), their thresholds tuned on the lowest of those folds, and the fold is read. Per fold, the
    exact goals with the summary alone and with steps, of ``n`` annotations."""
    from planner.goal.rank import RANKERS_FILE
    from planner.goal.reader import accuracy_report
    from planner.goal.shape import SHAPES_FILE

    out: dict[int, dict[str, int]] = {}
    for fold in tune_folds:
        mined = [i for i in items if i["fold"] != fold]
        tune = [i for i in items if i["fold"] == fold]
        with _temporary_models() as tmp:
            write_statistics(mined, knowledge, scene_types, tmp / STATS_FILE.name)
            tuned_on = min(int(i["fold"]) for i in mined)
            write_shapes(mined, knowledge, scene_types, tmp / SHAPES_FILE.name, tuned_on)
            write_rankers(mined, knowledge, scene_types, tmp / RANKERS_FILE.name, tuned_on)
            out[fold] = {"summary": accuracy_report(tune, knowledge, scene_types, steps=False)["exact"],
                         "steps": accuracy_report(tune, knowledge, scene_types, steps=True)["exact"], "n": len(tune)}
    return out


def _write_json(path: Path, data: Any, compact: bool = False) -> None:
    """Write a mined product atomically (a reader never sees half a file), keys sorted."""
    text = json.dumps(data, sort_keys=True, **({"separators": (",", ":")} if compact else {"indent": 1}))
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    from planner.knowledge import Knowledge
    from planner.solver import default_sdt

    ap = argparse.ArgumentParser(prog="python -m planner.goal.mine", description=__doc__.split("\n")[0])
    ap.add_argument("--labels", action="store_true", help="print the label candidates as JSON")
    ap.add_argument("--select-word-slots", action="store_true",
                    help="cross-validate the word model's slot choices over the mined folds (about 6 min)")
    ap.add_argument("--cross-validate", action="store_true",
                    help="read each of folds 1-4 with every product mined from the other three (about 35 min)")
    ap.add_argument("--select-word-weight", action="store_true",
                    help="cross-validate how much the word model's words count against the phrase's rates (about 20 min)")
    ap.add_argument("--write-stats", action="store_true", help=f"write {STATS_FILE.name}")
    ap.add_argument("--write-words", action="store_true", help="write the train word counts the spelling corrector reads")
    ap.add_argument("--write-rankers", action="store_true", help="fit the destination rankers and write them (last)")
    ap.add_argument("--write-shapes", action="store_true", help="fit the goal-shape models and write them "
                    "(after --write-stats when both are given)")
    ap.add_argument("--exclude-scene-fold", type=int, default=None, metavar="K",
                    help=f"mine without the floor plans of scene fold K (0..{FOLDS - 1}); writes all three products to --out")
    ap.add_argument("--out", default=None, metavar="DIR", help=f"write the products here instead of {DATA_DIR} "
                    f"(read them back with {MODELS_ENV}=DIR or `accuracy --models DIR`)")
    args = ap.parse_args(argv)
    if args.exclude_scene_fold is not None:
        if not 0 <= args.exclude_scene_fold < FOLDS:
            ap.error(f"--exclude-scene-fold must be in 0..{FOLDS - 1}")
        if args.out is None or Path(args.out).resolve() == DATA_DIR.resolve():
            ap.error("--exclude-scene-fold needs --out DIR other than the vendored data directory")
        args.write_stats = args.write_shapes = args.write_rankers = args.write_words = True  # each product is fitted with the ones before it
    if args.out is not None:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        use_models(args.out)  # every product is read back from where it was written
    k = Knowledge.of(default_sdt())
    items = list(iter_annotations(load_train(), folds=[f for f in range(FOLDS) if f != HELD_OUT]))
    excluded = {}
    if args.exclude_scene_fold is not None:
        items = [i for i in items if scene_fold_of(i["floor_plan"]) != args.exclude_scene_fold]
        excluded = {"excluded_scene_fold": args.exclude_scene_fold}
    folds = [f for f in range(FOLDS) if f != HELD_OUT]
    scenes = scene_types_of(i["floor_plan"] for i in items)
    tune_fold = min(folds)  # the shape threshold and ranker margins are chosen on it
    if args.labels:
        print(json.dumps(mine_labels(items, k), indent=1))
    if args.select_word_slots:
        scores = select_word_slots(items, k, scenes, tune_folds=folds)
        for ws, a in sorted(scores.items(), key=lambda kv: -kv[1]):
            print(f"word slots {'+'.join(ws) or '(none)'}, each of folds {folds} read with statistics from the others: {a:.2%}")
    if args.cross_validate:
        per_fold = cross_validate_products(items, k, scenes, tune_folds=folds)
        n = sum(r["n"] for r in per_fold.values())
        for fold, r in per_fold.items():
            print(f"fold {fold}, read with every product mined from the other folds: summary {r['summary']}/{r['n']}, "
                  f"with steps {r['steps']}/{r['n']}")
        print(f"folds {folds}: {sum(r['summary'] for r in per_fold.values()) / n:.2%} summary alone, "
              f"{sum(r['steps'] for r in per_fold.values()) / n:.2%} with steps, of {n} annotations")
    if args.select_word_weight:
        weights = select_word_weight(items, k, scenes, tune_folds=folds)
        for w, (a, b) in sorted(weights.items(), key=lambda kv: -sum(kv[1])):
            print(f"word weight {w}, each of folds {folds} read with statistics from the others: "
                  f"{a:.2%} summary alone, {b:.2%} with steps, mean {(a + b) / 2:.2%}")
    out_dir = models_dir()
    if args.write_words:  # first: the reader the other products are fitted with corrects spelling by them
        from planner.goal.spelling import WORDS_FILE

        path = out_dir / WORDS_FILE
        words_out = write_words(items, path, excluded)
        print(f"wrote {path} ({len(words_out['counts'])} words used at least {words_out['rare']} times)")
    if args.write_stats:
        stats_file = out_dir / STATS_FILE.name
        stats = write_statistics(items, k, scenes, stats_file, excluded)
        print(f"wrote {stats_file} ({len(stats['ambiguous_phrases'])} ambiguous phrases, "
              f"{sum(len(v) for v in stats['slot_rates']['phrases'].values())} slot phrases) from {len(items)} annotations")
    if args.write_shapes:
        from planner.goal.shape import SHAPES_FILE

        path = out_dir / SHAPES_FILE.name
        shapes = write_shapes(items, k, scenes, path, tune_fold, excluded)
        print(f"shape threshold on fold {tune_fold} (models fitted without it): "
              + ", ".join(f"{th}: {a:.2%}" for th, a in shapes["threshold_scores"].items()) + f" -> {shapes['threshold']}")
        sizes = ", ".join(f"{m}: {len(v['weights'])} features, {v['examples']} examples" for m, v in shapes["models"].items())
        print(f"wrote {path} ({sizes})")
    if args.write_rankers:
        from planner.goal.rank import RANKERS_FILE

        path = out_dir / RANKERS_FILE.name
        rankers = write_rankers(items, k, scenes, path, tune_fold, excluded)
        for mode, sc in rankers["margin_scores"].items():
            print(f"ranker margin, {mode}, on fold {tune_fold} (rankers fitted without it): "
                  + ", ".join(f"{float(mg):.2f}: {a:.2%}" for mg, a in sc.items()) + f" -> {rankers['rankers'][f'destination:{mode}']['margin']}")
        sizes = ", ".join(f"{n}: {v['examples']} examples" for n, v in rankers["rankers"].items())
        print(f"wrote {path} ({sizes})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
