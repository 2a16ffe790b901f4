"""Misspelt object names: a word the train texts (almost) never use, one edit from a word of a class label.

ALFRED's annotators, like users, write "end tale", "credit cars" and "spatual". A word is corrected
only where all of these hold, so that an English word the lexicon lacks stays what it is:

* the train texts (folds 1-4, summaries and steps) use it fewer than :data:`RARE` times, and it is no
  word of any label;
* it is one edit (a letter deleted, inserted, replaced, or two neighbours swapped) from a word of a
  class label that the train texts use at least :data:`COMMON` times;
* with its neighbour, the corrected word makes a label of several words ("end" + "tale" → "end table"),
  or, standing alone, it is a one-word class label and the misspelling has at least
  :data:`MIN_ALONE` letters ("spatual" → "spatula"; "plan" stays a plan).

Where several words qualify, the one the train texts use most wins.

>>> from planner.goal.reader import Label, Lexicon
>>> lex = Lexicon([Label("end table", "class", "SideTable", False), Label("spatula", "class", "Spatula", True)])
>>> counts = {"end": 50, "table": 900, "spatula": 300, "put": 999}
>>> correct(["put", "it", "on", "the", "end", "tale"], lex, counts)
(['put', 'it', 'on', 'the', 'end', 'table'], [('tale', 'table')])
>>> correct(["grab", "the", "spatual"], lex, counts)[0]
['grab', 'the', 'spatula']
"""
from __future__ import annotations

import functools
import json
from typing import TYPE_CHECKING, Mapping, Sequence

if TYPE_CHECKING:
    from planner.goal.reader import Lexicon

RARE = 3  # a word the train texts use this often is a word, not a slip
COMMON = 20  # the label word it is corrected to is one the train texts use at least this often
MIN_ALONE = 5  # a one-word correction needs this many letters ("pot" is one edit from "put", "plan" from "pan")
WORDS_FILE = "alfred_train_words.json"
_LETTERS = "abcdefghijklmnopqrstuvwxyz"


def edits1(word: str) -> set[str]:
    """The strings one deletion, swap of neighbours, replacement or insertion away from ``word``.

    >>> sorted(w for w in edits1("tale") if w.startswith("tabl"))
    ['table']
    """
    splits = [(word[:i], word[i:]) for i in range(len(word) + 1)]
    out = {a + b[1:] for a, b in splits if b}
    out |= {a + b[1] + b[0] + b[2:] for a, b in splits if len(b) > 1}
    out |= {a + c + b[1:] for a, b in splits if b for c in _LETTERS}
    out |= {a + c + b for a, b in splits for c in _LETTERS}
    out.discard(word)
    return out


def _label_words(lex: "Lexicon") -> tuple[frozenset[str], dict[str, list[tuple[str, ...]]]]:
    """(every word of any label, each class label's word → the class labels it is a word of, as word tuples)."""
    from planner.goal.reader import words

    cached = getattr(lex, "_spelling", None)
    if cached is not None:
        return cached
    every: set[str] = set()
    of_class: dict[str, list[tuple[str, ...]]] = {}
    for labs in lex.index.values():
        for lab in labs:
            ws = tuple(words(lab.phrase))
            every.update(ws)
            if lab.kind == "class":
                for w in dict.fromkeys(ws):
                    of_class.setdefault(w, []).append(ws)
    lex._spelling = (frozenset(every), of_class)  # type: ignore[attr-defined]
    return lex._spelling  # type: ignore[attr-defined]


def correct(toks: Sequence[str], lex: "Lexicon", counts: Mapping[str, int]) -> tuple[list[str], list[tuple[str, str]]]:
    """``toks`` with their misspelt class words corrected, and the (word, correction) pairs made."""
    from planner.goal.reader import stem

    if not counts:
        return list(toks), []
    every, of_class = _label_words(lex)
    out = list(toks)
    fixes: list[tuple[str, str]] = []
    for i, t in enumerate(toks):
        if len(t) < 4 or not t.isalpha() or counts.get(t, 0) >= RARE or t in every or stem(t) in lex.stems:
            continue
        best: tuple[int, str] | None = None
        for v in edits1(t):
            n = counts.get(v, 0)
            if n < COMMON or v not in of_class or (best is not None and n <= best[0]):
                continue
            if _fits(v, i, out, of_class[v]) or (len(t) >= MIN_ALONE and (v,) in of_class[v]):
                best = (n, v)
        if best is not None:
            out[i] = best[1]
            fixes.append((t, best[1]))
    return out, fixes


def _fits(v: str, i: int, toks: Sequence[str], labels: Sequence[tuple[str, ...]]) -> bool:
    """Whether ``v`` at ``toks[i]`` completes, with the words around it, a class label of several words."""
    for ws in labels:
        if len(ws) < 2:
            continue
        for k, w in enumerate(ws):
            if w != v:
                continue
            lo = i - k
            if lo < 0 or lo + len(ws) > len(toks):
                continue
            if all(toks[lo + j] == ws[j] for j in range(len(ws)) if j != k):
                return True
    return False


@functools.lru_cache(maxsize=4)
def _load(path: str) -> dict[str, int]:
    try:
        with open(path, encoding="utf-8") as fh:
            return dict(json.load(fh).get("counts", {}))
    except FileNotFoundError:
        return {}


def train_word_counts() -> dict[str, int]:
    """How often the train texts (folds 1-4) use each word they use at least :data:`RARE` times ({} when not mined)."""
    from planner.goal.mine import models_dir

    return _load(str(models_dir() / WORDS_FILE))
