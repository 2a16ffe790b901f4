"""Embedded symbolic AI2-THOR 5.0.0 world: ``Emulator`` (the SimBackend) and its ``World`` state."""
from sim.emulator.emulator import ActionFailed, Emulator
from sim.emulator.world import OBJECT_KEYS, World

__all__ = ["ActionFailed", "Emulator", "OBJECT_KEYS", "World"]
