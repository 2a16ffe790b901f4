"""The shape of a goal (its states, count, container and light), predicted from the words of a task.

A grammar reads *which* classes an instruction names well, and *what kind* of goal it states
less well: ALFRED's summaries leave the state out ("put the apple from the fridge in the bin"
is a cooling task), say it with words no rule is labelled by ("a bowl with water" is a cleaned
bowl), or count without a number. The shape model is a multinomial logistic regression over
the words of the summary, their bigrams, the words of the steps and the shape the grammar read;
it is fitted to ALFRED's train folds 1-4 (:func:`planner.goal.mine.mine_shapes`), so the shape
of fold 0 and of every other split is predicted out of sample.

A shape is written in the goal language's own terms, not in ALFRED's task names:

>>> goal_shape({"states": ["Hot", "Sliced"], "count": 1, "container": None, "light": None})
'st=Hot+Sliced|n=1|c=0|l=0'
>>> f = shape_features("Heat a mug", ["Open the microwave."], "st=|n=1|c=0|l=0")
>>> sorted(x for x in f if not x.startswith("s:")), "s:microwav" in f
(['b:a_mug', 'b:heat_a', 'bias', 'r:st=|n=1|c=0|l=0', 'w:a', 'w:heat', 'w:mug'], True)

The model only proposes a shape; the reader re-reads its goal in that shape where the SDT lets
it (each state produced for the object by a rule, a container or lamp it can name) and keeps
its own reading otherwise.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from planner.goal.reader import stem, words

SHAPES_FILE = Path(__file__).resolve().parent.parent / "data" / "alfred_train_goal_shapes.json"


@dataclass(frozen=True)
class Shape:
    """A goal's shape: the object's states, how many objects, and whether a container or a light is part of it."""

    states: tuple[str, ...]
    count: int
    container: bool
    light: bool

    @classmethod
    def parse(cls, label: str) -> "Shape":
        """The shape a :func:`goal_shape` label writes.

        >>> Shape.parse("st=Clean|n=2|c=0|l=0").count
        2
        """
        try:
            parts = dict(p.split("=", 1) for p in label.split("|"))
            return cls(tuple(s for s in parts["st"].split("+") if s), int(parts["n"]), parts["c"] == "1", parts["l"] == "1")
        except (KeyError, ValueError) as exc:
            raise ValueError(f"not a goal shape label: {label!r} (expected st=..|n=..|c=0/1|l=0/1)") from exc

    def label(self) -> str:
        return f"st={'+'.join(sorted(self.states))}|n={min(self.count, 2)}|c={int(self.container)}|l={int(self.light)}"


def goal_shape(frame: Mapping[str, Any]) -> str:
    """The shape label of a goal frame (:func:`planner.goal.reader.goal_frame`); two or more objects count as 2."""
    return Shape(tuple(frame["states"]), int(frame["count"]), frame.get("container") is not None,
                 frame.get("light") is not None).label()


def shape_features(instruction: str, steps: Sequence[str], reading: str) -> frozenset[str]:
    """The model's features: summary words (``w:``) and bigrams (``b:``), step words (``s:``), the read shape (``r:``)."""
    ws = [stem(w) for w in words(instruction)]
    fs = {"bias", f"r:{reading}"}
    fs.update(f"w:{w}" for w in ws)
    fs.update(f"b:{a}_{b}" for a, b in zip(ws, ws[1:]))
    fs.update(f"s:{stem(w)}" for t in steps for w in words(t))
    return frozenset(fs)


