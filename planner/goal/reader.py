"""Task → :class:`~planner.types.Goal`, using only the ontology's words.

The instruction is matched against the ``rdfs:label``/``skos:altLabel`` of the object
classes and of the ``sdt:ObjectState`` individuals (read from the SDT by
:class:`planner.knowledge.Knowledge`); nothing here knows a word of English beyond a
plural/past-tense suffix stripper. Which mention is the object and which the
destination is decided from the SDT too: the object is the first pickupable class that
is not the tool of a rule producing a required state; the destination is the first
receptacle mentioned that is neither the object nor the container of a rule producing a
required state.

>>> from planner.goal import stem
>>> [stem(w) for w in ("chilled", "rinsed", "rinse", "slices", "cutting", "knife")]
['chill', 'rins', 'rins', 'slic', 'cut', 'knif']
"""
from __future__ import annotations

import difflib

import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from planner.knowledge import Knowledge, Label
from planner.goal.language import Goal, GoalError

_WORD = re.compile(r"[a-z]+")
_SUFFIXES = ("ing", "ed", "es", "s", "e")  # English inflection only; vocabulary comes from the ontology


def stem(word: str) -> str:
    """A crude inflection stripper so that "chilled" matches the label "chill" (and "cups" "cup")."""
    w = word.lower()
    for suf in _SUFFIXES:
        if w.endswith(suf) and len(w) - len(suf) >= 3:
            w = w[: -len(suf)]
            break
    if len(w) >= 4 and w[-1] == w[-2] and w[-1] not in "aeiouls":  # cutt → cut, but keep chill, glass
        w = w[:-1]
    return w


def words(text: str) -> list[str]:
    return _WORD.findall(text.lower())


@dataclass(frozen=True)
class Mention:
    start: int
    end: int
    phrase: str
    kind: str  # "class" | "state"
    names: tuple[str, ...]  # candidate class/state names, best first


@dataclass
class GoalParse:
    """A parsed goal plus what led to it (for the trace and the accuracy report)."""

    goal: Goal | None
    mentions: list[Mention] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


class Lexicon:
    """The ontology's labels indexed by stemmed word sequences."""

    def __init__(self, labels: Iterable[Label]) -> None:
        self.index: dict[tuple[str, ...], list[Label]] = {}
        for lab in labels:
            key = tuple(stem(w) for w in words(lab.phrase))
            if key:
                self.index.setdefault(key, []).append(lab)
        self.max_len = max((len(k) for k in self.index), default=1)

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
                labs = self.index.get(tuple(stems[i: i + n]))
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

    def head_matches(self, phrase: str, candidates: Iterable[str], knowledge: Knowledge) -> list[str]:
        """Classes among ``candidates`` whose label ends with the last word of ``phrase`` ("knife" → "butter knife")."""
        head = stem(words(phrase)[-1]) if words(phrase) else ""
        out = []
        for key, labs in self.index.items():
            if key and key[-1] == head:
                out += [lab.name for lab in labs if lab.kind == "class" and lab.name in candidates]
        return sorted(dict.fromkeys(out))


def transform_state(knowledge: Knowledge, cls: str) -> str | None:
    """The state whose rule turns ``cls`` into pieces (e.g. Sliced for Apple), from the rules."""
    if knowledge.slices_into(cls) is None:
        return None
    for rule in knowledge.rules():
        if rule.tools and not rule.placed_in and knowledge.rule_applies(rule, cls) and rule.produces:
            return rule.produces[0]
    return None


def _resolve_class(m: Mention, lex: Lexicon, knowledge: Knowledge, scene_types: set[str] | None) -> str:
    if scene_types is None:
        return m.names[0]
    # a piece class is there when its source is (pieces appear only after slicing)
    present = [n for n in m.names if n in scene_types or knowledge.piece_source(n) in scene_types]
    if present:
        return present[0]
    heads = lex.head_matches(m.phrase, scene_types, knowledge)
    return heads[0] if heads else m.names[0]


def _present_first(cands: list[tuple[Mention, str]], types: set[str] | None) -> list[tuple[Mention, str]]:
    """Mentions of classes the scene has, before those it lacks (a word can name nothing that is there)."""
    if types is None:
        return cands
    return [mc for mc in cands if mc[1] in types] + [mc for mc in cands if mc[1] not in types]


def _no_object_note(instruction: str, lex: "Lexicon", knowledge: Knowledge, types: set[str] | None) -> str:
    """Say which words the ontology did not know, their closest labels, and what the scene offers."""
    known = {w for key in lex.index for w in key}
    unknown = [w for w in dict.fromkeys(words(instruction)) if len(w) > 2 and stem(w) not in known]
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


