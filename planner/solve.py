"""Old import path ``from planner.solve import solve, default_sdt``; use ``planner.solver`` (or ``from planner import solve``).

A submodule named like a package attribute replaces that attribute when it is first
imported, which would turn ``planner.solve`` from the function into a module. So this
path registers the function itself under the module name: ``planner.solve`` stays the
function whichever import runs first, and the old ``from planner.solve import ...``
forms keep working through the function's attributes.
"""
from __future__ import annotations

import sys

from planner.solver import EPISODE_GRAPH, default_sdt, solve

for _name, _value in (("solve", solve), ("default_sdt", default_sdt), ("EPISODE_GRAPH", EPISODE_GRAPH)):
    setattr(solve, _name, _value)
sys.modules[__name__] = solve  # type: ignore[assignment]