class ShapeModel:
    """A fitted shape model: per feature, one weight per shape label."""

    def __init__(self, labels: Sequence[str], weights: Mapping[str, Sequence[float]], threshold: float | None = None) -> None:
        self.labels = list(labels)
        self.threshold = threshold  # the confidence chosen with the model (None: the reader's default)
        self.weights = {f: list(w) for f, w in weights.items()}
        bad = [f for f, w in self.weights.items() if len(w) != len(self.labels)]
        if bad:
            raise ValueError(f"shape model: {len(bad)} feature(s) have not one weight per label ({len(self.labels)}), e.g. {bad[0]!r}")

    def probabilities(self, features: Iterable[str]) -> dict[str, float]:
        """P(shape | features), a softmax over the labels.

        >>> m = ShapeModel(["a", "b"], {"bias": [0.0, 0.0], "w:hot": [2.0, 0.0]})
        >>> round(m.probabilities({"bias", "w:hot"})["a"], 3)
        0.881
        """
        s = [0.0] * len(self.labels)
        for f in features:
            w = self.weights.get(f)
            if w is not None:
                for i, x in enumerate(w):
                    s[i] += x
        top = max(s)
        e = [math.exp(x - top) for x in s]
        z = sum(e)
        return {lab: v / z for lab, v in zip(self.labels, e)}

    def predict(self, features: Iterable[str]) -> tuple[str, float]:
        """The most probable shape and its probability."""
        p = self.probabilities(features)
        best = max(p, key=lambda k: (p[k], k))
        return best, p[best]

    def to_dict(self) -> dict[str, Any]:
        return {"labels": self.labels, "weights": self.weights}


def fit(examples: Sequence[tuple[frozenset[str], str]], *, l2: float = 1e-4, iters: int = 300, min_df: int = 3,
        prune: float = 0.02) -> ShapeModel:
    """Fit a shape model to (features, shape label) pairs: L2-regularised softmax regression, Adam, full batch.

    Features seen in fewer than ``min_df`` examples are dropped; weights whose largest magnitude is
    under ``prune`` are left out of the model (they change no prediction of note).
    """
    import numpy as np
    from collections import Counter

    if not examples:
        raise ValueError("shape model: no examples to fit")
    labels = sorted({y for _, y in examples})
    lab = {y: i for i, y in enumerate(labels)}
    df = Counter(f for fs, _ in examples for f in fs)
    vocab = {f: i for i, f in enumerate(sorted(f for f, n in df.items() if n >= min_df))}
    rows = [[vocab[f] for f in fs if f in vocab] for fs, _ in examples]
    nnz = np.array([i for r in rows for i in r], dtype=np.int64)
    doc = np.repeat(np.arange(len(rows)), [len(r) for r in rows])
    n, v, k = len(rows), len(vocab), len(labels)
    y = np.zeros((n, k))
    y[np.arange(n), [lab[t] for _, t in examples]] = 1.0
    w = np.zeros((v, k))
    m1 = np.zeros_like(w)
    m2 = np.zeros_like(w)
    for t in range(1, iters + 1):
        s = np.zeros((n, k))
        np.add.at(s, doc, w[nnz])
        s -= s.max(axis=1, keepdims=True)
        p = np.exp(s)
        p /= p.sum(axis=1, keepdims=True)
        g = np.zeros_like(w)
        np.add.at(g, nnz, (p - y)[doc])
        g = g / n + l2 * w
        m1 = 0.9 * m1 + 0.1 * g
        m2 = 0.999 * m2 + 0.001 * g * g
        w -= 0.025 * (m1 / (1 - 0.9 ** t)) / (np.sqrt(m2 / (1 - 0.999 ** t)) + 1e-8)
    names = sorted(vocab, key=vocab.get)
    weights = {f: [round(float(x), 3) for x in w[i]] for i, f in enumerate(names) if np.abs(w[i]).max() >= prune or f == "bias"}
    return ShapeModel(labels, weights)


@functools.lru_cache(maxsize=4)
def load_shape_model(steps: bool) -> ShapeModel | None:
    """The model for summaries alone or with step instructions, from :func:`planner.goal.mine.models_dir`
    (None when the file is absent)."""
    from planner.goal.mine import models_dir

    path = models_dir() / SHAPES_FILE.name
    if not path.exists():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    m = data["models"]["steps" if steps else "summary"]
    return ShapeModel(m["labels"], m["weights"], threshold=data.get("threshold"))
