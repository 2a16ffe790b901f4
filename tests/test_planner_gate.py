"""The reasoner gate counts checks and rejections; an exception from C_a is a rejection."""
from __future__ import annotations

from types import SimpleNamespace

from planner.gate import Gate
from planner.types import ActionPair


class FakeSDT:
    def check(self, action, obj=None, target=None):
        if action == "Fly":
            raise KeyError("unknown action 'Fly'")
        return SimpleNamespace(valid=obj != "Closed|1", explanation="Closed|1 is closed", failed_parts=("open",))


def test_gate_rejects_and_counts():
    gate = Gate(FakeSDT())
    assert gate.check(ActionPair("OpenObject", "Open|1")).valid
    v = gate.check(ActionPair("PutObject", "Closed|1", "X|1"))
    assert not v.valid and "closed" in v.explanation
    assert (gate.checks, gate.rejections) == (2, 1)


def test_unknown_action_is_refused_not_raised():
    gate = Gate(FakeSDT())
    v = gate.check(ActionPair("Fly", "A|1"))
    assert not v.valid and "Fly" in v.explanation and gate.rejections == 1
