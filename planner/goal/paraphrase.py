"""Goal reading on wording that is not ALFRED's: instructions made from templates and the SDT's labels.

ALFRED's annotations are one population of wordings; a reader fitted to them can fail on a user's. This
module writes instructions for the seven task types from a small template grammar (a few verbs and
adjectives per state, put phrases, counts, lamps, containers), filled with the SDT's preferred class labels
for the classes of the vendored scenes, with the goal each one means built from the same slots. The templates
were written once, from the task types, and never tuned to a reader's misses.

    python -m planner.goal.paraphrase [--reader offline-open] [--every 3] [--examples 3]

>>> from planner.knowledge import Knowledge
>>> from planner.solver import default_sdt
>>> cases = template_cases(Knowledge.of(default_sdt()), ["FloorPlan1"], seed=0)
>>> sorted({c.kind for c in cases}) == sorted(["simple", "clean", "heat", "cool", "two", "movable"])
True
>>> next(c for c in cases if c.kind == "heat").goal.states
['Hot']
"""
from __future__ import annotations

import argparse
import random
import sys
from collections import Counter
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

from planner.goal.language import Goal, Held, InReceptacle, Near, State

KINDS = ("simple", "clean", "heat", "cool", "two", "look", "movable")
STATE_OF = {"clean": "Clean", "heat": "Hot", "cool": "Cold"}
VERBS = {"Clean": ("wash the {o}", "rinse the {o}", "clean the {o}", "rinse off the {o}"),
         "Hot": ("heat the {o}", "warm up the {o}", "microwave the {o}", "cook the {o}", "heat up the {o}"),
         "Cold": ("chill the {o}", "cool the {o}", "refrigerate the {o}", "cool down the {o}")}
ADJECTIVES = {"Clean": ("clean", "washed", "rinsed"), "Hot": ("hot", "heated", "warm", "microwaved"),
              "Cold": ("cold", "chilled", "cooled")}
PUTS = ("put it {p} the {d}", "place it {p} the {d}", "set it {p} the {d}", "leave it {p} the {d}")
LOOKS = ("Look at the {o} under the {l}.", "Examine the {o} by the light of the {l}.", "Hold the {o} and turn on the {l}.")
COUNTS = ("two", "both", "2")


@dataclass(frozen=True)
class Case:
    kind: str  # one of KINDS
    scene: str
    text: str
    goal: Goal  # what the text means, built from the template's slots


def _preposition(knowledge: Any, cls: str) -> str:
    """"in" for a receptacle the SDT says opens or is carried (a fridge, a drawer, a bowl), else "on"."""
    return "in" if {"Openable", "Pickupable"} & set(knowledge.affords(cls)) else "on"


def template_cases(knowledge: Any, scenes: Iterable[str], seed: int = 0) -> list[Case]:
    """The instructions of every task type the scenes' classes allow, one template draw per slot filling."""
    from sim.scenes import load_scene_metadata

    rnd = random.Random(seed)
    label = {lab.name: lab.phrase for lab in knowledge.labels() if lab.kind == "class" and lab.preferred}

    def can(state: str, cls: str) -> bool:
        return any(knowledge.rule_applies(r, cls) for r in knowledge.rules_producing(state))

    out: list[Case] = []
    for fp in scenes:
        objects = load_scene_metadata(fp)["objects"]
        here = {o["objectType"] for o in objects}
        picks = sorted(c for c in here if "Pickupable" in knowledge.affords(c) and c in label and knowledge.piece_source(c) is None)
        fixed = sorted(r for r in here if "Receptacle" in knowledge.affords(r) and r in label and r != "Floor"
                       and "Pickupable" not in knowledge.affords(r))
        movable = sorted(r for r in here if "Receptacle" in knowledge.affords(r) and "Pickupable" in knowledge.affords(r) and r in label)
        lamps = sorted(c for c in here if c in ("DeskLamp", "FloorLamp"))
        for o in picks:
            places = [r for r in fixed if knowledge.accepts(r, o)]
            if not places:
                continue
            d = rnd.choice(places)
            p = _preposition(knowledge, d)
            out.append(Case("simple", fp, f"{rnd.choice(['Put', 'Place', 'Move'])} the {label[o]} {p} the {label[d]}.",
                            Goal.build({"o": o, "r": d}, [InReceptacle("o", "r")])))
            for kind, st in STATE_OF.items():
                if not can(st, o):
                    continue
                # not back into the rule's own place ("chill the apple and put it in the fridge" is ALFRED's, but ambiguous)
                away = [r for r in places if not any(r in rule.placed_in for rule in knowledge.rules_producing(st))] or places
                d2 = rnd.choice(away)
                p2 = _preposition(knowledge, d2)
                g = Goal.build({"o": o, "r": d2}, [State("o", st), InReceptacle("o", "r")])
                out.append(Case(kind, fp, rnd.choice(VERBS[st]).format(o=label[o]).capitalize() + " and "
                                + rnd.choice(PUTS).format(p=p2, d=label[d2]) + ".", g))
                out.append(Case(kind, fp, f"Put a {rnd.choice(ADJECTIVES[st])} {label[o]} {p2} the {label[d2]}.", g))
            if sum(1 for x in objects if x["objectType"] == o) >= 2:
                plural = label[o] + ("es" if label[o].endswith(("s", "sh", "ch", "x")) else "s")
                out.append(Case("two", fp, f"Put {rnd.choice(COUNTS)} {plural} {p} the {label[d]}.",
                                Goal.build({"o1": o, "o2": o, "r": d}, [InReceptacle("o1", "r"), InReceptacle("o2", "r")])))
            for lamp in lamps:
                out.append(Case("look", fp, rnd.choice(LOOKS).format(o=label[o], l=label[lamp]),
                                Goal.build({"o": o, "l": lamp}, [Held("o"), State("l", "On"), Near("l")])))
            for m in movable:
                if m == o or not knowledge.accepts(m, o):
                    continue
                under = [r for r in fixed if knowledge.accepts(r, m)]
                if not under:
                    continue
                d3 = rnd.choice(under)
                out.append(Case("movable", fp, f"Put the {label[o]} {_preposition(knowledge, m)} the {label[m]} and put the "
                                f"{label[m]} {_preposition(knowledge, d3)} the {label[d3]}.",
                                Goal.build({"o": o, "m": m, "r": d3}, [InReceptacle("o", "m"), InReceptacle("m", "r")])))
                break
    return out


