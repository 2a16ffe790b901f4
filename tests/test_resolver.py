"""The failure resolver with a fake SDT graph and a fake executor."""
from __future__ import annotations

import networkx as nx

from planner.knowledge import AgentState, ObjState, SceneState
from planner.proposers.symbolic import SymbolicProposer
from planner.resolver import FailureResolver, classify
from planner.types import ActionPair, Triplet


class FakeKnowledge:
    def is_a(self, cls, marker):
        return False


class FakeSDT:
    def __init__(self, steps):
        self.steps = steps

    def action_search_graph(self, objects, **options):
        g = nx.MultiDiGraph()
        for a, o, t in self.steps:
            g.add_node(("step", a, o, t), kind="step", action=a, object=o, target=t)
        return g


def _scene():
    k = ObjState("Knife|1|1|1", "Knife", {"isPickedUp": True})
    a, b = ObjState("Drawer|1|1|1", "Drawer", {"isOpen": True}), ObjState("Drawer|2|2|2", "Drawer", {"isOpen": False})
    return SceneState({o.object_id: o for o in (k, a, b)}, AgentState(holds="Knife|1|1|1", pos=(0, 0.9, 0)))


def test_error_messages_are_classified_from_ai2thor_strings():
    assert classify("Target object not found within the specified visibility.") == "not_visible"
    assert classify("No valid positions to place object found") == "no_valid_position"
    assert classify("InvalidOperationException: Agent hand has something in it already! Can't pick up anything else") == "hand_full"
    assert classify("Target must be OFF to open!") == "must_be_off"


def test_another_drawer_is_opened_and_the_put_retried_there():
    failed = ActionPair("PutObject", "Knife|1|1|1", "Drawer|1|1|1")
    sdt = FakeSDT([("Crouch", None, None), ("OpenObject", "Drawer|2|2|2", None), ("CloseObject", "Drawer|1|1|1", None)])
    ran = []

    def act(pair, phase, navigate):
        ran.append(pair.to_list())
        return (pair.target_id != "Drawer|1|1|1"), "No valid positions to place object found"

    r = FailureResolver(sdt, SymbolicProposer(), act, _scene, max_iterations=3, knowledge=FakeKnowledge())
    rec = r.resolve("put the knife in a drawer", Triplet("PutObject", "Knife", "Drawer"), failed, "No valid positions to place object found")
    assert rec.resolved and rec.iterations == 1
    assert ran == [["OpenObject", "Drawer|2|2|2", 0], ["PutObject", "Knife|1|1|1", "Drawer|2|2|2"]]


def test_adaptive_memory_never_repeats_a_pair_and_the_search_is_bounded():
    failed = ActionPair("PickupObject", "Knife|1|1|1")
    sdt = FakeSDT([("Crouch", None, None), ("LookDown", None, None), ("LookUp", None, None)])
    ran = []

    def act(pair, phase, navigate):
        ran.append(tuple(pair.to_list()))
        return pair.action != "PickupObject", "Target object not found within the specified visibility."

    r = FailureResolver(sdt, SymbolicProposer(), act, _scene, max_iterations=5, knowledge=FakeKnowledge())
    rec = r.resolve("x", Triplet("PickupObject", "Knife"), failed, "Target object not found within the specified visibility.")
    pairs = [tuple(map(tuple, a.pair)) for a in rec.attempts]
    # three single viewpoint steps and two crouch-then-tilt chains, each tried once
    assert not rec.resolved and rec.iterations == 5 and len(set(pairs)) == 5
    assert (("Crouch", 0, 0), ("LookUp", 0, 0), ("PickupObject", "Knife|1|1|1", 0)) in pairs
    assert all("failed" in a.outcome for a in rec.attempts)
