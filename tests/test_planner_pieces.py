"""Pieces in the planning task: of the equal pieces one slicing makes, the task keeps as many as the goal can use."""
from __future__ import annotations

from rdflib import Literal, URIRef

from planner.goal.language import Goal, InReceptacle, ObjectVar
from planner.model.compile import IN, SDT, SLICE_OF, interchangeable_pieces

HELD = SDT("isPickedUp")
DYNAMIC = frozenset({SLICE_OF, IN, HELD})


class _Classes:
    @staticmethod
    def supers(cls: str) -> set[str]:
        return {"AppleSliced": {"Food"}}.get(cls, set())


def _box(pieces: dict[str, tuple[str, bool]]) -> object:
    """A scene of apple pieces: objectId → (the receptacle it stands in, whether it is held)."""
    class Box:
        object_triples = {oid: [(URIRef(oid), SLICE_OF, URIRef("apple")), (URIRef(oid), IN, URIRef(where)),
                                (URIRef(oid), HELD, Literal(held))] for oid, (where, held) in pieces.items()}
        types = dict.fromkeys(pieces, "AppleSliced")
    return Box


def test_equal_pieces_beyond_the_goals_count_are_left_out_and_the_first_ones_kept() -> None:
    ids = [f"Apple|1|AppleSliced_{k}" for k in (0, 1, 2, 10)]
    box = _box({oid: ("counter", False) for oid in ids})
    one = Goal("AppleSliced", [], "Fridge")
    assert interchangeable_pieces(ids, box, one, _Classes, DYNAMIC) == set(ids[1:])
    two = Goal(variables=[ObjectVar("a", "AppleSliced"), ObjectVar("b", "AppleSliced"), ObjectVar("r", "Fridge")],
               conditions=[InReceptacle("a", "r"), InReceptacle("b", "r")])
    assert interchangeable_pieces(ids, box, two, _Classes, DYNAMIC) == {ids[2], ids[3]}  # _10 after _2: numbers as numbers
    by_super = Goal("Food", [], "Fridge")  # a goal class the pieces belong to counts for them
    assert interchangeable_pieces(ids, box, by_super, _Classes, DYNAMIC) == set(ids[1:])


def test_a_piece_in_a_state_of_its_own_or_about_to_be_used_is_kept() -> None:
    ids = [f"Apple|1|AppleSliced_{k}" for k in range(4)]
    box = _box({ids[0]: ("counter", False), ids[1]: ("counter", False), ids[2]: ("counter", True), ids[3]: ("counter", False)})
    goal = Goal("AppleSliced", [], "Fridge")
    left_out = interchangeable_pieces(ids, box, goal, _Classes, DYNAMIC, keep=[ids[3]])
    assert left_out == {ids[1]}  # the held one stands apart; the one a step is about to use is kept as asked


def test_objects_that_are_no_pieces_or_no_goal_class_are_never_left_out() -> None:
    box = _box({"Apple|1|AppleSliced_0": ("counter", False), "Apple|1|AppleSliced_1": ("counter", False)})
    assert interchangeable_pieces(list(box.object_triples), box, Goal("Mug", [], "Fridge"), _Classes, DYNAMIC) == set()
    box.object_triples = {k: [t for t in v if t[1] != SLICE_OF] for k, v in box.object_triples.items()}
    assert interchangeable_pieces(list(box.object_triples), box, Goal("AppleSliced", [], "Fridge"), _Classes, DYNAMIC) == set()


