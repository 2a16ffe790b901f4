"""Fixtures shared by several test modules."""
from __future__ import annotations

import pytest

from sim.emulator import Emulator


@pytest.fixture()
def emu() -> Emulator:
    """A fresh emulator on FloorPlan1 (the kitchen most unit tests use)."""
    e = Emulator()
    e.reset("FloorPlan1")
    return e
