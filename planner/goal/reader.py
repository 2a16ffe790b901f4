"""Instruction → :class:`~planner.goal.language.Goal`: the shared pieces every goal reader uses.

* :class:`Lexicon` — the ontology's ``rdfs:label``/``skos:altLabel`` of object classes and
  ``sdt:ObjectState`` individuals, indexed by stemmed word sequences (nothing here knows a word
  of English beyond a plural/past-tense suffix stripper).
* :func:`parse_goal` — read with a reader (:mod:`planner.goal.readers`; the offline one by
  default), then validate the reading (:func:`planner.goal.validate.validate_goal`). ``steps``
  passes step-by-step instructions (ALFRED's ``high_descs``). No goal comes with a typed
  :class:`ReadFailure` and notes naming what was not understood.
* :func:`compare_goals` / :func:`accuracy_report` — goal-parse accuracy against the ALFRED oracle,
  with the misses classified (:func:`miss_class`).

>>> from planner.goal import stem
>>> [stem(w) for w in ("chilled", "rinsed", "rinse", "slices", "cutting", "knife")]
['chill', 'rins', 'rins', 'slic', 'cut', 'knif']
"""
from __future__ import annotations

import enum
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from planner.knowledge import Knowledge, Label
from planner.goal.language import Goal, GoalError, Held, InReceptacle

_WORD = re.compile(r"[a-z]+|[0-9]+")
_SUFFIXES = ("ing", "ed", "es", "s", "e")  # English inflection only; vocabulary comes from the ontology


def stem(word: str) -> str:
    """A crude inflection stripper so that "chilled" matches the label "chill" (and "cups" "cup")."""
    w = word.lower()
    for suf in _SUFFIXES:
        if w.endswith(suf) and len(w) - len(suf) >= (2 if suf == "s" else 3):  # "cds" → "cd"
            w = w[: -len(suf)]
            break
    if len(w) >= 4 and w[-1] == w[-2] and w[-1] not in "aeiouls":  # cutt → cut, but keep chill, glass
        w = w[:-1]
    return w


def _e_clash(toks: Sequence[str], lab: Label) -> bool:
    """Whether a final "e" was all that made a word match a label word that has none ("tube" is no "tub").

    >>> _e_clash(["tube"], Label("tub", "class", "BathtubBasin", False)), _e_clash(["sliced"], Label("slice", "state", "Sliced", True))
    (True, False)
    """
    lw = words(lab.phrase)
    return len(lw) == len(toks) and any(t.endswith("e") and stem(t) == t[:-1] == w for t, w in zip(toks, lw))


def words(text: str) -> list[str]:
    return _WORD.findall(text.lower())


def head_stem(phrase: str) -> str:
    """The stemmed last word of a phrase, the word an English noun phrase names ("" for none).

    >>> head_stem("the butter knife"), head_stem("")
    ('knif', '')
    """
    ws = words(phrase)
    return stem(ws[-1]) if ws else ""


@dataclass(frozen=True)
class Mention:
    start: int
    end: int
    phrase: str
    kind: str  # "class" | "state"
    names: tuple[str, ...]  # candidate class/state names, best first


class ReadFailure(enum.Enum):
    """Why an instruction gave no goal (control flow acts on these, never on the notes' text)."""

    NO_OBJECT = "no object named"
    NO_CONDITION = "no condition read"
    REFUSED = "the SDT cannot state or reach the reading"


@dataclass
class GoalParse:
    """A parsed goal plus what led to it (for the trace and the accuracy report).

    With no goal, ``failure`` says why and ``notes`` name the words not understood and the nearest
    readings; ``reading`` keeps a refused reading, ``refused`` the validation error.
    """

    goal: Goal | None
    mentions: list[Mention] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    failure: ReadFailure | None = None
    refused: Any = None
    reading: Goal | None = None
    slots: dict[str, list[str]] = field(default_factory=dict)  # the phrase keys each slot was read from (object, destination, ...)
    candidates: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)  # per slot, each candidate class's evidence


class UnreadableGoal(GoalError):
    """An instruction no goal could be read from; ``parse`` is the :class:`GoalParse` with the reasons."""

    def __init__(self, parse: GoalParse) -> None:
        super().__init__("; ".join(parse.notes) or "no goal could be read")
        self.parse = parse
        self.failure = parse.failure


