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


def test_a_slicing_episode_compiles_once_more_after_the_cut_with_one_piece_and_acts_on_that_piece() -> None:
    import planner.model.planner as mp
    from planner.solver import solve
    from sim.alfred.tasks import iter_paper_tasks

    task = next(t for t in iter_paper_tasks() if t.paper_task_id == 7)  # a heated slice (pick_heat_then_place_in_recep)
    seen: list[tuple[int, int]] = []
    original = mp.compile_task

    def counting(sdt, goal, **kw):  # type: ignore[no-untyped-def]
        t = original(sdt, goal, **kw)
        seen.append((len(t.placeholders), sum(1 for o in t.ids.values() if "Sliced_" in o and "_p" not in o.rsplit("|", 1)[1])))
        return t

    mp.compile_task = counting
    try:
        ep = solve(task, goal="oracle", faults="paper")
    finally:
        mp.compile_task = original
    assert ep.success
    after_cut = [pieces for _, pieces in seen if pieces]  # (the potatoes not cut keep their placeholder pieces)
    assert after_cut and all(n == 1 for n in after_cut), seen  # one real piece stands for the seven the cut made
    assert len(after_cut) == 1, seen  # and the piece the plan then took was that one: no compile for another
