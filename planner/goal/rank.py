"""A conditional-logit ranker of the classes a goal slot may take, fitted to ALFRED's train folds 1-4.

The offline reader gathers, for a slot such as the destination, the classes of the scene that
the texts point at (its own reading, the class re-read from train rates, the last receptacle a
step puts something on, every receptacle named) and describes each by a few features of the
evidence: named in the summary, after its put word, as a landmark or as a source; how often the
steps name it; named after the put of the last step that puts something down, first there, or only
as a landmark there ("to the right of the microwave"); the train rate of the phrase for it. The
ranker weighs that evidence, one weight per feature (and, with ``crosses``, per pair of features)
for all classes, so it generalises to classes and wordings train never paired.

>>> r = Ranker({"named": 2.0, "landmark": -3.0})
>>> p = r.probabilities({"Sink": {"named": 1.0, "landmark": 1.0}, "Cabinet": {"named": 1.0}})
>>> max(p, key=p.get)
'Cabinet'

It only proposes; the reader keeps its own class unless the ranker is sure of another
(``margin``), and the goal it builds is validated like every other reading.
"""
from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

RANKERS_FILE = Path(__file__).resolve().parent.parent / "data" / "alfred_train_goal_rankers.json"


def crossed(features: Mapping[str, float]) -> dict[str, float]:
    """The features and the product of each pair of them ("reading*phrase_rate"): evidence that counts with other evidence.

    >>> crossed({"named": 1.0, "rate": -0.5})
    {'named': 1.0, 'rate': -0.5, 'named*rate': -0.5}
    """
    items = sorted(features.items())
    out = dict(features)
    for i, (a, x) in enumerate(items):
        for b, y in items[i + 1:]:
            out[f"{a}*{b}"] = x * y
    return out


class Ranker:
    """Feature weights shared by every candidate: score(c) = Σ w_f · x_f(c), over the pairwise products too with ``crosses``."""

    def __init__(self, weights: Mapping[str, float], margin: float = 0.5, crosses: bool = False) -> None:
        self.weights = dict(weights)
        self.margin = margin  # the probability another class needs before it replaces the reader's
        self.crosses = crosses

    def probabilities(self, candidates: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
        """P(class | candidates): a softmax of the candidates' scores."""
        if not candidates:
            return {}
        if self.crosses:
            candidates = {c: crossed(fs) for c, fs in candidates.items()}
        s = {c: sum(self.weights.get(f, 0.0) * x for f, x in fs.items()) for c, fs in candidates.items()}
        top = max(s.values())
        e = {c: math.exp(v - top) for c, v in s.items()}
        z = sum(e.values())
        return {c: v / z for c, v in e.items()}

    def choose(self, candidates: Mapping[str, Mapping[str, float]], current: str) -> tuple[str, float]:
        """The class to keep: the most probable one if it is at least ``margin`` sure, else ``current``."""
        p = self.probabilities(candidates)
        if not p:
            return current, 1.0
        best = max(p, key=lambda c: (p[c], c == current, c))
        return (best, p[best]) if best != current and p[best] >= self.margin else (current, p.get(current, 0.0))

    def to_dict(self) -> dict[str, Any]:
        return {"weights": self.weights, "margin": self.margin, "crosses": self.crosses}


def fit_ranker(examples: Sequence[tuple[Mapping[str, Mapping[str, float]], str]], *, l2: float = 1e-3,
               iters: int = 400, crosses: bool = False) -> Ranker:
    """Fit the shared weights to (candidates' features, gold class) pairs by L2-regularised conditional logit.

    Examples whose gold class is no candidate carry no signal and are skipped. With ``crosses`` the
    features are :func:`crossed` first, at fitting and at reading alike.
    """
    import numpy as np

    if crosses:
        examples = [({c: crossed(fs) for c, fs in cands.items()}, g) for cands, g in examples]
    usable = [(c, g) for c, g in examples if g in c and len(c) > 1]
    if not usable:
        raise ValueError("ranker: no example has its gold class among two or more candidates")
    names = sorted({f for c, _ in usable for fs in c.values() for f in fs})
    col = {f: i for i, f in enumerate(names)}
    rows, gold_rows, starts = [], [], []
    for cands, gold in usable:  # the candidates of one example are contiguous rows
        starts.append(len(rows))
        for c in sorted(cands):
            if c == gold:
                gold_rows.append(len(rows))
            rows.append(cands[c])
    x = np.zeros((len(rows), len(names)))
    for i, fs in enumerate(rows):
        for f, v in fs.items():
            x[i, col[f]] = v
    start = np.array(starts)
    group = np.repeat(np.arange(len(starts)), np.diff(np.append(start, len(rows))))
    w = np.zeros(len(names))
    m1 = np.zeros_like(w)
    m2 = np.zeros_like(w)
    for t in range(1, iters + 1):
        s = x @ w
        s -= np.maximum.reduceat(s, start)[group]
        e = np.exp(s)
        p = e / np.add.reduceat(e, start)[group]
        g = (x.T @ p - x[gold_rows].sum(axis=0)) / len(starts) + l2 * w
        m1 = 0.9 * m1 + 0.1 * g
        m2 = 0.999 * m2 + 0.001 * g * g
        w -= 0.05 * (m1 / (1 - 0.9 ** t)) / (np.sqrt(m2 / (1 - 0.999 ** t)) + 1e-8)
    return Ranker({f: round(float(v), 4) for f, v in zip(names, w) if round(float(v), 4)}, crosses=crosses)


@functools.lru_cache(maxsize=4)
def load_rankers() -> dict[str, Any]:
    """The rankers by ``slot:mode`` ("destination:steps") and their class priors, from
    :func:`planner.goal.mine.models_dir` (empty when absent)."""
    from planner.goal.mine import models_dir

    path = models_dir() / RANKERS_FILE.name
    if not path.exists():
        return {}
    data = json.loads(path.read_text(encoding="utf-8"))
    out: dict[str, Any] = {k: Ranker(v["weights"], v.get("margin", 0.5), v.get("crosses", False))
                           for k, v in data.get("rankers", {}).items()}
    out["prior"] = data.get("prior", {})
    return out