def _slicing_episode(monkeypatch, *, rename: bool) -> tuple[dict, list[tuple[int, int]]]:
    """Paper task 7 (a heated potato slice) with the compiles it made: (placeholders, real pieces) per compile."""
    import planner.model.planner as mp
    from planner.evaluation import without_timings
    from planner.solver import solve
    from sim.alfred.tasks import iter_paper_tasks

    task = next(t for t in iter_paper_tasks() if t.paper_task_id == 7)
    seen: list[tuple[int, int]] = []
    original = mp.compile_task

    def counting(sdt, goal, **kw):  # type: ignore[no-untyped-def]
        t = original(sdt, goal, **kw)
        seen.append((len(t.placeholders), sum(1 for o in t.ids.values() if "Sliced_" in o and "_p" not in o.rsplit("|", 1)[1])))
        return t

    monkeypatch.setattr(mp, "compile_task", counting)
    if not rename:
        monkeypatch.setattr(mp, "with_pieces_made", lambda *a, **k: None)
    ep = solve(task, goal="oracle", faults="paper")
    assert ep.success
    return without_timings(ep.to_dict()), seen


def test_after_a_cut_the_placeholder_is_named_for_a_piece_not_compiled_and_the_episode_is_the_same(monkeypatch) -> None:
    named, seen = _slicing_episode(monkeypatch, rename=True)
    assert seen and all(pieces == 0 for _, pieces in seen), seen  # no compile after the cut
    pieces = {s["grounded"][1] for s in named["steps"] if s["grounded"] and "Sliced_" in str(s["grounded"][1])}
    assert len(pieces) == 1, pieces  # the plan acted on the one piece its model tracked
    monkeypatch.undo()
    compiled, seen_c = _slicing_episode(monkeypatch, rename=False)
    after_cut = [n for _, n in seen_c if n]  # (the potatoes not cut keep their placeholder pieces)
    assert after_cut == [1], seen_c  # compiled instead: one real piece stands for the seven the cut made
    assert named == compiled


def _cut(md: dict, source: str, n: int, also: dict | None = None) -> dict:
    """``md`` after the world cut ``source`` into ``n`` pieces (and, with ``also``, made that object too)."""
    import copy

    out = copy.deepcopy(md)
    src = next(o for o in out["objects"] if o["objectId"] == source)
    src["isSliced"] = True
    for k in range(n):
        p = copy.deepcopy(src)
        p.update(objectId=f"{source}|AppleSliced_{k}", objectType="AppleSliced", name=f"AppleSliced_{k}", isSliced=False)
        out["objects"].append(p)
    if also is not None:
        out["objects"].append(also)
    return out


def test_the_pieces_a_cut_made_are_named_into_the_task_only_when_nothing_else_appeared() -> None:
    import copy

    from planner.model.compile import with_pieces_made
    from planner.model.planner import SearchPlanner
    from planner.solver import default_sdt
    from sim.scenes import load_scene_metadata

    sdt = default_sdt()
    sdt.policies = frozenset()
    md = load_scene_metadata("FloorPlan1")
    apple = next(o["objectId"] for o in md["objects"] if o["objectType"] == "Apple")
    sdt.load_scene(md, graph="pieces")
    task = SearchPlanner(sdt).compile(Goal("Apple", ["Sliced"], "Fridge"))
    (placeholder,) = task.placeholders
    before = list(task.atoms)
    sdt.sync(_cut(md, apple, 3), graph="pieces")
    box = sdt.scene("pieces")
    made = [f"{apple}|AppleSliced_{k}" for k in range(3)]
    named = with_pieces_made(task, box, made, involving=[made[2]])
    assert named is not None and named.ids[placeholder] == made[2] and not named.placeholders  # the piece a step uses
    assert named.actions is task.actions and named.goal is task.goal and list(task.atoms) == before  # a copy, renamed
    piece = box.iri(made[2])
    assert any(a[0] == piece for a in named.atoms) and not any(placeholder in a for a in named.atoms)
    assert with_pieces_made(task, box, made).ids[placeholder] == made[0]  # else the first by objectId
    stray = copy.deepcopy(next(o for o in md["objects"] if o["objectType"] == "Mug"))
    stray["objectId"] = "Mug|+9.00|+9.00|+9.00"
    sdt.sync(_cut(md, apple, 3, also=stray), graph="pieces")
    assert with_pieces_made(task, sdt.scene("pieces"), made + [stray["objectId"]]) is None  # something else appeared
    sdt.drop_scene("pieces")