class Lexicon:
    """The ontology's labels indexed by stemmed word sequences."""

    def __init__(self, labels: Iterable[Label]) -> None:
        self.index: dict[tuple[str, ...], list[Label]] = {}
        for lab in labels:
            key = tuple(stem(w) for w in words(lab.phrase))
            if key:
                self.index.setdefault(key, []).append(lab)
        self.max_len = max((len(k) for k in self.index), default=1)
        self.stems = frozenset(w for key in self.index for w in key)  # every stemmed word of a label
        # a label's words written together, stemmed ("laptop", "baseballbat"): the text may split them ("lap top")
        self.joined: dict[str, list[Label]] = {}
        for labs in self.index.values():
            for lab in labs:
                self.joined.setdefault(stem("".join(words(lab.phrase))), []).append(lab)
        self.by_head: dict[str, list[Label]] = {}  # last stemmed word → the labels ending with it (head_matches)
        for key, labs in self.index.items():
            self.by_head.setdefault(key[-1], []).extend(labs)

    @classmethod
    def of(cls, knowledge: Knowledge) -> "Lexicon":
        lex = getattr(knowledge, "_lexicon", None)
        if lex is None:
            lex = cls(knowledge.labels())
            knowledge._lexicon = lex  # type: ignore[attr-defined]
        return lex

    def mentions(self, text: str) -> list[Mention]:
        """Longest-first, left-to-right matches of label phrases in ``text``."""
        toks = words(text)
        stems = [stem(t) for t in toks]
        out: list[Mention] = []
        i = 0
        while i < len(stems):
            for n in range(min(self.max_len, len(stems) - i), 0, -1):
                labs = [lab for lab in self.index.get(tuple(stems[i: i + n]), ()) if not _e_clash(toks[i: i + n], lab)]
                if n == 1 and not labs:  # no label starts here as written: "lap top", "base ball bat" may be one
                    n, labs = self._split_label(toks, i) or (1, [])
                if labs:
                    raw = " ".join(toks[i: i + n])
                    exact = [lab for lab in labs if " ".join(words(lab.phrase)) == raw]
                    if exact and len({lab.kind for lab in exact}) < len({lab.kind for lab in labs}):
                        labs = exact  # "microwave" is the class; "microwaved" the state
                    for kind in ("state", "class"):
                        names = [lab.name for lab in sorted(labs, key=lambda lab: not lab.preferred) if lab.kind == kind]
                        if names:
                            out.append(Mention(i, i + n, " ".join(toks[i: i + n]), kind, tuple(dict.fromkeys(names))))
                    i += n
                    break
            else:
                i += 1
        return out

    def _split_label(self, toks: Sequence[str], i: int) -> tuple[int, list[Label]] | None:
        """The longest run of 2 to 4 words from ``toks[i]`` that is a label written together, or None.

        Spelling, not vocabulary: "lap top" is the label "laptop" and "base ball bat" the label "baseball bat"
        (ALFRED's train annotations split "laptop" 75 times in 570). Only where no label starts at ``toks[i]``
        ("desk top" stays the desk's top, "wash cloth" may be washing it), never across a one-letter word (the
        "s" of "CD's"), and never against the class its last word names alone ("sauce pans" stay pans, not the
        label "saucepan" of a Pot).
        """
        for m in range(min(4, len(toks) - i), 1, -1):
            run = toks[i: i + m]
            if min(map(len, run)) < 2:
                continue
            labs = self.joined.get(stem("".join(run)))
            if not labs:
                continue
            head = {lab.name for lab in self.index.get((stem(run[-1]),), ()) if lab.kind == "class"}
            if head and not head & {lab.name for lab in labs if lab.kind == "class"}:
                continue
            return m, list(labs)
        return None

    def head_matches(self, phrase: str, candidates: Iterable[str], knowledge: Knowledge) -> list[str]:
        """Classes among ``candidates`` whose label ends with the last word of ``phrase`` ("knife" → "butter knife")."""
        head = head_stem(phrase)
        out = [lab.name for lab in self.by_head.get(head, ()) if lab.kind == "class" and lab.name in candidates]
        return sorted(dict.fromkeys(out))


    def names_precisely(self, phrase: str, cls: str, present: Iterable[str]) -> bool:
        """Whether ``phrase`` is a preferred label of ``cls`` of two words or more that no label of another
        ``present`` class ends with: the class's own name with its distinguishing word ("salt shaker" beside a
        pepper shaker), not a generic head ("table") or an alternative name ("kitchen island").

        >>> lex = Lexicon([Label("salt shaker", "class", "SaltShaker", True), Label("pepper shaker", "class", "PepperShaker", True),
        ...                Label("kitchen island", "class", "CounterTop", False), Label("table", "class", "DiningTable", True)])
        >>> lex.names_precisely("salt shaker", "SaltShaker", {"SaltShaker", "PepperShaker"})
        True
        >>> lex.names_precisely("kitchen island", "CounterTop", {"CounterTop"}), lex.names_precisely("table", "DiningTable", {"DiningTable"})
        (False, False)
        """
        key = tuple(stem(w) for w in words(phrase))
        if len(key) < 2 or not any(lab.preferred and lab.kind == "class" and lab.name == cls for lab in self.index.get(key, ())):
            return False
        present = set(present)
        # a label ending with the phrase ends with its last word: by_head holds every such label
        return not any(lab.kind == "class" and lab.name != cls and lab.name in present
                       and tuple(stem(w) for w in words(lab.phrase))[-len(key):] == key for lab in self.by_head.get(key[-1], ()))


