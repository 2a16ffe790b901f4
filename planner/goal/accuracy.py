"""Goal-parse accuracy against ALFRED's ``pddl_params`` (the oracle), per task type, with and without steps.

``python -m planner.goal.accuracy --split train`` reads the held-out train fold (never mined, see
:mod:`planner.goal.mine`); ``--split valid_seen`` the 251 vendored valid_seen trajectories, every
annotation (the development set), each in its trajectory's initial scene, so that the reader knows
where things stand, as it does in an episode (train annotations come with no object poses: their
scene is the floor plan's types alone). ``--steps both`` (default) reports the summary instruction alone
and with ALFRED's ``high_descs``. Scene types come from each floor plan's vendored metadata.

Scenes never seen: ``--scene-fold K`` keeps the floor plans of one scene fold
(:func:`planner.goal.mine.scene_fold_of`), and ``--models DIR`` reads products mined without them
(``python -m planner.goal.mine --exclude-scene-fold K --out DIR``)::

    python -m planner.goal.mine --exclude-scene-fold 0 --out out/goal-models   # about 9 min
    python -m planner.goal.accuracy --split train --scene-fold 0 --models out/goal-models
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Iterable, Mapping, Sequence

from planner.goal.mine import FOLDS, HELD_OUT, iter_annotations, load_statistics, load_train, scene_fold_of, scene_types_of, use_models


def valid_seen_items(placements: bool = True) -> list[dict[str, Any]]:
    """Every valid_seen annotation; with ``placements``, the ``scene`` its trajectory starts in (types and placements)."""
    from planner.goal.scene import SceneTypes
    from sim.alfred.initial_state import build_initial_state
    from sim.alfred.tasks import load_compact_valid_seen

    out = []
    for t in load_compact_valid_seen():
        scene = SceneTypes.of_objects(build_initial_state(t).metadata["objects"]) if placements else None
        out += [{"task": t.key, "task_desc": a.task_desc, "high_descs": list(a.high_descs), "pddl_params": dict(t.pddl_params),
                 "task_type": t.task_type, "floor_plan": t.floor_plan, **({"scene": scene} if scene is not None else {})}
                for a in t.annotations]
    return out


def train_items(fold: int = HELD_OUT) -> list[dict[str, Any]]:
    return list(iter_annotations(load_train(), folds=[fold]))


def measure(items: Sequence[Mapping[str, Any]], knowledge: Any, *, steps: bool, reader: Any = None) -> dict[str, Any]:
    from planner.goal.reader import accuracy_report

    types = scene_types_of(i["floor_plan"] for i in items)
    return accuracy_report(items, knowledge, types, steps=steps, reader=reader, by_type=True)


def scene_note(scene_fold: int) -> str:
    """Whether the products being read were mined without the scene fold's floor plans."""
    if load_statistics().get("excluded_scene_fold") == scene_fold:
        return "(scenes never mined; the ontology's mined labels saw their wording)"
    return "(IN-SAMPLE scenes: the products read were mined with them)"


def render(label: str, r: Mapping[str, Any], top: int = 8) -> str:
    lines = [f"{label}: {r['exact']}/{r['n']} = {r['accuracy']:.1%}"]
    for t, v in r["by_type"].items():
        lines.append(f"  {t:36s} {v['exact']:5d}/{v['n']:<5d} = {v['exact'] / v['n']:.1%}")
    if r["by_field"]:
        lines.append("  misses by class: " + ", ".join(f"{k} {n}" for k, n in sorted(r["by_field"].items(), key=lambda kv: -kv[1])))
    if r.get("gold_unnamed"):
        lines.append(f"  misses whose wrong class is one no label in the texts names: {r['gold_unnamed']} "
                     "(the words name no class there; a reader can only guess it)")
    for kind, n in r["miss_kinds"][:top]:
        lines.append(f"    {n:4d}  {kind}   e.g. {r['examples'][kind][0]!r}")
    return "\n".join(lines)


def main(argv: Iterable[str] | None = None) -> int:
    from planner.knowledge import Knowledge
    from planner.solver import default_sdt

    ap = argparse.ArgumentParser(prog="python -m planner.goal.accuracy", description=__doc__.split("\n")[0])
    ap.add_argument("--split", choices=["train", "valid_seen"], default="train")
    ap.add_argument("--fold", type=int, default=HELD_OUT, help=f"train fold (0..{FOLDS - 1}); only {HELD_OUT} is out of sample")
    ap.add_argument("--steps", choices=["both", "with", "without"], default="both")
    ap.add_argument("--reader", default=None, help="a registered goal reader (default: offline)")
    ap.add_argument("--json", default=None, help="also write the reports as JSON here")
    ap.add_argument("--scene-fold", type=int, default=None, metavar="K",
                    help=f"only the floor plans of scene fold K (0..{FOLDS - 1}), see planner.goal.mine.scene_fold_of")
    ap.add_argument("--models", default=None, metavar="DIR",
                    help="read the mined products from DIR (python -m planner.goal.mine --exclude-scene-fold K --out DIR)")
    args = ap.parse_args(list(argv) if argv is not None else None)
    from planner.goal.readers import require_reader

    try:
        if args.reader is not None:
            require_reader(args.reader)
    except ValueError as exc:
        ap.error(str(exc))
    if args.split == "train" and not 0 <= args.fold < FOLDS:
        ap.error(f"--fold must be in 0..{FOLDS - 1}")
    if args.scene_fold is not None and not 0 <= args.scene_fold < FOLDS:
        ap.error(f"--scene-fold must be in 0..{FOLDS - 1}")
    if args.models is not None:
        from pathlib import Path

        if not (Path(args.models) / "alfred_train_goal_stats.json").exists():
            ap.error(f"--models {args.models}: no alfred_train_goal_stats.json there (mine it with "
                     "python -m planner.goal.mine --exclude-scene-fold K --out DIR)")
        use_models(args.models)
    k = Knowledge.of(default_sdt())
    items = train_items(args.fold) if args.split == "train" else valid_seen_items()
    where = f"train fold {args.fold}" + (" (held out: never mined)" if args.fold == HELD_OUT else " (IN-SAMPLE: mined)") \
        if args.split == "train" else "valid_seen (development set)"
    if args.scene_fold is not None:
        items = [i for i in items if scene_fold_of(i["floor_plan"]) == args.scene_fold]
        where += f", scene fold {args.scene_fold} " + scene_note(args.scene_fold)
    print(f"goal-parse accuracy vs pddl_params on {where}, {len(items)} annotations")
    out = {}
    for mode in (["without", "with"] if args.steps == "both" else [args.steps]):
        r = measure(items, k, steps=mode == "with", reader=args.reader)
        out[mode] = r
        print(render(f"{mode} step instructions", r))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"split": args.split, "fold": args.fold if args.split == "train" else None, **out}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