def parse_goal(instruction: str, knowledge: Knowledge, scene_types: Iterable[str] | None = None) -> GoalParse:
    """Parse an instruction into a Goal from the ontology's labels and rules.

    ``scene_types`` (the object types of the scene) lets a generic word pick the class that
    is actually there ("knife" → ButterKnife when the scene has no Knife).
    """
    lex = Lexicon.of(knowledge)
    types = set(scene_types) if scene_types is not None else None
    ms = lex.mentions(instruction)
    notes: list[str] = []
    states: list[str] = []
    for m in ms:
        if m.kind == "state":
            for s in m.names[:1]:
                if s not in states:
                    states.append(s)
    classes = [(m, _resolve_class(m, lex, knowledge, types)) for m in ms if m.kind == "class"]
    # a piece class ("apple slice") means its source class plus the transforming state
    norm: list[tuple[Mention, str]] = []
    for m, c in classes:
        src = knowledge.piece_source(c)
        if src is not None:
            st = transform_state(knowledge, src)
            if st and st not in states:
                states.append(st)
            c = src
        norm.append((m, c))
    tools = {t for s in states for r in knowledge.rules_producing(s) for t in r.tools}
    containers = {c for s in states for r in knowledge.rules_producing(s) for c in (*r.placed_in, *r.activated_by)}
    pickupable = [(m, c) for m, c in norm if "Pickupable" in knowledge.affords(c)]
    obj_cands = [(m, c) for m, c in pickupable if c not in tools] or pickupable
    obj_cands = _present_first(obj_cands, types)
    if not obj_cands:
        return GoalParse(None, ms, [_no_object_note(instruction, lex, knowledge, types)])
    obj_m, obj = obj_cands[0]
    # drop states that the object cannot take (e.g. a state word that described the destination)
    kept = []
    for s in states:
        rules = knowledge.rules_producing(s)
        piece = knowledge.slices_into(obj)
        if any(knowledge.rule_applies(r, obj) or (piece and knowledge.rule_applies(r, piece)) for r in rules):
            kept.append(s)
        else:  # a word like "on" or "open" describes no state a rule could give this object
            notes.append(f"state {s} dropped: no rule produces it for {obj}")
    states = kept
    recs = [(m, c) for m, c in norm if m is not obj_m and c != obj and "Receptacle" in knowledge.affords(c)]
    dest_cands = _present_first([(m, c) for m, c in recs if c not in containers and c not in tools], types)
    dest = dest_cands[0][1] if dest_cands else (recs[-1][1] if recs else None)
    if dest is None:
        notes.append("no destination receptacle named")
    ts = transform_state(knowledge, obj)
    if ts in states:  # the transforming state goes last, as ALFRED lists it (object + "Sliced")
        states = [s for s in states if s != ts] + [ts]
    try:
        return GoalParse(Goal(obj, states, dest), ms, notes)
    except GoalError as exc:
        return GoalParse(None, ms, notes + [str(exc)])


def compare_goals(parsed: Goal | None, oracle: Goal) -> list[str]:
    """The kinds of difference between a parsed goal and the oracle (empty when they agree)."""
    if parsed is None:
        return ["no goal"]
    kinds = []
    if parsed.object_type != oracle.object_type:
        kinds.append(f"object {parsed.object_type}≠{oracle.object_type}")
    if set(parsed.states) != set(oracle.states):
        missing = sorted(set(oracle.states) - set(parsed.states))
        extra = sorted(set(parsed.states) - set(oracle.states))
        if missing:
            kinds.append("missing state " + ",".join(missing))
        if extra:
            kinds.append("extra state " + ",".join(extra))
    if (parsed.destination_type or None) != (oracle.destination_type or None):
        kinds.append(f"destination {parsed.destination_type}≠{oracle.destination_type}")
    return kinds


def accuracy_report(items: Sequence[Mapping[str, Any]], knowledge: Knowledge, scene_types: Mapping[str, set[str]] | None = None) -> dict[str, Any]:
    """Goal-parse accuracy over manifest entries (``task_desc``, ``pddl_params``, ``task_type``, ``floor_plan``)."""
    from collections import Counter

    from planner.goal.oracle import goal_from_pddl

    ok = 0
    kinds: Counter[str] = Counter()
    examples: dict[str, list[str]] = {}
    fields = Counter()
    for it in items:
        oracle = goal_from_pddl(it["pddl_params"], it["task_type"], knowledge)
        types = scene_types.get(it.get("floor_plan", "")) if scene_types else None
        parsed = parse_goal(it["task_desc"], knowledge, types).goal
        diff = compare_goals(parsed, oracle)
        if not diff:
            ok += 1
        for d in diff:
            kind = d.split(" ")[0] + (" " + d.split(" ")[1] if d.startswith(("missing", "extra")) else "")
            fields[kind.split(" ")[0]] += 1
            kinds[d] += 1
            examples.setdefault(d, [])
            if len(examples[d]) < 3:
                examples[d].append(it["task_desc"])
    n = len(items)
    return {"n": n, "exact": ok, "accuracy": ok / n if n else 0.0, "by_field": dict(fields),
            "miss_kinds": kinds.most_common(), "examples": examples}