def transform_state(knowledge: Knowledge, cls: str) -> str | None:
    """The state whose rule turns ``cls`` into pieces (e.g. Sliced for Apple), from the rules."""
    if knowledge.slices_into(cls) is None:
        return None
    for rule in knowledge.rules():
        if rule.tools and not rule.placed_in and knowledge.rule_applies(rule, cls) and rule.produces:
            return rule.produces[0]
    return None


def parse_goal(instruction: str, knowledge: Knowledge, scene_types: Iterable[str] | None = None, *,
               steps: Sequence[str] = (), reader: Any = None) -> GoalParse:
    """Read an instruction into a validated :class:`Goal` with a goal reader (the offline one by default).

    ``scene_types`` (the object types of the scene) lets a generic word pick the class that is
    actually there ("knife" → ButterKnife when the scene has no Knife). ``steps`` are step-by-step
    instructions (ALFRED's ``high_descs``) read beside the summary. ``reader`` is a registered
    reader name or an object with ``read(instruction, knowledge, scene_types, steps)``
    (:mod:`planner.goal.readers`). The result's ``goal`` is None, with ``failure`` and ``notes``
    saying why, when nothing could be read or the reading names what the SDT cannot do.
    """
    from planner.goal.readers import get_reader
    from planner.goal.validate import GoalRefused, validate_goal

    r = get_reader(reader)
    parsed = r.read(instruction, knowledge, scene_types, list(steps))
    if parsed.goal is not None:
        try:
            validate_goal(parsed.goal, knowledge)
        except GoalRefused as exc:
            return GoalParse(None, parsed.mentions, parsed.notes + [str(exc)], failure=ReadFailure.REFUSED, refused=exc,
                             reading=parsed.goal)
    return parsed


def read_goal(instruction: str, knowledge: Knowledge, scene_types: Iterable[str] | None = None, *,
              steps: Sequence[str] = (), reader: Any = None) -> Goal:
    """:func:`parse_goal`, raising :class:`UnreadableGoal` instead of returning no goal."""
    p = parse_goal(instruction, knowledge, scene_types, steps=steps, reader=reader)
    if p.goal is None:
        raise UnreadableGoal(p)
    return p.goal


def goal_frame(goal: Goal) -> dict[str, Any]:
    """The parts of a goal an accuracy report compares: object, count, states, light, container, destination.

    >>> goal_frame(Goal.build({"o": "Pen", "m": "Mug", "r": "Desk"}, [InReceptacle("o", "m"), InReceptacle("m", "r")]))["container"]
    'Mug'
    """
    main = goal.main
    same = [v for v in goal.variables if v.type == main.type and not any(isinstance(c, InReceptacle) and c.receptacle == v.name
                                                                          for c in goal.conditions)]
    recs = goal.receptacles_of(main.name)
    container = dest = None
    if recs:
        outer = goal.receptacles_of(recs[0])
        if outer:
            container, dest = goal.var(recs[0]).type, goal.var(outer[0]).type
        else:
            dest = goal.var(recs[0]).type
    others = [v for v in goal.variables if v.type != main.type and not any(isinstance(c, InReceptacle) and c.receptacle == v.name
                                                                          for c in goal.conditions) and goal.var(v.name) is not None]
    light = next((f"{v.type}:{','.join(goal.states_of(v.name))}" for v in others if goal.states_of(v.name)), None)
    return {"object": main.type, "count": len(same), "states": sorted(goal.states_of(main.name)),
            "held": any(isinstance(c, Held) and c.var == main.name for c in goal.conditions),
            "light": light, "container": container, "destination": dest}


