"""The reasoner gate: C_a on a grounded triplet, before anything reaches the simulator.

>>> class FakeSDT:
...     def check(self, action, obj=None, target=None):
...         from types import SimpleNamespace
...         return SimpleNamespace(valid=action != "OpenObject", explanation="it is not openable", failed_parts=("openable",))
>>> gate = Gate(FakeSDT())
>>> gate.check(ActionPair("OpenObject", "Apple|1")).valid, gate.rejections
(False, 1)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from planner.types import ActionPair


@dataclass
class Verdict:
    """C_a's answer for one grounded action."""

    valid: bool
    explanation: str = ""
    failed_parts: list[str] = field(default_factory=list)
    no_op: bool = False  # valid, but the world would not change (sdt:noOpWhen): the planner skips the step
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"valid": self.valid, "explanation": self.explanation, "failed_parts": self.failed_parts,
                "no_op": self.no_op, "note": self.note}


class Gate:
    """Asks the SDT whether a grounded action may run; counts the checks and rejections."""

    def __init__(self, sdt: Any) -> None:
        self.sdt = sdt
        self.checks = 0
        self.rejections = 0

    def check(self, pair: ActionPair) -> Verdict:
        """C_a(pair) in the SDT's current state (an unknown name is a rejection, not a crash)."""
        self.checks += 1
        try:
            r = self.sdt.check(pair.action, pair.object_id, pair.target_id)
            v = Verdict(bool(r.valid), str(r.explanation or ""), list(getattr(r, "failed_parts", ()) or ()),
                        bool(getattr(r, "no_op", False)), str(getattr(r, "note", "") or ""))
        except Exception as exc:  # noqa: BLE001 - an unknown action/object is C_a = false with its message
            v = Verdict(False, f"{type(exc).__name__}: {exc}", ["unknown"])
        if not v.valid:
            self.rejections += 1
        return v
