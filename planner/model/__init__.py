"""The planning model: the SDT's actions, rules and live ABox compiled into a task, and the engines that solve it.

Stages, each usable alone (pyperplan's parse → ground → search):

* :mod:`planner.model.sparql` — C_a ASK templates and effect Update templates → ground formulas;
* :mod:`planner.model.compile` — the goal-relevant objects, ground actions, world rules and goal;
* :mod:`planner.model.search` — the in-process engine; :mod:`planner.model.up` — Unified Planning
  (Fast Downward, PDDL export, the plan validator);
* :mod:`planner.model.planner` — plan from the SDT's current state, as triplets.
"""
