"""Goal reading on templated wording that is not ALFRED's (planner.goal.paraphrase)."""
from __future__ import annotations

import pytest

from planner.goal.paraphrase import KINDS, measure, template_cases
from planner.goal.validate import validate_goal
from planner.knowledge import Knowledge
from planner.solver import default_sdt
from sim.scenes import list_scenes


@pytest.fixture(scope="module")
def k() -> Knowledge:
    return Knowledge.of(default_sdt())


@pytest.fixture(scope="module")
def cases(k):
    return template_cases(k, list_scenes()[::12], seed=0)


def test_the_templates_cover_every_task_type_with_goals_the_sdt_accepts(k, cases):
    assert {c.kind for c in cases} == set(KINDS)
    for c in cases[::7]:
        assert validate_goal(c.goal, k) is c.goal


def test_the_open_reader_reads_templated_wording_at_least_as_well_as_the_alfred_prior(k, cases):
    """The ALFRED prior re-reads some exact labels as ALFRED's annotators meant them ("vase" for a glass bottle);
    the open reader keeps them, and both read the great majority."""
    default, open_ = measure(k, cases), measure(k, cases, reader="offline-open")
    assert default["exact"] >= 0.9 * default["n"]
    assert open_["exact"] >= 0.95 * open_["n"] and open_["exact"] >= default["exact"]


@pytest.mark.parametrize("module", ["planner.goal.paraphrase", "planner.goal.accuracy"])
def test_an_unknown_reader_is_a_usage_error_naming_the_registered_ones(module, capsys):
    import importlib

    with pytest.raises(SystemExit) as e:
        importlib.import_module(module).main(["--reader", "ofline"])
    assert e.value.code == 2 and "unknown goal reader 'ofline'" in capsys.readouterr().err