def measure(knowledge: Any, cases: Sequence[Case], reader: Any = None) -> dict[str, Any]:
    """Exact goals per kind, and the misses (scene, text, differences) per kind."""
    from planner.goal.reader import compare_goals, parse_goal
    from sim.scenes import load_scene_metadata

    types: dict[str, set[str]] = {}
    ok: Counter[str] = Counter()
    n: Counter[str] = Counter()
    misses: dict[str, list[tuple[str, str, list[str]]]] = {}
    for c in cases:
        if c.scene not in types:
            types[c.scene] = {o["objectType"] for o in load_scene_metadata(c.scene)["objects"]}
        n[c.kind] += 1
        diff = compare_goals(parse_goal(c.text, knowledge, types[c.scene], reader=reader).goal, c.goal)
        if diff:
            misses.setdefault(c.kind, []).append((c.scene, c.text, sorted(diff)))
        else:
            ok[c.kind] += 1
    return {"n": sum(n.values()), "exact": sum(ok.values()),
            "by_kind": {k: {"exact": ok[k], "n": n[k]} for k in KINDS if n[k]}, "misses": misses}


def main(argv: Iterable[str] | None = None) -> int:
    from planner.knowledge import Knowledge
    from planner.solver import default_sdt
    from sim.scenes import list_scenes

    ap = argparse.ArgumentParser(prog="python -m planner.goal.paraphrase", description=__doc__.split("\n")[0])
    ap.add_argument("--reader", default=None, help="a registered goal reader (default: offline)")
    ap.add_argument("--every", type=int, default=3, help="every Nth vendored scene (default 3: 40 scenes)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the template draws")
    ap.add_argument("--examples", type=int, default=3, help="misses shown per kind")
    args = ap.parse_args(list(argv) if argv is not None else None)
    if args.every < 1:
        ap.error("--every must be at least 1")
    from planner.goal.readers import require_reader

    try:
        if args.reader is not None:
            require_reader(args.reader)
    except ValueError as exc:
        ap.error(str(exc))
    k = Knowledge.of(default_sdt())
    scenes = list_scenes()[::args.every]
    r = measure(k, template_cases(k, scenes, seed=args.seed), reader=args.reader)
    print(f"templated instructions over {len(scenes)} scenes, reader {args.reader or 'offline'}: "
          f"{r['exact']}/{r['n']} = {r['exact'] / max(r['n'], 1):.1%}")
    for kind, v in r["by_kind"].items():
        print(f"  {kind:8s} {v['exact']:5d}/{v['n']:<5d} = {v['exact'] / v['n']:.1%}")
        for scene, text, diff in r["misses"].get(kind, [])[:args.examples]:
            print(f"      {scene}: {text!r}  {', '.join(diff)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