def compare_goals(parsed: Goal | None, oracle: Goal) -> list[str]:
    """The kinds of difference between a parsed goal and the oracle (empty when they agree).

    Each starts with its kind: ``object``, ``missing state``, ``extra state``, ``destination``,
    ``count``, ``held``, ``light``, ``container``, or ``no goal``.
    """
    if parsed is None:
        return ["no goal"]
    a, b = goal_frame(parsed), goal_frame(oracle)
    kinds = []
    if a["object"] != b["object"]:
        kinds.append(f"object {a['object']}≠{b['object']}")
    missing = sorted(set(b["states"]) - set(a["states"]))
    extra = sorted(set(a["states"]) - set(b["states"]))
    if missing:
        kinds.append("missing state " + ",".join(missing))
    if extra:
        kinds.append("extra state " + ",".join(extra))
    for key in ("count", "held", "light", "container", "destination"):
        if a[key] != b[key]:
            kinds.append(f"{key} {a[key]}≠{b[key]}")
    return kinds


def miss_class(diff: str) -> str:
    """The class of one difference ("object Knife≠ButterKnife" → "object")."""
    return " ".join(diff.split(" ")[:2]) if diff.startswith(("missing", "extra", "no goal")) else diff.split(" ")[0]


def accuracy_report(items: Sequence[Mapping[str, Any]], knowledge: Knowledge, scene_types: Mapping[str, set[str]] | None = None,
                    *, steps: bool = False, reader: Any = None, by_type: bool = False) -> dict[str, Any]:
    """Goal-parse accuracy over items (``task_desc``, ``pddl_params``, ``task_type``, ``floor_plan``, and
    ``high_descs`` when ``steps``) against :func:`planner.goal.oracle.goal_from_pddl`.

    An item's own ``scene`` (a :class:`planner.goal.scene.SceneTypes`) replaces its floor plan's types.
    """
    from collections import Counter

    from planner.goal.oracle import goal_from_pddl

    ok = 0
    kinds: Counter[str] = Counter()
    examples: dict[str, list[str]] = {}
    fields: Counter[str] = Counter()
    per_type: dict[str, list[int]] = {}
    unnamed = 0  # misses whose wrong classes are ALFRED's, named by no label in any of the texts read
    lex = Lexicon.of(knowledge)
    for it in items:
        oracle = goal_from_pddl(it["pddl_params"], it["task_type"], knowledge)
        types = it["scene"] if it.get("scene") is not None else \
            (scene_types.get(it.get("floor_plan", "")) if scene_types else None)
        parsed = parse_goal(it["task_desc"], knowledge, types, steps=it.get("high_descs", ()) if steps else (), reader=reader).goal
        diff = compare_goals(parsed, oracle)
        row = per_type.setdefault(it["task_type"], [0, 0])
        row[1] += 1
        if not diff:
            ok += 1
            row[0] += 1
        elif parsed is not None and _gold_unnamed(parsed, oracle, [it["task_desc"], *(it.get("high_descs", ()) if steps else ())],
                                                  lex, knowledge):
            unnamed += 1
        for d in diff:
            fields[miss_class(d)] += 1
            kinds[d] += 1
            examples.setdefault(d, [])
            if len(examples[d]) < 3:
                examples[d].append(it["task_desc"])
    n = len(items)
    out = {"n": n, "exact": ok, "accuracy": ok / n if n else 0.0, "by_field": dict(fields),
           "miss_kinds": kinds.most_common(), "examples": examples, "gold_unnamed": unnamed}
    if by_type:
        out["by_type"] = {t: {"exact": r[0], "n": r[1]} for t, r in sorted(per_type.items())}
    return out


def _gold_unnamed(parsed: Goal, oracle: Goal, texts: Sequence[str], lex: Lexicon, knowledge: Knowledge) -> bool:
    """Whether every class slot the reading got wrong holds a class of the oracle's that no label in ``texts`` names
    (a piece counts as its source): the words give no reader that class, only a guess at it."""
    got, want = goal_frame(parsed), goal_frame(oracle)
    wrong = [want[f] for f in ("object", "container", "destination") if got[f] != want[f] and want[f] is not None]
    if not wrong:
        return False
    names = {n for t in texts for m in lex.mentions(t) for n in m.names}
    names |= {src for n in names if (src := knowledge.piece_source(n))}
    return all(w not in names and knowledge.piece_source(w) not in names for w in wrong)
